"""End-to-end latency and sustained rate of the radar_enhancer node, as JSON lines.

    python benchmarks/bench_node.py --rates 13 20 --duration 15
    python benchmarks/bench_node.py --model models/radar_diffusion_tiny.ts --steps 5

The node runs as its own process (as with ``ros2 run``); this script publishes radar clouds
(~250 points in the FOV) and odometry at each rate and times every enhanced cloud from the
moment its radar message was published to the moment it arrives. Per rate it reports the
input and output rates, the fraction of frames dropped (latest-frame-wins), and latency
percentiles; ``latency_drift_ms`` compares the median latency of the last third with the first
third (a queue would make it grow). DDS stays on loopback on a domain of its own. Without
``--model`` and no shipped model, an untrained export of the shipped architecture (tiny
preset, 256 x 256) is timed: the weights do not change the cost.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 30))


def _untrained_model(path: Path) -> Path:
    import torch

    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.core.networks import build_network
    from radar_diffusion_ros.export import export_model

    torch.manual_seed(0)
    cfg = Config()
    return export_model(build_network(cfg.model), cfg, path)


def _cloud(rng: np.random.Generator, n: int = 250) -> np.ndarray:
    r = rng.uniform(2.0, 28.0, n)
    a = np.radians(rng.uniform(-55.0, 55.0, n))
    return np.stack([r * np.cos(a), r * np.sin(a), rng.uniform(-0.5, 1.5, n)], 1).astype(np.float32)


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def run_rate(rate: float, duration: float, peer, pubs, received: dict, sent: dict) -> dict:
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry

    from radar_diffusion_ros.ros.pointcloud2 import make_cloud

    radar_pub, odom_pub = pubs
    rng = np.random.default_rng(int(rate * 1000))
    received.clear()
    sent.clear()
    t_stamp = 10_000.0 + time.time() % 1000  # stamps move forward between rates
    period = 1.0 / rate
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < duration:
        target = start + k * period
        delay = target - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        stamp = t_stamp + k * period
        for dt in (-0.01, 0.01):
            odom = Odometry()
            s = stamp + dt
            odom.header.stamp = Time(sec=int(s), nanosec=int((s % 1) * 1e9))
            odom.pose.pose.position.x = 5.0 * s % 1000
            odom.pose.pose.orientation.w = 1.0
            odom_pub.publish(odom)
        msg = make_cloud(_cloud(rng), "radar", Time(sec=int(stamp), nanosec=int((stamp % 1) * 1e9)),
                         ("x", "y", "z"))  # fmt: skip
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        sent[key] = time.monotonic()
        radar_pub.publish(msg)
        k += 1
    time.sleep(2.0)  # let the last inference finish
    lat = [received[key] - sent[key] for key in sorted(received) if key in sent]
    third = max(len(lat) // 3, 1)
    elapsed = k * period
    return {
        "input_hz": round(k / elapsed, 2),
        "output_hz": round(len(lat) / elapsed, 2),
        "frames_in": k,
        "frames_out": len(lat),
        "dropped_fraction": round(1.0 - len(lat) / k, 3) if k else None,
        "latency_ms_median": round(1e3 * _percentile(lat, 50), 1),
        "latency_ms_p90": round(1e3 * _percentile(lat, 90), 1),
        "latency_ms_max": round(1e3 * max(lat), 1) if lat else None,
        "latency_drift_ms": round(
            1e3 * (statistics.median(lat[-third:]) - statistics.median(lat[:third])), 1
        )
        if lat
        else None,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, default=None, help="exported model (.ts)")
    parser.add_argument("--steps", type=int, default=0, help="sampling steps (0: model's)")
    parser.add_argument("--rates", type=float, nargs="+", default=[13.0], help="input Hz")
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per rate")
    parser.add_argument("--threads", type=int, default=0, help="node torch threads (0: default)")
    args = parser.parse_args()

    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import PointCloud2

    from radar_diffusion_ros.enhancer import default_model_path
    from radar_diffusion_ros.ros.live import EnhancerProcess
    from radar_diffusion_ros.ros.play import ros_node
    from radar_diffusion_ros.topics import ENHANCED_TOPIC, ODOM_TOPIC, RADAR_TOPIC

    domain = int(os.environ["ROS_DOMAIN_ID"])
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model or default_model_path()
        untrained = not model.is_file()
        if untrained:
            model = _untrained_model(Path(tmp) / "untrained_tiny.ts")
        params = {
            "model_path": str(model),
            "sampling_steps": args.steps,
            "torch_threads": args.threads,
        }
        # The node as its own process, started, awaited and stopped by the library's harness
        # (the one the demo and the node-vs-offline test use).
        node_proc = EnhancerProcess(params, domain, Path(tmp) / "node.log")
        with node_proc, ros_node("bench_peer", domain) as peer:
            received: dict = {}
            sent: dict = {}
            reliable = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)

            def on_out(msg: PointCloud2) -> None:
                received[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.monotonic()

            peer.create_subscription(PointCloud2, ENHANCED_TOPIC, on_out, reliable)
            pubs = (
                peer.create_publisher(PointCloud2, RADAR_TOPIC, reliable),
                peer.create_publisher(Odometry, ODOM_TOPIC, reliable),
            )
            executor = SingleThreadedExecutor(context=peer.context)
            executor.add_node(peer)
            spin = threading.Thread(target=executor.spin, daemon=True)
            spin.start()
            try:
                while pubs[0].get_subscription_count() == 0:
                    time.sleep(0.05)
                ready = next(ln for ln in node_proc.log_text().splitlines() if "ready:" in ln)
                for rate in args.rates:
                    result = run_rate(rate, args.duration, peer, pubs, received, sent)
                    result.update(
                        rate_hz=rate,
                        model=str(model) + (" (untrained, same architecture)" if untrained else ""),
                        node=ready.split("ready: ", 1)[-1],
                    )
                    print(json.dumps(result), flush=True)
            finally:
                executor.shutdown(timeout_sec=2.0)
                spin.join(timeout=5.0)
    return 0 if node_proc.returncode in (0, None) else 1


if __name__ == "__main__":
    sys.exit(main())
