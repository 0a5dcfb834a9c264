"""ROS 2 node ``radar_enhancer``: radar PointCloud2 + odometry in, dense PointCloud2 out.

Subscription callbacks only parse and buffer (cheap numpy); one worker thread runs the
Enhancer on the newest frame, so inference never blocks the executor. The latest frame
wins: frames that arrive while the worker is busy are counted as dropped (they still
contribute to later multi-frame aggregates); nothing queues without bound.
"""

from __future__ import annotations

import collections
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image, PointCloud2

from radar_diffusion_ros.core.frame_buffer import Batch, FrameBuffer
from radar_diffusion_ros.core.geometry import pose_from_xyzrpy
from radar_diffusion_ros.errors import ConfigError, InputError, RadarDiffusionError
from radar_diffusion_ros.ros.messages import MessageError, make_mono8, pose_to_matrix, stamp_to_sec
from radar_diffusion_ros.ros.pointcloud2 import make_cloud, read_points

__all__ = ["NODE_NAME", "PARAMETERS", "EnhancerNode", "main", "make_qos"]

NODE_NAME = "radar_enhancer"
QOS_CHOICES = ("sensor_data", "best_effort", "reliable")
# Parameters applied while running; every other parameter is read-only after start-up.
RUNTIME_PARAMETERS = ("sampling_steps", "seed", "threshold")


def make_qos(name: str, depth: int) -> QoSProfile:
    """QoS profile by name, keep-last ``depth``, volatile: ``sensor_data`` and ``best_effort``
    (best effort: matches any publisher, never blocks) or ``reliable``."""
    if name not in QOS_CHOICES:
        raise ConfigError(f"QoS {name!r} is not one of {', '.join(QOS_CHOICES)}")
    if depth < 1:
        raise ConfigError(f"QoS depth must be >= 1, got {depth}")
    reliability = (
        ReliabilityPolicy.RELIABLE if name == "reliable" else ReliabilityPolicy.BEST_EFFORT
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=reliability,
        durability=DurabilityPolicy.VOLATILE,
    )


def _describe(text: str, read_only: bool = True, **ranges: Any) -> ParameterDescriptor:
    return ParameterDescriptor(description=text, read_only=read_only, **ranges)


# name -> (default, description, read_only, extra descriptor fields)
PARAMETERS: dict[str, tuple[Any, str, bool, dict[str, Any]]] = {
    "model_path": ("", "exported model (.ts); empty: the shipped model", True, {}),
    "device": ("auto", "auto, cpu or cuda", True, {}),
    "sampling_steps": (
        0,
        "reverse-SDE steps, 1..T of the model; 0: the model's default",
        False,
        {"integer_range": [IntegerRange(from_value=0, to_value=100000, step=1)]},
    ),
    "seed": (0, "sampling noise seed (same input + seed -> same output)", False, {}),
    "threshold": (
        0.0,
        "output grey level (1..255) at or above which a pixel becomes a point; 0: model's",
        False,
        {"floating_point_range": [FloatingPointRange(from_value=0.0, to_value=255.0)]},
    ),
    "num_frames": (5, "radar frames aggregated into one BEV (pose-aligned)", True, {}),
    "radar_frame": ("", "frame_id of the output; empty: the input cloud's frame_id", True, {}),
    "odom_frame": ("", "expected odometry header.frame_id; empty: accept any", True, {}),
    "base_frame": ("", "expected odometry child_frame_id; empty: accept any", True, {}),
    "radar_to_base": (
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "radar pose in the base frame (T_base_radar): x y z [m] roll pitch yaw [rad]",
        True,
        {},
    ),
    "use_odometry": (True, "align frames with odometry; false: assume a static radar", True, {}),
    "odom_tolerance": (0.1, "seconds to wait for / extrapolate odometry", True, {}),
    "max_frame_age": (1.0, "frames older than this (s) before the newest are not used", True, {}),
    "max_points": (200000, "radar clouds with more points are skipped", True, {}),
    "torch_threads": (0, "torch intra-op threads; 0: torch's default", True, {}),
    "radar_qos": ("sensor_data", "radar subscription QoS: " + ", ".join(QOS_CHOICES), True, {}),
    "radar_qos_depth": (5, "radar subscription queue depth", True, {}),
    "odom_qos": ("sensor_data", "odometry subscription QoS", True, {}),
    "odom_qos_depth": (50, "odometry subscription queue depth", True, {}),
    "output_qos": ("reliable", "enhanced cloud / debug image publisher QoS", True, {}),
    "output_qos_depth": (5, "publisher queue depth", True, {}),
    "publish_bev": (False, "also publish radar/enhanced_bev (mono8, input | output)", True, {}),
    "diagnostics_period": (1.0, "seconds between /diagnostics messages", True, {}),
    "warmup_runs": (2, "inferences on a synthetic frame at start-up (JIT warm-up)", True, {}),
}


class _Stats:
    """Counters shared by the callbacks and the worker (guarded by one lock)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.counts: collections.Counter[str] = collections.Counter()
        self.skipped: collections.Counter[str] = collections.Counter()  # radar, by reason
        self.odom_skipped: collections.Counter[str] = collections.Counter()
        self.latencies: collections.deque[float] = collections.deque(maxlen=200)
        self.timings: dict[str, float] = {}
        self.last_steps = 0
        self.last_frames = 0

    def add(self, key: str, n: int = 1) -> None:
        with self.lock:
            self.counts[key] += n


class EnhancerNode(Node):
    """The ``radar_enhancer`` node. ``enhancer`` injects a ready Enhancer (tests, tools);
    otherwise it is loaded from ``model_path``. Raises RadarDiffusionError on bad set-up."""

    def __init__(self, enhancer: Any | None = None, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        for name, (default, text, read_only, extra) in PARAMETERS.items():
            self.declare_parameter(name, default, _describe(text, read_only, **extra))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self._params = p

        self._T_base_radar = self._extrinsic(p["radar_to_base"])
        for key in ("odom_tolerance", "max_frame_age", "diagnostics_period"):
            if not (math.isfinite(p[key]) and p[key] >= 0):
                raise ConfigError(f"parameter {key} must be a finite number >= 0, got {p[key]}")
        if p["diagnostics_period"] <= 0 or p["max_frame_age"] <= 0:
            raise ConfigError("parameters diagnostics_period and max_frame_age must be > 0")
        if p["max_points"] < 1:
            raise ConfigError(f"parameter max_points must be >= 1, got {p['max_points']}")
        radar_qos = make_qos(p["radar_qos"], p["radar_qos_depth"])
        odom_qos = make_qos(p["odom_qos"], p["odom_qos_depth"])
        out_qos = make_qos(p["output_qos"], p["output_qos_depth"])

        if p["torch_threads"] < 0:
            raise ConfigError(f"parameter torch_threads must be >= 0, got {p['torch_threads']}")
        if p["torch_threads"] > 0:
            import torch

            torch.set_num_threads(int(p["torch_threads"]))

        self._enh = enhancer if enhancer is not None else self._load(p)
        self._enh_lock = threading.Lock()
        self._default_steps = int(self._enh.steps)
        self._default_threshold = self._enh.threshold
        self._apply_initial(p)
        self._enh.warm_up(int(p["warmup_runs"]))
        model_frames = int(self._enh.config.bev.num_frames)
        if p["num_frames"] < 1:
            raise ConfigError(f"parameter num_frames must be >= 1, got {p['num_frames']}")
        if p["num_frames"] != model_frames:
            self.get_logger().warning(
                f"num_frames {p['num_frames']} differs from the model's {model_frames}"
            )

        self._buffer = FrameBuffer(
            num_frames=p["num_frames"],
            odom_tolerance=p["odom_tolerance"],
            max_age=p["max_frame_age"],
            use_odometry=p["use_odometry"],
        )
        self._cond = threading.Condition()
        self._stats = _Stats()
        self._stop = threading.Event()

        inputs = MutuallyExclusiveCallbackGroup()
        self._pub = self.create_publisher(PointCloud2, "radar/enhanced_points", out_qos)
        self._bev_pub = (
            self.create_publisher(Image, "radar/enhanced_bev", out_qos)
            if p["publish_bev"]
            else None
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(
            PointCloud2, "radar/points", self._on_radar, radar_qos, callback_group=inputs
        )
        if p["use_odometry"]:
            self.create_subscription(
                Odometry, "odom", self._on_odom, odom_qos, callback_group=inputs
            )
        self._diag_last = (time.monotonic(), collections.Counter())
        self.create_timer(
            p["diagnostics_period"],
            self._publish_diagnostics,
            callback_group=MutuallyExclusiveCallbackGroup(),
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._worker = threading.Thread(target=self._work, name="radar_enhancer", daemon=True)
        self._worker.start()
        self.get_logger().info(
            f"ready: model {getattr(self, '_model_path', 'injected')}, "
            f"device {getattr(self._enh, 'device', p['device'])}, steps {self._enh.steps}/"
            f"{self._enh.max_steps}, {p['num_frames']} frames"
        )

    # --- set-up -----------------------------------------------------------------------

    @staticmethod
    def _extrinsic(values: Any) -> np.ndarray:
        vals = [float(v) for v in values]
        if len(vals) != 6 or not all(math.isfinite(v) for v in vals):
            raise ConfigError(
                f"parameter radar_to_base must be 6 finite numbers (x y z roll pitch yaw), "
                f"got {list(values)}"
            )
        return pose_from_xyzrpy(*vals)

    def _load(self, p: dict[str, Any]) -> Any:
        from radar_diffusion_ros.enhancer import Enhancer, default_model_path

        path = Path(p["model_path"]) if p["model_path"] else default_model_path()
        self._model_path = path
        return Enhancer.from_file(path, device=p["device"], seed=int(p["seed"]))

    def _apply_initial(self, p: dict[str, Any]) -> None:
        for name in RUNTIME_PARAMETERS:
            reason = self._apply(name, p[name])
            if reason:
                raise ConfigError(f"parameter {name}: {reason}")

    def _apply(self, name: str, value: Any) -> str | None:
        """Apply one runtime parameter to the Enhancer; the rejection reason, or None."""
        try:
            with self._enh_lock:
                if name == "sampling_steps":
                    self._enh.steps = self._default_steps if value == 0 else int(value)
                elif name == "seed":
                    self._enh.seed = int(value)
                elif name == "threshold":
                    self._enh.threshold = self._default_threshold if value == 0 else float(value)
        except (InputError, ConfigError, ValueError, TypeError) as exc:
            return str(exc)
        return None

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name not in RUNTIME_PARAMETERS:
                continue
            if param.name == "sampling_steps" and not (
                param.value == 0 or 1 <= param.value <= self._enh.max_steps
            ):
                reason = (
                    f"sampling_steps must be between 1 and the model's T = "
                    f"{self._enh.max_steps} (or 0 for the default {self._default_steps}), "
                    f"got {param.value}"
                )
            else:
                reason = self._apply(param.name, param.value)
            if reason:
                self.get_logger().warning(f"rejected {param.name} = {param.value}: {reason}")
                return SetParametersResult(successful=False, reason=reason)
            self.get_logger().info(f"{param.name} set to {param.value}")
        return SetParametersResult(successful=True)

    # --- inputs (executor threads) -----------------------------------------------------

    def _skip(self, counter: collections.Counter[str], reason: str, message: str) -> None:
        with self._stats.lock:
            counter[reason] += 1
        self.get_logger().warning(f"skipped: {message}", throttle_duration_sec=5.0)

    def _on_radar(self, msg: PointCloud2) -> None:
        arrival = time.monotonic()
        self._stats.add("radar_in")
        try:
            pts = read_points(msg, drop_invalid=False, max_points=self._params["max_points"])
        except MessageError as exc:
            self._skip(self._stats.skipped, exc.reason, f"radar cloud: {exc}")
            return
        except Exception as exc:  # never let a malformed message stop the node
            self._skip(self._stats.skipped, "unreadable", f"radar cloud: {exc!r}")
            return
        finite = np.isfinite(pts).all(axis=1)
        if not finite.all():
            self._stats.add("nonfinite_points", int((~finite).sum()))
            pts = pts[finite]
        if pts.shape[0] == 0:
            self._skip(self._stats.skipped, "empty", "radar cloud has no finite points")
            return
        stamp = stamp_to_sec(msg.header.stamp)
        frame_id = self._params["radar_frame"] or msg.header.frame_id
        with self._cond:
            try:
                reset = self._buffer.add_radar(stamp, pts, arrival, frame_id, msg.header)
            except InputError as exc:
                self._skip(self._stats.skipped, "repeated_stamp", f"radar cloud: {exc}")
                return
            self._cond.notify()
        if reset:
            self.get_logger().warning(
                f"radar time went backwards (stamp {stamp:.3f}): frame buffer reset",
                throttle_duration_sec=5.0,
            )

    def _on_odom(self, msg: Odometry) -> None:
        self._stats.add("odom_in")
        p = self._params
        if p["odom_frame"] and msg.header.frame_id != p["odom_frame"]:
            self._skip(
                self._stats.odom_skipped,
                "wrong_frame",
                f"odometry frame_id {msg.header.frame_id!r}, expected {p['odom_frame']!r}",
            )
            return
        if p["base_frame"] and msg.child_frame_id != p["base_frame"]:
            self._skip(
                self._stats.odom_skipped,
                "wrong_child_frame",
                f"odometry child_frame_id {msg.child_frame_id!r}, expected {p['base_frame']!r}",
            )
            return
        try:
            T_odom_base = pose_to_matrix(msg.pose.pose)
        except MessageError as exc:
            self._skip(self._stats.odom_skipped, exc.reason, str(exc))
            return
        stamp = stamp_to_sec(msg.header.stamp)
        with self._cond:
            try:
                reset = self._buffer.add_odometry(stamp, T_odom_base @ self._T_base_radar)
            except InputError as exc:
                self._skip(self._stats.odom_skipped, "invalid", f"odometry: {exc}")
                return
            self._cond.notify()
        if reset:
            self.get_logger().warning(
                f"odometry time went backwards (stamp {stamp:.3f}): buffer reset",
                throttle_duration_sec=5.0,
            )

    # --- worker thread -------------------------------------------------------------------

    def _work(self) -> None:
        while not self._stop.is_set():
            with self._cond:
                now = time.monotonic()
                batch = self._buffer.take(now)
                if batch is None:
                    wait = self._buffer.wait_time(now)
                    self._cond.wait(timeout=0.5 if wait is None else max(wait, 1e-3))
                    continue
            self._process(batch)

    def _process(self, batch: Batch) -> None:
        stats = self._stats
        if not batch.newest_has_pose:
            stats.add("newest_without_pose")
            self.get_logger().warning(
                "no odometry near radar stamp "
                f"{batch.newest.stamp:.3f} within {self._buffer.odom_tolerance} s: "
                "enhancing the newest frame alone",
                throttle_duration_sec=5.0,
            )
        elif batch.without_pose:
            stats.add("older_without_pose", batch.without_pose)
            self.get_logger().warning(
                f"{batch.without_pose} older frame(s) had no odometry and were left out",
                throttle_duration_sec=5.0,
            )
        try:
            with self._enh_lock:
                steps = int(self._enh.steps)
                result = self._enh.enhance(batch.clouds, batch.poses)
        except InputError as exc:
            self._skip(stats.skipped, "rejected_by_enhancer", f"enhancer input: {exc}")
            return
        except Exception as exc:  # keep the node alive; count and report
            stats.add("inference_errors")
            self.get_logger().error(f"inference failed: {exc!r}", throttle_duration_sec=5.0)
            return
        if self._stop.is_set():
            return
        header = batch.newest.token
        header.frame_id = batch.newest.frame_id
        cloud = make_cloud(result.points, header=header)
        image = None
        if self._bev_pub is not None:
            image = make_mono8(np.hstack([result.radar_bev, result.bev]), header)
        # Counted before publishing, so whoever receives the message sees the counters
        # that include it; latency ends when the message is handed to the middleware.
        with stats.lock:
            stats.counts["out"] += 1
            stats.latencies.append(time.monotonic() - batch.newest.arrival)
            stats.timings = dict(result.timings)
            stats.last_steps = steps
            stats.last_frames = len(batch.clouds)
        if not self.context.ok():  # shutting down: the publishers' context is gone
            return
        if image is not None:
            self._bev_pub.publish(image)
        self._pub.publish(cloud)

    # --- diagnostics ---------------------------------------------------------------------

    def diagnostics_snapshot(self) -> dict[str, Any]:
        """Counters and figures reported on /diagnostics (also handy for tests)."""
        s = self._stats
        with s.lock:
            lat = sorted(s.latencies)
            snap: dict[str, Any] = {
                "frames_in": s.counts["radar_in"],
                "frames_out": s.counts["out"],
                "frames_dropped": self._buffer.superseded,
                "frames_skipped": sum(s.skipped.values()),
                "odom_in": s.counts["odom_in"],
                "odom_skipped": sum(s.odom_skipped.values()),
                "nonfinite_points_dropped": s.counts["nonfinite_points"],
                "frames_without_odometry": s.counts["newest_without_pose"],
                "older_frames_without_pose": s.counts["older_without_pose"],
                "inference_errors": s.counts["inference_errors"],
                "buffer_resets": self._buffer.resets,
                "sampling_steps": int(self._enh.steps),
                "last_sampling_steps": s.last_steps,
                "last_frames_aggregated": s.last_frames,
                "max_steps": int(self._enh.max_steps),
                "latency_ms_median": 1e3 * lat[len(lat) // 2] if lat else float("nan"),
                "latency_ms_max": 1e3 * lat[-1] if lat else float("nan"),
            }
            snap.update({f"skipped.{k}": v for k, v in sorted(s.skipped.items())})
            snap.update({f"odom_skipped.{k}": v for k, v in sorted(s.odom_skipped.items())})
            snap.update({f"stage_ms.{k}": 1e3 * v for k, v in sorted(s.timings.items())})
        return snap

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        snap = self.diagnostics_snapshot()
        last_t, last = self._diag_last
        counters = collections.Counter({k: v for k, v in snap.items() if isinstance(v, int)})
        delta = counters - last
        dt = max(now - last_t, 1e-9)
        self._diag_last = (now, counters)
        snap["input_rate_hz"] = delta["frames_in"] / dt
        snap["output_rate_hz"] = delta["frames_out"] / dt
        level, message = DiagnosticStatus.OK, "enhancing"
        if delta["inference_errors"]:
            level, message = DiagnosticStatus.ERROR, "inference failing"
        elif delta["frames_in"] == 0:
            level, message = DiagnosticStatus.WARN, "no radar input"
        elif delta["frames_skipped"] or delta["odom_skipped"]:
            level, message = DiagnosticStatus.WARN, "bad input skipped"
        elif delta["frames_without_odometry"]:
            level, message = DiagnosticStatus.WARN, "odometry missing or late"
        elif delta["frames_dropped"]:
            message = "enhancing (dropping frames to keep up)"
        status = DiagnosticStatus(
            level=level,
            name=f"{self.get_name()}: radar enhancement",
            message=message,
            hardware_id=str(getattr(self._enh, "device", self._params["device"])),
            values=[KeyValue(key=k, value=_fmt(v)) for k, v in snap.items()],
        )
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)

    def destroy_node(self) -> None:
        """Stop the worker (it finishes the inference in progress) before tearing down."""
        self._stop.set()
        if hasattr(self, "_cond"):
            with self._cond:
                self._cond.notify_all()
        if hasattr(self, "_worker") and self._worker.is_alive():
            self._worker.join(timeout=10.0)
        super().destroy_node()


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run radar_diffusion_ros enhancer``. Exit code 1 on start-up
    errors (one log line saying why), 0 on SIGINT/SIGTERM."""
    rclpy.init(args=args)  # installs SIGINT and SIGTERM handlers that shut the context down
    node: EnhancerNode | None = None
    code = 0
    try:
        try:
            node = EnhancerNode()
        except RadarDiffusionError as exc:
            rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {exc}")
            return 1
        except Exception as exc:  # e.g. a parameter of the wrong type in a params file
            rclpy.logging.get_logger(NODE_NAME).fatal(f"cannot start: {type(exc).__name__}: {exc}")
            return 1
        executor = MultiThreadedExecutor(num_threads=2)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
