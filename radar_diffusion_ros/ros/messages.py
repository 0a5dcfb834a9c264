"""Small ROS message conversions: stamps, poses, mono8 images, and a reasoned InputError."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Image

from radar_diffusion_ros.core.geometry import make_pose
from radar_diffusion_ros.errors import InputError

__all__ = ["MessageError", "make_mono8", "pose_to_matrix", "stamp_to_sec"]


class MessageError(InputError):
    """A message that cannot be used; ``reason`` is a short key counted in diagnostics."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def stamp_to_sec(stamp: Time) -> float:
    """builtin_interfaces/Time -> float seconds (float64 keeps ~100 ns over decades)."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def pose_to_matrix(pose: Pose) -> np.ndarray:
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


def make_mono8(image: np.ndarray, header: object | None = None) -> Image:
    """sensor_msgs/Image (mono8) from a 2-D uint8 array, filled through the bytes path."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 2:
        raise InputError(f"make_mono8: expected a 2-D array, got shape {img.shape}")
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = int(img.shape[0]), int(img.shape[1])
    msg.encoding = "mono8"
    msg.is_bigendian = 0
    msg.step = msg.width
    msg.data = img.tobytes()
    return msg
