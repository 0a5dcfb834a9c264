"""ROS 2 layer: the ``radar_enhancer`` node and message conversions.

Only this subpackage imports rclpy and ROS message types; it is kept import-light (no torch)
so that ``radar_diffusion_ros.ros.pointcloud2`` can be used on its own.
"""
