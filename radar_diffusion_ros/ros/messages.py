"""mono8 images as sensor_msgs/Image; stamps, poses and MessageError (ROS-free, in
``message_fields``) re-exported for the node."""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import Image

from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.runtime.message_fields import MessageError, pose_to_matrix, stamp_to_sec

__all__ = ["MessageError", "make_mono8", "pose_to_matrix", "stamp_to_sec"]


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
