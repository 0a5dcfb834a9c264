"""The four topics of a converted drive, written the same way by every dataset converter.

``vod2bag`` and ``astyx2bag`` both write ``/radar/points`` and ``/lidar/points``
(PointCloud2, float32 fields), ``/odom`` (nav_msgs/Odometry, ``odom`` -> ``radar``) and one
``/tf_static`` (``radar`` -> ``lidar``); :class:`DriveWriter` holds their connections on an
open rosbags Writer so the two converters differ only in where frames and stamps come from.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from radar_diffusion_ros import topics
from radar_diffusion_ros.bags.messages import cloud_message, header_message
from radar_diffusion_ros.errors import DatasetError

__all__ = ["TOPICS", "DriveWriter", "odometry_message", "tf_static_message"]

TOPICS = {
    "radar": (topics.RADAR_TOPIC, topics.CLOUD_TYPE),
    "lidar": (topics.LIDAR_TOPIC, topics.CLOUD_TYPE),
    "odom": (topics.ODOM_TOPIC, topics.ODOM_TYPE),
    "tf_static": (topics.TF_STATIC_TOPIC, topics.TF_TYPE),
}


def _pose_parts(ts: Any, M: np.ndarray) -> tuple[np.ndarray, Any]:
    """(translation, Quaternion) of a 4x4 rigid transform."""
    x, y, z, w = Rotation.from_matrix(M[:3, :3]).as_quat()
    q = ts.types["geometry_msgs/msg/Quaternion"](x=float(x), y=float(y), z=float(z), w=float(w))
    return M[:3, 3].astype(float), q


def odometry_message(ts: Any, stamp_ns: int, T_odom_radar: np.ndarray) -> Any:
    """nav_msgs/Odometry of the radar in ``odom`` (zero twist: the node reads the pose only)."""
    T = ts.types
    p, q = _pose_parts(ts, T_odom_radar)
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]), orientation=q
    )
    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    return T["nav_msgs/msg/Odometry"](
        header=header_message(ts, stamp_ns, "odom"),
        child_frame_id="radar",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose, covariance=np.zeros(36, dtype=np.float64)
        ),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
            covariance=np.zeros(36, dtype=np.float64),
        ),
    )


def tf_static_message(ts: Any, stamp_ns: int, T_radar_lidar: np.ndarray) -> Any:
    """tf2_msgs/TFMessage with the one transform ``radar`` -> ``lidar``."""
    T = ts.types
    p, q = _pose_parts(ts, T_radar_lidar)
    tr = T["geometry_msgs/msg/Transform"](
        translation=T["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2]), rotation=q
    )
    stamped = T["geometry_msgs/msg/TransformStamped"](
        header=header_message(ts, stamp_ns, "radar"), child_frame_id="lidar", transform=tr
    )
    return T["tf2_msgs/msg/TFMessage"](transforms=[stamped])


class DriveWriter:
    """The drive's topics on an open rosbags ``writer``; ``messages`` counts them by topic."""

    def __init__(self, writer: Any, ts: Any) -> None:
        self.writer, self.ts = writer, ts
        self.conns = {
            key: writer.add_connection(name, msgtype, typestore=ts)
            for key, (name, msgtype) in TOPICS.items()
        }
        self.messages = {name: 0 for name, _ in TOPICS.values()}
        self._extrinsic: np.ndarray | None = None

    def put(self, key: str, stamp_ns: int, msg: Any) -> None:
        """Serialise ``msg`` on topic ``key`` (of TOPICS), received at ``stamp_ns``."""
        name, msgtype = TOPICS[key]
        self.writer.write(self.conns[key], int(stamp_ns), self.ts.serialize_cdr(msg, msgtype))
        self.messages[name] += 1

    def extrinsic(self, stamp_ns: int, T_radar_lidar: np.ndarray, where: str) -> None:
        """/tf_static at the first frame; a later frame (``where`` names it) with another
        extrinsic is refused: /tf_static holds one, and every frame would be scored with it."""
        if self._extrinsic is None:
            self.put("tf_static", stamp_ns, tf_static_message(self.ts, stamp_ns, T_radar_lidar))
            self._extrinsic = np.array(T_radar_lidar, dtype=np.float64)
        elif not np.allclose(T_radar_lidar, self._extrinsic, atol=1e-6):
            raise DatasetError(
                f"{where} has another LiDAR-to-radar extrinsic than the first frame (several "
                "sensor rigs in one folder); a bag holds one: convert one rig's frames at a "
                "time (--frames A:B)"
            )

    def frame(
        self,
        stamp_ns: int,
        radar: np.ndarray,
        radar_fields: tuple[str, ...],
        lidar: np.ndarray,
        pose: np.ndarray | None,
        odom_first: bool = False,
    ) -> None:
        """One frame at ``stamp_ns``: radar cloud, LiDAR scan and (unless ``pose`` is None)
        odometry, all stamped alike; ``odom_first`` writes the pose before the cloud (mcap
        keeps that order for equal stamps, so the node knows the pose when the cloud comes)."""
        ts = self.ts
        if odom_first and pose is not None:
            self.put("odom", stamp_ns, odometry_message(ts, stamp_ns, pose))
        cloud = cloud_message(ts, header_message(ts, stamp_ns, "radar"), radar, radar_fields)
        self.put("radar", stamp_ns, cloud)
        header = header_message(ts, stamp_ns, "lidar")
        scan = cloud_message(ts, header, lidar, topics.LIDAR_FIELDS)
        self.put("lidar", stamp_ns, scan)
        if not odom_first and pose is not None:
            self.put("odom", stamp_ns, odometry_message(ts, stamp_ns, pose))
