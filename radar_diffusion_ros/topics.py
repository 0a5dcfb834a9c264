"""Topic names, message types and PointCloud2 field lists: one definition each.

The node subscribes and publishes the relative names (``radar/points``, ...), so a namespace
or a remapping applies to them; bags store the resolved, absolute names (``/radar/points``).
"""

from __future__ import annotations

__all__ = [
    "CLOUD_TYPE",
    "DIAGNOSTICS_TOPIC",
    "DOPPLER_FIELD_NAMES",
    "ENHANCED_BEV_TOPIC",
    "ENHANCED_FIELDS",
    "ENHANCED_TOPIC",
    "LIDAR_FIELDS",
    "LIDAR_TOPIC",
    "ODOM_TOPIC",
    "ODOM_TYPE",
    "RADAR_FIELDS",
    "RADAR_TOPIC",
    "RCS_FIELD_NAMES",
    "TF_STATIC_TOPIC",
    "TF_TYPE",
    "XYZ",
    "relative",
]

RADAR_TOPIC = "/radar/points"  # the node's input radar cloud
ODOM_TOPIC = "/odom"  # the node's input odometry (of the base frame)
ENHANCED_TOPIC = "/radar/enhanced_points"  # the node's output, and the one enhance-bag adds
ENHANCED_BEV_TOPIC = "/radar/enhanced_bev"  # the node's optional debug image
DIAGNOSTICS_TOPIC = "/diagnostics"
LIDAR_TOPIC = "/lidar/points"  # reference LiDAR in converted bags
TF_STATIC_TOPIC = "/tf_static"

CLOUD_TYPE = "sensor_msgs/msg/PointCloud2"
ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"

XYZ = ("x", "y", "z")  # the fields every cloud must have
RADAR_FIELDS = (*XYZ, "RCS", "v_r", "v_r_compensated", "time")  # VoD radar
LIDAR_FIELDS = (*XYZ, "reflectance")
# Radar fields read as RCS and as Doppler (the first present; common driver names): the
# defaults of the node's rcs_fields / doppler_fields. "compensated" in a name: ego-motion-
# compensated already.
RCS_FIELD_NAMES = ("RCS", "rcs", "intensity", "power", "snr")
DOPPLER_FIELD_NAMES = ("v_r_compensated", "v", "velocity", "doppler", "radial_speed", "v_r")
# float32, what the node publishes: value is grey / 255 (the height code), confidence the
# calibrated occupancy probability of the point's pixel (1.0 for models without occupancy).
ENHANCED_FIELDS = (*XYZ, "value", "confidence")


def relative(topic: str) -> str:
    """The node-relative name of an absolute topic (``/radar/points`` -> ``radar/points``)."""
    return topic.lstrip("/")
