"""rosbags messages built from numpy: what the bag writers (vod2bag, enhance-bag) store."""

from __future__ import annotations

from typing import Any

import numpy as np

from radar_diffusion_ros.topics import CLOUD_TYPE

__all__ = ["cloud_message", "header_message"]


def cloud_message(ts: Any, header: Any, points: np.ndarray, names: tuple[str, ...]) -> Any:
    """PointCloud2 of float32 fields from an (N, len(names)) array, via a structured array."""
    T = ts.types
    points = np.asarray(points, dtype=np.float32)
    dtype = np.dtype([(n, "<f4") for n in names])
    rec = np.empty(points.shape[0], dtype=dtype)
    for k, n in enumerate(names):
        rec[n] = points[:, k]
    PointField = T["sensor_msgs/msg/PointField"]
    fields = [
        PointField(name=n, offset=4 * k, datatype=PointField.FLOAT32, count=1)
        for k, n in enumerate(names)
    ]
    return T[CLOUD_TYPE](
        header=header,
        height=1,
        width=int(rec.size),
        fields=fields,
        is_bigendian=False,
        point_step=dtype.itemsize,
        row_step=dtype.itemsize * int(rec.size),
        data=np.frombuffer(rec.tobytes(), dtype=np.uint8),
        is_dense=bool(np.isfinite(points).all()),
    )


def header_message(ts: Any, stamp_ns: int, frame_id: str) -> Any:
    """std_msgs/Header at ``stamp_ns`` (integer nanoseconds)."""
    T = ts.types
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)
