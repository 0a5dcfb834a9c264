"""sensor_msgs/PointCloud2 <-> numpy, our own (``sensor_msgs_py`` is not on PyPI).

Reading goes through a structured dtype built from the message's fields and ``point_step``
(and ``row_step`` for padded rows), so the raw buffer is viewed, never copied, until the
wanted columns are gathered. Writing assigns ``bytes`` to ``data``: rclpy converts bytes
about 60x faster than a numpy array.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.ros.messages import MessageError
from radar_diffusion_ros.topics import ENHANCED_FIELDS, XYZ

__all__ = [
    "POINTFIELD_DTYPES",
    "cloud_dtype",
    "make_cloud",
    "make_structured_cloud",
    "read_points",
    "structured_view",
]

# PointField.datatype -> little-endian numpy scalar type.
POINTFIELD_DTYPES: dict[int, np.dtype] = {
    PointField.INT8: np.dtype("i1"),
    PointField.UINT8: np.dtype("u1"),
    PointField.INT16: np.dtype("<i2"),
    PointField.UINT16: np.dtype("<u2"),
    PointField.INT32: np.dtype("<i4"),
    PointField.UINT32: np.dtype("<u4"),
    PointField.FLOAT32: np.dtype("<f4"),
    PointField.FLOAT64: np.dtype("<f8"),
}
_KIND_SIZE_TO_POINTFIELD = {(dt.kind, dt.itemsize): code for code, dt in POINTFIELD_DTYPES.items()}


def cloud_dtype(fields: Sequence[PointField], point_step: int) -> np.dtype:
    """Structured dtype of one point: named fields at their offsets, itemsize ``point_step``.

    Fields with ``count > 1`` become sub-arrays. Raises MessageError (an InputError) for
    unknown datatypes, duplicate names, or a field that does not fit inside ``point_step``.
    """
    names, formats, offsets = [], [], []
    for f in fields:
        if f.datatype not in POINTFIELD_DTYPES:
            raise MessageError(
                "bad_field", f"PointCloud2 field '{f.name}' has unknown datatype {f.datatype}"
            )
        if f.name in names:
            raise MessageError("bad_field", f"PointCloud2 field '{f.name}' appears twice")
        count = max(int(f.count), 1)
        base = POINTFIELD_DTYPES[f.datatype]
        if f.offset + base.itemsize * count > point_step:
            raise MessageError(
                "bad_layout",
                f"PointCloud2 field '{f.name}' (offset {f.offset}, {base.itemsize * count} bytes)"
                f" does not fit in point_step {point_step}",
            )
        names.append(f.name)
        formats.append(base if count == 1 else (base, (count,)))
        offsets.append(int(f.offset))
    try:
        return np.dtype(
            {"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step}
        )
    except ValueError as exc:  # numpy refuses the layout (overlaps are allowed)
        raise MessageError("bad_layout", f"PointCloud2 fields are inconsistent: {exc}") from None


def structured_view(msg: PointCloud2) -> np.ndarray:
    """Zero-copy (height * width,) structured view of ``msg.data``; validates the layout.

    Rejects big-endian data, ``point_step`` or ``row_step`` too small for the fields, and a
    ``data`` length that does not match ``row_step * height``. Padded rows (``row_step`` larger
    than ``width * point_step``) stay zero-copy as a strided view, flattened with a copy.
    """
    if msg.is_bigendian:
        raise MessageError(
            "big_endian", "PointCloud2 is big-endian; only little-endian data is supported"
        )
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    n_bytes = len(msg.data)
    if height * width == 0:
        if n_bytes and n_bytes != row_step * height:
            raise MessageError(
                "bad_layout", f"PointCloud2 has {height}x{width} points but {n_bytes} bytes of data"
            )
        names = [f.name for f in msg.fields]
        if len(set(names)) != len(names):
            raise MessageError("bad_field", "PointCloud2 has duplicate field names")
        return np.zeros(0, dtype=[(name, "<f4") for name in names])
    if point_step <= 0:
        raise MessageError(
            "bad_layout", f"PointCloud2 point_step must be positive, got {point_step}"
        )
    dtype = cloud_dtype(msg.fields, point_step)
    if row_step < width * point_step:
        raise MessageError(
            "bad_layout",
            f"PointCloud2 row_step {row_step} is smaller than width {width} * point_step "
            f"{point_step}",
        )
    if n_bytes != row_step * height:
        raise MessageError(
            "bad_layout",
            f"PointCloud2 data has {n_bytes} bytes, expected row_step {row_step} * height "
            f"{height} = {row_step * height}",
        )
    buf = np.frombuffer(msg.data, dtype=np.uint8)
    if row_step == width * point_step:
        return buf.view(dtype) if buf.size else np.zeros(0, dtype=dtype)
    grid = np.ndarray(
        shape=(height, width), dtype=dtype, buffer=buf, offset=0, strides=(row_step, point_step)
    )
    return grid.reshape(-1)


def read_points(
    msg: PointCloud2,
    fields: Sequence[str] = XYZ,
    drop_invalid: bool = True,
    max_points: int | None = None,
) -> np.ndarray:
    """(N, len(fields)) float32 array of the named fields (any numeric type, any order).

    ``drop_invalid`` removes points with a NaN or Inf in any requested field. ``max_points``
    rejects larger clouds before any copy is made (a guard against pathological input).
    """
    view = structured_view(msg)
    if max_points is not None and view.shape[0] > max_points:
        raise MessageError(
            "too_many_points", f"PointCloud2 has {view.shape[0]} points, more than max {max_points}"
        )
    names = view.dtype.names or ()
    missing = [f for f in fields if f not in names]
    if missing:
        raise MessageError(
            "missing_fields",
            f"PointCloud2 lacks field(s) {', '.join(missing)}; it has {', '.join(names) or 'none'}",
        )
    out = np.empty((view.shape[0], len(fields)), dtype=np.float32)
    for i, name in enumerate(fields):
        col = view[name]
        if col.ndim != 1:
            raise MessageError("bad_field", f"PointCloud2 field '{name}' has count > 1")
        out[:, i] = col
    if drop_invalid and out.size:
        out = out[np.isfinite(out).all(axis=1)]
    return out


def make_cloud(
    points: np.ndarray,
    frame_id: str = "",
    stamp: object | None = None,
    field_names: Sequence[str] = ENHANCED_FIELDS,
    header: Header | None = None,
) -> PointCloud2:
    """Unorganised little-endian PointCloud2 of float32 columns (one per field name).

    ``stamp`` is a builtin_interfaces/Time; ``header``, when given, is used as is.
    """
    pts = np.ascontiguousarray(points, dtype="<f4")
    if pts.ndim != 2 or pts.shape[1] != len(field_names):
        raise InputError(
            f"make_cloud: expected an (N, {len(field_names)}) array, got shape {pts.shape}"
        )
    msg = PointCloud2()
    if header is not None:
        msg.header = header
    else:
        msg.header.frame_id = frame_id
        if stamp is not None:
            msg.header.stamp = stamp
    msg.height = 1
    msg.width = pts.shape[0]
    msg.fields = [
        PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
        for i, name in enumerate(field_names)
    ]
    msg.is_bigendian = False
    msg.point_step = 4 * len(field_names)
    msg.row_step = msg.point_step * msg.width
    msg.is_dense = bool(np.isfinite(pts).all())
    msg.data = pts.tobytes()
    return msg


def make_structured_cloud(
    array: np.ndarray, frame_id: str = "", stamp: object | None = None
) -> PointCloud2:
    """PointCloud2 from a structured numpy array (its offsets, padding and itemsize kept).

    Handy to build test inputs with mixed types or padding; little-endian types only.
    """
    dtype = array.dtype
    if dtype.names is None:
        raise InputError("make_structured_cloud: expected a structured array")
    fields = []
    for name in dtype.names:
        sub, offset = dtype.fields[name][:2]
        base, count = (sub.base, int(np.prod(sub.shape))) if sub.shape else (sub, 1)
        code = _KIND_SIZE_TO_POINTFIELD.get((base.kind, base.itemsize))
        if code is None or base.byteorder == ">":
            raise InputError(f"make_structured_cloud: field '{name}' has unsupported type {base}")
        fields.append(PointField(name=name, offset=offset, datatype=code, count=count))
    msg = PointCloud2()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.height = 1
    msg.width = array.shape[0]
    msg.fields = fields
    msg.is_bigendian = False
    msg.point_step = dtype.itemsize
    msg.row_step = dtype.itemsize * array.shape[0]
    msg.is_dense = False
    msg.data = np.ascontiguousarray(array).tobytes()
    return msg
