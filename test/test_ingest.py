"""The input side shared by the node and enhance-bag: NodeConfig and Ingest, without ROS."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("sensor_msgs")

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry

from radar_diffusion_ros.core.geometry import pose_from_xyzrpy
from radar_diffusion_ros.errors import ConfigError
from radar_diffusion_ros.ros.pointcloud2 import make_cloud
from radar_diffusion_ros.runtime.ingest import Ingest, NodeConfig


def cloud(t: float, pts: np.ndarray | None = None, frame_id: str = "radar"):
    pts = np.array([[5.0, 1.0, 0.2]] * 3, np.float32) if pts is None else pts
    sec = int(t)
    return make_cloud(pts, frame_id, Time(sec=sec, nanosec=round((t - sec) * 1e9)), ("x", "y", "z"))


def odom(t: float, x: float = 0.0, frame: str = "odom", child: str = "base_link") -> Odometry:
    msg = Odometry()
    sec = int(t)
    msg.header.stamp = Time(sec=sec, nanosec=round((t - sec) * 1e9))
    msg.header.frame_id, msg.child_frame_id = frame, child
    msg.pose.pose.position.x = x
    msg.pose.pose.orientation.w = 1.0
    return msg


def test_node_config_validates_like_the_node():
    assert NodeConfig().radar_to_base == (0.0,) * 6
    cfg = NodeConfig.from_parameters({"num_frames": 3, "radar_to_base": [1, 0, 0, 0, 0, 0], "x": 1})
    assert cfg.num_frames == 3 and cfg.radar_to_base == (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    bad = {
        "odom_tolerance": {"odom_tolerance": float("nan")},
        "max_frame_age": {"max_frame_age": 0.0},
        "max_points": {"max_points": 0},
        "num_frames": {"num_frames": 0},
        "radar_to_base": {"radar_to_base": (0.0, 0.0)},
        "radar_height": {"radar_height": -0.5},
    }
    for key, kwargs in bad.items():
        with pytest.raises(ConfigError, match=key):
            NodeConfig(**kwargs)
    # radar_height 0 leaves the mount to the model; any other value is passed on
    assert NodeConfig().mount_height is None and NodeConfig(radar_height=1.55).mount_height == 1.55


def test_radar_checks_count_reasons_and_drop_nonfinite_points():
    ing = Ingest(NodeConfig(max_points=10))
    assert ing.radar(cloud(1.0), 0.0).accepted
    pts = np.array([[5, 1, 0], [np.nan, 0, 0], [6, np.inf, 0]], np.float32)
    assert ing.radar(cloud(1.1, pts), 0.1).accepted and ing.nonfinite_points == 2
    assert ing.buffer.frames[-1].points.shape == (1, 6)  # x, y, z, RCS, v_r, v_r_compensated
    r = ing.radar(cloud(1.2, np.full((2, 3), np.nan, np.float32)), 0.2)
    assert (r.accepted, r.reason) == (False, "empty") and "no finite points" in r.message
    r = ing.radar(cloud(1.1), 0.3)
    assert r.reason == "repeated_stamp"
    r = ing.radar(cloud(1.4, np.zeros((11, 3), np.float32)), 0.4)
    assert r.reason == "too_many_points"
    r = ing.radar(cloud(0.5), 0.5)  # stamp went back: accepted, buffer reset
    assert r.accepted and r.reset
    assert ing.radar_in == 6 and ing.accepted == 3
    assert dict(ing.skipped) == {"empty": 1, "repeated_stamp": 1, "too_many_points": 1}


def test_radar_frame_override_and_token():
    ing = Ingest(NodeConfig(radar_frame="radar_link"))
    msg = cloud(2.0, frame_id="front")
    ing.radar(msg, 0.0)
    frame = ing.buffer.frames[-1]
    assert frame.frame_id == "radar_link" and frame.token is msg.header
    ing.radar(cloud(2.1), 0.1, token="mine")
    assert ing.buffer.frames[-1].token == "mine"


def test_odometry_frame_filters_extrinsic_and_bad_poses():
    T_base_radar = (1.0, 0.5, 0.0, 0.0, 0.0, 0.3)
    ing = Ingest(NodeConfig(odom_frame="odom", base_frame="base_link", radar_to_base=T_base_radar))
    r = ing.odometry(odom(1.0, frame="map"))
    assert (r.accepted, r.reason) == (False, "wrong_frame") and "'map'" in r.message
    r = ing.odometry(odom(1.0, child="imu"))
    assert (r.accepted, r.reason) == (False, "wrong_child_frame") and "'imu'" in r.message
    zero_q = odom(1.0)
    zero_q.pose.pose.orientation.w = 0.0
    assert ing.odometry(zero_q).reason == "zero_quaternion"
    assert ing.odometry(odom(1.0, x=2.0)).accepted
    assert ing.odom_in == 4 and dict(ing.odom_skipped) == {
        "wrong_frame": 1,
        "wrong_child_frame": 1,
        "zero_quaternion": 1,
    }
    ing.radar(cloud(1.0), 0.0)
    batch = ing.buffer.take(0.0)
    expected = pose_from_xyzrpy(2.0, 0, 0, 0, 0, 0) @ pose_from_xyzrpy(*T_base_radar)
    np.testing.assert_allclose(batch.poses[-1], expected, atol=1e-12)


def test_without_odometry_messages_are_ignored_and_frames_go_at_once():
    ing = Ingest(NodeConfig(use_odometry=False))
    r = ing.odometry(odom(1.0))
    assert not r.accepted and r.reason == "" and ing.odom_in == 0
    ing.radar(cloud(1.0), 0.0)
    batch = ing.buffer.take(0.0)
    assert batch is not None and batch.newest_has_pose


def test_odometry_after_the_radar_and_too_late():
    """Odometry that reaches the radar stamp within the tolerance gives it a pose; one that
    comes later than the tolerance finds the frame already taken without."""
    ing = Ingest(NodeConfig(odom_tolerance=0.1))
    ing.odometry(odom(0.9, x=0.0))
    ing.radar(cloud(1.0), arrival=10.0)
    assert ing.buffer.take(10.05) is None  # waits: odometry does not reach 1.0 yet
    ing.odometry(odom(1.1, x=2.0))  # arrives after the radar, within the wait
    batch = ing.buffer.take(10.06)
    assert batch.newest_has_pose and batch.poses[-1][0, 3] == pytest.approx(1.0)
    ing.radar(cloud(2.0), arrival=11.0)
    assert ing.buffer.take(11.05) is None
    late = ing.buffer.take(11.2)  # the tolerance ran out first
    assert late is not None and not late.newest_has_pose  # too far past odometry at 1.1
    ing.odometry(odom(2.1, x=3.0))  # the late odometry: nothing is pending any more
    assert ing.buffer.take(11.3) is None
