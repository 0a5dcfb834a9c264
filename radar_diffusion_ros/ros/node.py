"""ROS 2 node ``radar_enhancer``: radar PointCloud2 + odometry in, dense PointCloud2 out.

Subscription callbacks only parse and buffer (cheap numpy); one worker thread runs the
Enhancer on the newest frame, so inference never blocks the executor. The latest frame
wins: frames that arrive while the worker is busy are counted as dropped (they still
contribute to later multi-frame aggregates); nothing queues without bound. Per-stage
medians (receive, buffer wait, aggregate, rasterise, sample, decode, PointCloud2, publish)
go to /diagnostics; ``latency_budget`` lets the node lower the sampling steps under load.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image, PointCloud2

from radar_diffusion_ros.core.frame_buffer import Batch
from radar_diffusion_ros.errors import ConfigError, InputError, RadarDiffusionError
from radar_diffusion_ros.machine import cpu_capabilities
from radar_diffusion_ros.ros.diagnostics import NodeStats, health, make_status
from radar_diffusion_ros.ros.messages import make_mono8
from radar_diffusion_ros.ros.parameters import PARAMETERS, RUNTIME_PARAMETERS, describe, make_qos
from radar_diffusion_ros.ros.pointcloud2 import make_cloud
from radar_diffusion_ros.runtime.ingest import Ingest, IngestResult, NodeConfig
from radar_diffusion_ros.runtime.realtime import StepGovernor
from radar_diffusion_ros.topics import (
    DIAGNOSTICS_TOPIC,
    ENHANCED_BEV_TOPIC,
    ENHANCED_TOPIC,
    ODOM_TOPIC,
    RADAR_TOPIC,
    relative,
)

__all__ = ["NODE_NAME", "PARAMETERS", "EnhancerNode", "health", "main", "make_qos"]

# Runtime parameters taken as they are (no value means "the model's own"), with their type
_WITHOUT_OWN: dict[str, type] = {"seed": int, "occupancy_threshold_scale": float}

NODE_NAME = "radar_enhancer"


class EnhancerNode(Node):
    """The ``radar_enhancer`` node. ``enhancer`` injects a ready Enhancer (tests, tools);
    otherwise it is loaded from ``model_path``. Raises RadarDiffusionError on bad set-up."""

    def __init__(self, enhancer: Any | None = None, **node_kwargs: Any) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        for name, (default, text, read_only, extra) in PARAMETERS.items():
            self.declare_parameter(name, default, describe(text, read_only, **extra))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self._params = p

        node_cfg = NodeConfig.from_parameters(p)
        self._radar_height = node_cfg.mount_height
        period = p["diagnostics_period"]
        if not (math.isfinite(period) and period > 0):
            raise ConfigError(
                f"parameter diagnostics_period must be a finite number > 0, got {period}"
            )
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
        self._apply_initial(p)
        self._enh.warm_up(int(p["warmup_runs"]))
        model_frames = int(self._enh.config.bev.num_frames)
        if p["num_frames"] != model_frames:
            self.get_logger().warning(
                f"num_frames {p['num_frames']} differs from the model's {model_frames}"
            )

        try:
            self._governor = StepGovernor(float(p["latency_budget"]))
        except InputError as exc:
            raise ConfigError(f"parameter latency_budget: {exc}") from None
        self._cond = threading.Condition()
        # The ego-motion fit of a raw Doppler only for a model that reads it.
        wants = bool(getattr(self._enh, "uses_attributes", True))
        self._ingest = Ingest(node_cfg, lock=self._cond, compensate=wants)
        self._buffer = self._ingest.buffer
        self._stats = NodeStats()
        self._stop = threading.Event()

        inputs = MutuallyExclusiveCallbackGroup()
        self._pub = self.create_publisher(PointCloud2, relative(ENHANCED_TOPIC), out_qos)
        self._bev_pub = (
            self.create_publisher(Image, relative(ENHANCED_BEV_TOPIC), out_qos)
            if p["publish_bev"]
            else None
        )
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_subscription(
            PointCloud2, relative(RADAR_TOPIC), self._on_radar, radar_qos, callback_group=inputs
        )
        if p["use_odometry"]:
            self.create_subscription(
                Odometry, relative(ODOM_TOPIC), self._on_odom, odom_qos, callback_group=inputs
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
            f"device {getattr(self._enh, 'device', p['device'])}, "
            f"backend {getattr(self._enh, 'backend_name', 'injected')}, steps {self._enh.steps}/"
            f"{self._enh.max_steps}, {p['num_frames']} frames"
        )

    # --- set-up -----------------------------------------------------------------------

    def _load(self, p: dict[str, Any]) -> Any:
        from radar_diffusion_ros.runtime.enhancer import Enhancer, default_model_path

        path = Path(p["model_path"]) if p["model_path"] else default_model_path()
        self._model_path = path
        threads = int(p["torch_threads"]) or None
        enh = Enhancer.from_file(
            path, device=p["device"], seed=int(p["seed"]), backend=p["backend"], threads=threads
        )
        if enh.networks[1:]:
            self.get_logger().info(f"networks: {enh.route_text()}")
        for i, net in enumerate(enh.networks):
            role = "" if net is enh else f"network {i} of {len(enh.networks)}, "
            self.get_logger().info(f"{role}backend {net.backend_name}: {net.backend_why}")
            if net.backend_warning:
                self.get_logger().warning(f"{role}backend: {net.backend_warning}")
        return enh

    def _apply_initial(self, p: dict[str, Any]) -> None:
        for name in RUNTIME_PARAMETERS:
            reason = self._apply(name, p[name])
            if reason:
                raise ConfigError(f"parameter {name}: {reason}")

    def _apply(self, name: str, value: Any) -> str | None:
        """Apply one runtime parameter to the Enhancer; the rejection reason, or None. ROS
        parameters cannot be None, so 0 is their spelling of the Enhancer's None: the
        model's own operating point (for the evidence radius, where 0 is off: negative; the
        seed and the threshold scale have no None: 1 is the scale's "as is")."""
        own_below_zero = name == "evidence_radius"  # its 0 means off, not the model's own
        plain = _WITHOUT_OWN.get(name)  # a value as it is, no spelling of "the model's own"
        try:
            with self._enh_lock:
                if plain is not None:
                    setattr(self._enh, name, plain(value))
                else:
                    attr = {"sampling_steps": "steps"}.get(name, name)
                    kind = int if name == "sampling_steps" else float
                    is_own = value < 0 if own_below_zero else value == 0
                    setattr(self._enh, attr, None if is_own else kind(value))
        except (InputError, ConfigError, ValueError, TypeError) as exc:
            if plain is not None:
                return str(exc)
            return f"{exc} ({'negative' if own_below_zero else '0'}: the model's own)"
        return None

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for param in params:
            if param.name not in RUNTIME_PARAMETERS:
                continue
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

    def _report(self, result: IngestResult, what: str, stamp: Any) -> None:
        """Log what ``Ingest`` did with a message (it counted it already) and wake the
        worker when the buffer changed."""
        if not result.accepted:
            if result.reason:
                self.get_logger().warning(f"skipped: {result.message}", throttle_duration_sec=5.0)
            return
        with self._cond:
            self._cond.notify()
        if result.reset:
            self.get_logger().warning(
                f"{what} time went backwards (stamp {stamp.sec}.{stamp.nanosec:09d}): "
                "frame buffer reset",
                throttle_duration_sec=5.0,
            )

    def _on_radar(self, msg: PointCloud2) -> None:
        # receive: header stamp -> callback (DDS transport + deserialisation; meaningful when
        # the sender stamps with a clock synchronised to this one); ingest: this callback.
        wall, t0 = time.time(), time.monotonic()
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        result = self._ingest.radar(msg, t0)
        missing = self._inputs_missing(self._ingest) if result.accepted else ""
        if missing:
            self.get_logger().warning(
                f"radar cloud has no {missing} field (looked for rcs_fields / doppler_fields): "
                "the model runs without it, at lower quality",
                throttle_duration_sec=30.0,
            )
        with self._stats.lock:
            self._stats.stages.add({"receive": wall - stamp, "ingest": time.monotonic() - t0})
        self._report(result, "radar", msg.header.stamp)

    def _on_odom(self, msg: Odometry) -> None:
        self._report(self._ingest.odometry(msg, time.monotonic()), "odometry", msg.header.stamp)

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
                f"{batch.newest.stamp:.3f} within {self._buffer.extrapolation_limit:.3f} s: "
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
            # One immutable settings object per frame: a parameter change swaps it between
            # frames, never in the middle of one (no lock around inference).
            settings = self._enh.settings
            wanted = settings.steps
            steps = self._governor.steps_for(wanted)
            if steps != wanted:
                settings = dataclasses.replace(settings, steps=steps)
            t_start = time.monotonic()
            result = self._enh.enhance(batch.clouds, batch.poses, self._radar_height, settings)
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
        t_built = time.monotonic()
        cloud = make_cloud(result.with_confidence(), header=header)
        image = None
        if self._bev_pub is not None:
            image = make_mono8(np.hstack([result.radar_bev, result.bev]), header)
        t_msg = time.monotonic()
        # Counted before publishing, so whoever receives the message sees the counters
        # that include it; latency ends when the message is handed to the middleware.
        latency = t_msg - batch.newest.arrival
        frame_stages = {
            "buffer_wait": batch.waited,
            "queue": t_start - batch.newest.arrival - batch.waited,
            **result.timings,
            "enhance": t_built - t_start,
            "pointcloud2": t_msg - t_built,
        }
        with stats.lock:
            stats.counts["out"] += 1
            stats.last_output = t_msg
            stats.latencies.append(latency)
            stats.timings = dict(result.timings)
            stats.last_steps = steps
            stats.last_frames = len(batch.clouds)
            stats.last_network = result.network
        self._governor.update(latency, wanted, lambda n: self._valid_steps(settings, n))
        if not self.context.ok():  # shutting down: the publishers' context is gone
            return
        if image is not None:
            self._bev_pub.publish(image)
        self._pub.publish(cloud)
        frame_stages["publish"] = time.monotonic() - t_msg
        frame_stages["total"] = time.monotonic() - batch.newest.arrival
        with stats.lock:
            stats.stages.add(frame_stages)

    def _valid_steps(self, settings: Any, steps: int) -> bool:
        try:
            self._enh.checked(dataclasses.replace(settings, steps=steps))
        except InputError:
            return False
        return True

    # --- diagnostics ---------------------------------------------------------------------

    def diagnostics_snapshot(self) -> dict[str, Any]:
        """Counters and figures reported on /diagnostics (also handy for tests)."""
        s, ing = self._stats, self._ingest
        now = time.monotonic()
        with s.lock, self._cond:
            lat = sorted(s.latencies)
            skipped = ing.skipped + s.skipped  # input checks + the enhancer's rejections
            snap: dict[str, Any] = {
                "frames_in": ing.radar_in,
                "frames_out": s.counts["out"],
                "frames_dropped": self._buffer.superseded,
                "frames_skipped": sum(skipped.values()),
                "odom_in": ing.odom_in,
                "odom_skipped": sum(ing.odom_skipped.values()),
                "nonfinite_points_dropped": ing.nonfinite_points,
                "frames_without_odometry": s.counts["newest_without_pose"],
                "odometry_silent": self._buffer.odometry_silent(now),
                "odometry_latency_ms": 1e3 * self._buffer.odom_latency,
                "seconds_since_output": now - s.last_output,
                "older_frames_without_pose": s.counts["older_without_pose"],
                "inference_errors": s.counts["inference_errors"],
                "buffer_resets": self._buffer.resets,
                "sampling_steps": int(self._enh.steps),
                "last_sampling_steps": s.last_steps,
                "last_frames_aggregated": s.last_frames,
                "last_network": s.last_network,
                "max_steps": int(self._enh.max_steps),
                **self._operating_point(s.last_frames),
                "latency_ms_median": 1e3 * lat[len(lat) // 2] if lat else float("nan"),
                "latency_ms_p99": 1e3 * float(np.percentile(lat, 99)) if lat else float("nan"),
                "latency_ms_max": 1e3 * lat[-1] if lat else float("nan"),
                "latency_budget_ms": 1e3 * self._governor.budget,
                "effective_sampling_steps": self._governor.steps_for(int(self._enh.steps)),
                "steps_lowered": self._governor.lowered,
                "rcs_field": ing.rcs_field or "missing",
                "doppler_field": ing.doppler_field or "missing",
                "inputs_missing": self._inputs_missing(ing),
                "doppler_fit_failed": ing.doppler_fit_failed,
                "backend": str(getattr(self._enh, "backend_name", "injected")),
                "backend_why": str(getattr(self._enh, "backend_why", "")),
                "route": self._route_text(),
                "cpu": cpu_capabilities().describe(),
            }
            snap.update({f"stage_ms_median.{k}": v for k, v in s.stages.medians_ms().items()})
            snap.update({f"skipped.{k}": v for k, v in sorted(skipped.items())})
            snap.update({f"odom_skipped.{k}": v for k, v in sorted(ing.odom_skipped.items())})
            snap.update({f"stage_ms.{k}": 1e3 * v for k, v in sorted(s.timings.items())})
        return snap

    def _operating_point(self, frames: int) -> dict[str, float]:
        """The occupancy threshold the last frame was decoded at (near the radar, the
        threshold scale included), that scale, the factor that raises it far out and the
        evidence radius in force (m, 0: off; models with an occupancy output; NaN
        otherwise)."""
        cfg = getattr(self._enh, "config", None)
        if cfg is None or not cfg.model.has_occupancy:
            nan = float("nan")
            return {
                "occupancy_threshold": nan,
                "occupancy_threshold_scale": nan,
                "occupancy_far_factor": nan,
                "evidence_radius": nan,
            }
        mount = cfg.bev.mount(self._radar_height)
        near = self._enh.occupancy_threshold_for(mount, None, frames or None)
        far = cfg.inference.far_factor_at(mount)
        radius = self._enh.inference_for().evidence_radius
        return {
            "occupancy_threshold": float(near),  # the scale included
            "occupancy_threshold_scale": float(self._enh.occupancy_threshold_scale),
            "occupancy_far_factor": far,
            "evidence_radius": float(radius),
        }

    def _route_text(self) -> str:
        """Which network runs for which input (the model file's table, ``Enhancer.select``)."""
        describe = getattr(self._enh, "route_text", None)
        return describe() if callable(describe) else "one network"  # or an injected stand-in

    def _inputs_missing(self, ing: Any) -> str:
        """The radar attributes the model reads that the newest cloud lacked ("" if none)."""
        wanted = getattr(self._enh, "input_channels", ())
        found = {"rcs": ing.rcs_field, "doppler": ing.doppler_field}
        return ", ".join(n for n in ("rcs", "doppler") if n in wanted and not found[n])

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
        budget = snap["latency_budget_ms"]
        level, message = health(
            delta, 0 < budget < snap["latency_ms_median"], snap["seconds_since_output"]
        )
        hardware = str(getattr(self._enh, "device", self._params["device"]))
        status = make_status(
            f"{self.get_name()}: radar enhancement", hardware, snap, level, message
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
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # SIGTERM's handler shuts the context down from under the executor: depending on where
        # spin() is, that surfaces as an RCLError ("the given context is not valid") instead
        # of ExternalShutdownException. That is the requested stop; anything else is not.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
