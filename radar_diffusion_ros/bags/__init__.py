"""rosbag2 files through rosbags, without rclpy: read, convert (vod2bag), enhance offline
(enhance-bag) and read as a Dataset (evaluate --bag). Live playing and recording, which need
rclpy, are in ``radar_diffusion_ros.ros``."""

from __future__ import annotations
