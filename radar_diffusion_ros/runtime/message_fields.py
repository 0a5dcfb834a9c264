"""Message fields <-> numpy, for rclpy messages and rosbags' deserialised ones alike.

Everything here reads messages by their field names only (``header.stamp``, ``pose``,
``fields``/``data`` of a PointCloud2), so the node (rclpy messages) and the bag tools
(rosbags' types) share one conversion, and neither rclpy nor a ROS message package is
imported: the bag tools run where ROS is not installed. Building ROS messages stays in
``ros/`` (``ros.pointcloud2.make_cloud``, ``ros.messages.make_mono8``).

PointCloud2 reading goes through a structured dtype built from the message's fields and
``point_step`` (and ``row_step`` for padded rows), so the raw buffer is viewed, never copied,
until the wanted columns are gathered.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from radar_diffusion_ros.core.geometry import make_pose
from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.topics import XYZ

__all__ = [
    "POINTFIELD_DTYPES",
    "MessageError",
    "cloud_dtype",
    "pose_to_matrix",
    "read_points",
    "read_radar_points",
    "stamp_to_sec",
    "structured_view",
]


class MessageError(InputError):
    """A message that cannot be used; ``reason`` is a short key counted in diagnostics."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def stamp_to_sec(stamp: Any) -> float:
    """builtin_interfaces/Time -> float seconds (float64 keeps ~100 ns over decades)."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def pose_to_matrix(pose: Any) -> np.ndarray:
    """geometry_msgs/Pose -> 4x4 float64; the quaternion is normalised.

    Raises MessageError for non-finite values or a (near) zero quaternion, which has no
    rotation: such odometry must be skipped, not turned into an arbitrary pose.
    """
    p, q = pose.position, pose.orientation
    t = np.array([p.x, p.y, p.z], dtype=np.float64)
    quat = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(quat))):
        raise MessageError("non_finite_pose", "odometry pose has NaN or Inf values")
    norm = math.sqrt(float(quat @ quat))
    if norm < 1e-6:
        raise MessageError("zero_quaternion", "odometry orientation is a zero quaternion")
    return make_pose(Rotation.from_quat(quat / norm), t)


# PointField.datatype -> little-endian numpy scalar type.
# The codes are sensor_msgs/PointField's constants (INT8 = 1 ... FLOAT64 = 8).
POINTFIELD_DTYPES: dict[int, np.dtype] = {
    1: np.dtype("i1"),
    2: np.dtype("u1"),
    3: np.dtype("<i2"),
    4: np.dtype("<u2"),
    5: np.dtype("<i4"),
    6: np.dtype("<u4"),
    7: np.dtype("<f4"),
    8: np.dtype("<f8"),
}
_KIND_SIZE_TO_POINTFIELD = {(dt.kind, dt.itemsize): code for code, dt in POINTFIELD_DTYPES.items()}


def cloud_dtype(fields: Sequence[Any], point_step: int) -> np.dtype:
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


def structured_view(msg: Any) -> np.ndarray:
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
    msg: Any,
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


def read_radar_points(
    msg: Any,
    rcs_fields: Sequence[str],
    doppler_fields: Sequence[str],
    max_points: int | None = None,
) -> tuple[np.ndarray, str, str]:
    """``(points, rcs_name, doppler_name)``: (N, 5) float32 x, y, z, RCS and radial velocity
    of a radar cloud, reading the first field of ``rcs_fields`` / ``doppler_fields`` the
    message has (its name returned, "" and a NaN column where it has none). Points are not
    filtered; a NaN attribute is "unknown", not a bad point."""
    view = structured_view(msg)
    xyz = read_points(msg, XYZ, drop_invalid=False, max_points=max_points)
    names = view.dtype.names or ()
    out = np.full((len(xyz), 5), np.nan, np.float32)
    out[:, :3] = xyz
    found = []
    for k, candidates in ((3, rcs_fields), (4, doppler_fields)):
        name = next((n for n in candidates if n in names and view[n].ndim == 1), "")
        if name:
            out[:, k] = view[name]
        found.append(name)
    return out, found[0], found[1]
