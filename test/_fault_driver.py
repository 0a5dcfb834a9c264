"""A radar driver for fault tests: radar clouds at 13 Hz and odometry in one of several modes,
published in real time on the caller's rclpy node, with stamps on a clock of its own (so a
test can jump it). Run as a script it is a driver process of its own (a restarted driver):
``python test/_fault_driver.py SECONDS T0`` on the domain in ``ROS_DOMAIN_ID``; it prints the
monotonic time of its first radar message.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2

from radar_diffusion_ros.ros.pointcloud2 import make_cloud

RADAR_HZ = 13.0
RELIABLE = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)


def to_time(t: float) -> Time:
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=min(round((t - sec) * 1e9), 999_999_999))


def odom_msg(t: float) -> Odometry:
    """Straight drive along x at 2 m/s."""
    msg = Odometry()
    msg.header.stamp = to_time(t)
    msg.header.frame_id = "odom"
    msg.child_frame_id = "base_link"
    msg.pose.pose.position.x = 2.0 * t
    msg.pose.pose.orientation.w = 1.0
    return msg


def radar_cloud(t: float, seed: int) -> PointCloud2:
    rng = np.random.default_rng(seed)
    pts = np.stack(
        [rng.uniform(2, 25, 150), rng.uniform(-8, 8, 150), rng.uniform(-0.5, 1.5, 150)], axis=1
    ).astype(np.float32)
    msg = make_cloud(pts, "radar_front", None, ("x", "y", "z"))
    msg.header.stamp = to_time(t)
    return msg


@dataclass
class Driver:
    """Publishes on ``node``; ``stamp0`` is the stamp clock at the first phase's start."""

    node: object
    stamp0: float
    sent: list[float] = field(default_factory=list)  # monotonic time of each radar message

    def __post_init__(self) -> None:
        self.radar_pub = self.node.create_publisher(PointCloud2, "radar/points", RELIABLE)
        self.odom_pub = self.node.create_publisher(Odometry, "odom", RELIABLE)
        self._wall0 = time.monotonic()
        self._seed = 0

    def stamp(self, wall: float) -> float:
        return self.stamp0 + (wall - self._wall0)

    def jump(self, seconds: float) -> None:
        """The stamp clock jumps (a looping bag, a clock reset)."""
        self.stamp0 += seconds

    def phase(self, seconds: float, odom: str = "normal") -> tuple[float, float]:
        """``seconds`` of radar at 13 Hz with odometry ``normal`` (50 Hz, on time),
        ``none`` (an outage) or ``slow`` (5 Hz, each message 150 ms after its stamp).
        Returns the phase's (start, end) monotonic times."""
        start = time.monotonic()
        events = [(k / RADAR_HZ, "radar", 0.0) for k in range(int(seconds * RADAR_HZ))]
        if odom == "normal":
            events += [(k / 50.0, "odom", 0.0) for k in range(int(seconds * 50.0))]
        elif odom == "slow":
            events += [(k / 5.0 + 0.15, "odom", -0.15) for k in range(int(seconds * 5.0))]
        elif odom != "none":
            raise ValueError(odom)
        events.sort(key=lambda e: e[0])
        for offset, kind, stamp_shift in events:
            due = start + offset
            time.sleep(max(0.0, due - time.monotonic()))
            stamp = self.stamp(due + stamp_shift)
            if kind == "radar":
                self._seed += 1
                self.radar_pub.publish(radar_cloud(stamp, self._seed))
                self.sent.append(time.monotonic())
            else:
                self.odom_pub.publish(odom_msg(stamp))
        end = start + seconds
        time.sleep(max(0.0, end - time.monotonic()))
        return start, end


def main(argv: list[str]) -> int:
    import rclpy

    seconds, stamp0 = float(argv[0]), float(argv[1])
    rclpy.init()
    node = rclpy.create_node("fault_driver_restarted")
    try:
        driver = Driver(node, stamp0)
        end = time.monotonic() + 10.0
        while driver.radar_pub.get_subscription_count() == 0 and time.monotonic() < end:
            time.sleep(0.02)
        driver.phase(seconds)
        print(f"first_radar {driver.sent[0]:.6f}", flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
