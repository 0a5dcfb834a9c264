"""numpy -> sensor_msgs/PointCloud2, our own (``sensor_msgs_py`` is not on PyPI).

Writing assigns ``bytes`` to ``data``: rclpy converts bytes about 60x faster than a numpy
array. Reading (``read_points``, re-exported here) is ROS-free: ``message_fields``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.runtime.message_fields import (
    POINTFIELD_DTYPES,
    cloud_dtype,
    read_points,
    structured_view,
)
from radar_diffusion_ros.topics import ENHANCED_FIELDS

__all__ = [
    "POINTFIELD_DTYPES",
    "cloud_dtype",
    "make_cloud",
    "make_structured_cloud",
    "read_points",
    "structured_view",
]

_KIND_SIZE_TO_POINTFIELD = {(dt.kind, dt.itemsize): code for code, dt in POINTFIELD_DTYPES.items()}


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
