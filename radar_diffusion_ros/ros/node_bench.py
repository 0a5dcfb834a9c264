"""The node benchmark (``radar-diffusion benchmark --node``): the ``radar_enhancer`` node as
its own process, fed radar clouds and odometry at fixed rates, every enhanced cloud timed.

A peer publishes radar clouds (~250 points in the FOV, stamped with the wall clock) and
odometry around each stamp, at each rate, and records when each enhanced cloud arrives.
Per rate: input and output rates, the fraction of frames dropped (latest frame wins),
latency percentiles from publish to arrival, ``latency_drift_ms`` (median of the last third
minus the first: a queue would make it grow) and the node's own per-stage medians from its
last /diagnostics report. DDS stays on loopback, on the caller's domain.
"""

from __future__ import annotations

import collections
import os
import statistics
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.errors import InputError

__all__ = ["format_node_table", "run_node_benchmark", "write_node_report"]


SPEED = 5.0  # m/s along x: the odometry the benchmark publishes
CLOUD_FIELDS = ("x", "y", "z", "RCS", "v_r")  # a raw Doppler: the node fits the ego motion


def _cloud(rng: np.random.Generator, n: int = 250) -> np.ndarray:
    """A static scene seen from a radar driving at SPEED: x, y, z, RCS, raw radial velocity."""
    r = rng.uniform(2.0, 28.0, n)
    a = np.radians(rng.uniform(-55.0, 55.0, n))
    z = rng.uniform(-0.5, 1.5, n)
    v_r = -SPEED * np.cos(a) * r / np.sqrt(r**2 + z**2) + rng.normal(0.0, 0.05, n)
    rcs = rng.normal(-12.0, 8.0, n)
    return np.stack([r * np.cos(a), r * np.sin(a), z, rcs, v_r], 1).astype(np.float32)


def _percentile(values: Sequence[float], q: float) -> float:
    return round(1e3 * float(np.percentile(values, q)), 1) if len(values) else float("nan")


def _untrained_model(path: Path) -> Path:
    import torch

    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.core.networks import build_network
    from radar_diffusion_ros.runtime.export import export_model

    torch.manual_seed(0)
    cfg = Config()
    return export_model(build_network(cfg.model), cfg, path)


def _time(t: float) -> Any:
    from builtin_interfaces.msg import Time

    sec = int(t)
    return Time(sec=sec, nanosec=int((t - sec) * 1e9))


def _run_rate(
    rate: float,
    duration: float,
    pubs: tuple[Any, Any],
    received: dict,
    diags: dict,
    steps_seen: collections.Counter[int],
) -> dict[str, Any]:
    from nav_msgs.msg import Odometry

    from radar_diffusion_ros.ros.pointcloud2 import make_cloud

    radar_pub, odom_pub = pubs
    rng = np.random.default_rng(int(rate * 1000))
    received.clear()
    diags.clear()
    steps_seen.clear()
    sent: dict[tuple[int, int], float] = {}
    period = 1.0 / rate
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < duration:
        delay = start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        stamp = time.time()  # the wall clock: the node's "receive" stage is stamp -> callback
        for dt in (-0.01, 0.01):
            odom = Odometry()
            odom.header.stamp = _time(stamp + dt)
            odom.pose.pose.position.x = SPEED * (stamp + dt) % 1000
            odom.pose.pose.orientation.w = 1.0
            odom_pub.publish(odom)
        msg = make_cloud(_cloud(rng), "radar", _time(stamp), CLOUD_FIELDS)
        sent[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.monotonic()
        radar_pub.publish(msg)
        k += 1
    time.sleep(2.0)  # the last inference, and one more /diagnostics report
    lat = [received[key] - sent[key] for key in sorted(received) if key in sent]
    third = max(len(lat) // 3, 1)
    elapsed = k * period
    values = dict(diags)
    return {
        "rate_hz": rate,
        "duration_s": duration,
        "input_hz": round(k / elapsed, 2),
        "output_hz": round(len(lat) / elapsed, 2),
        "frames_in": k,
        "frames_out": len(lat),
        "dropped_fraction": round(1.0 - len(lat) / k, 4) if k else None,
        "latency_ms_median": _percentile(lat, 50),
        "latency_ms_p90": _percentile(lat, 90),
        "latency_ms_p99": _percentile(lat, 99),
        "latency_ms_max": round(1e3 * max(lat), 1) if lat else None,
        "latency_drift_ms": round(
            1e3 * (statistics.median(lat[-third:]) - statistics.median(lat[:third])), 1
        )
        if lat
        else None,
        "node_stage_ms_median": {
            k.split(".", 1)[1]: float(v)
            for k, v in values.items()
            if k.startswith("stage_ms_median.") and v != "nan"
        },
        "node_backend": values.get("backend"),
        # the governor (latency_budget): the step count of the newest frame at each
        # /diagnostics report of the run, counted; how often it lowered the steps in all
        "node_steps_reported": {str(n): steps_seen[n] for n in sorted(steps_seen)},
        "node_steps_lowered": int(values["steps_lowered"]) if "steps_lowered" in values else None,
        # the node's own counters (cumulative over the run): frames it received, enhanced
        # and dropped (superseded while it was busy); frames_in - node_frames_in were lost
        # before the node (DDS)
        "node_counters": {
            k: int(values[k])
            for k in ("frames_in", "frames_out", "frames_dropped", "frames_skipped")
            if k in values
        },
    }


def run_node_benchmark(
    domain: int,
    model: str | Path | None = None,
    rates: Sequence[float] = (13.0,),
    duration: float = 10.0,
    steps: int = 0,
    threads: int = 0,
    backend: str = "auto",
    latency_budget: float = 0.0,
    progress: Callable[[str], None] | None = None,
    cores: int = 0,
) -> list[dict[str, Any]]:
    """One result per rate (see the module docstring). ``model`` None: the shipped one, or
    an untrained export of its architecture where no model is installed (the weights do not
    change the cost). ``steps``/``threads`` 0: the node's defaults; ``latency_budget`` (s,
    0: off): the node's, so its governor trades steps for time. ``cores`` > 0: the node
    process is pinned to that many of this process's CPUs (the first ones) with as many
    torch threads unless ``threads`` says otherwise, and this process (the client) to the
    others where there are any; each result then says the node's CPU time per frame."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import PointCloud2

    from radar_diffusion_ros.ros.live import EnhancerProcess
    from radar_diffusion_ros.ros.node import NODE_NAME
    from radar_diffusion_ros.ros.play import ros_node
    from radar_diffusion_ros.runtime.enhancer import default_model_path
    from radar_diffusion_ros.topics import (
        DIAGNOSTICS_TOPIC,
        ENHANCED_TOPIC,
        ODOM_TOPIC,
        RADAR_TOPIC,
    )

    results = []
    cpus = node_cpus = None
    if cores:
        cpus = sorted(os.sched_getaffinity(0))
        if not 1 <= cores <= len(cpus):
            raise InputError(f"benchmark --node --cores {cores}: this process has {len(cpus)} CPUs")
        node_cpus, rest = cpus[:cores], cpus[cores:]
        threads = threads or cores
        if rest:
            os.sched_setaffinity(0, rest)  # the client's own work stays off the node's cores
    with tempfile.TemporaryDirectory(prefix="rd_node_bench_") as tmp:
        path = Path(model) if model is not None else default_model_path()
        untrained = not path.is_file()
        if untrained:
            path = _untrained_model(Path(tmp) / "untrained_tiny.ts")
        params = {
            "model_path": str(path),
            "sampling_steps": int(steps),
            "torch_threads": int(threads),
            "backend": backend,
            "latency_budget": float(latency_budget),
        }
        node_proc = EnhancerProcess(params, domain, Path(tmp) / "node.log", cpus=node_cpus)
        with node_proc, ros_node("bench_peer", domain) as peer:
            received: dict[tuple[int, int], float] = {}
            diags: dict[str, str] = {}
            # the step count of the newest frame at each /diagnostics report (the governor)
            steps_seen: collections.Counter[int] = collections.Counter()
            reliable = QoSProfile(depth=20, reliability=ReliabilityPolicy.RELIABLE)

            def on_out(msg: PointCloud2) -> None:
                received[(msg.header.stamp.sec, msg.header.stamp.nanosec)] = time.monotonic()

            def on_diag(msg: DiagnosticArray) -> None:
                for s in msg.status:
                    if s.name.startswith(NODE_NAME):
                        diags.clear()
                        diags.update({kv.key: kv.value for kv in s.values})
                        steps = diags.get("last_sampling_steps", "")
                        if steps.isdigit() and int(steps) > 0:  # 0: no frame yet
                            steps_seen[int(steps)] += 1

            peer.create_subscription(PointCloud2, ENHANCED_TOPIC, on_out, reliable)
            peer.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_diag, 10)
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
                for rate in rates:
                    if progress is not None:
                        progress(f"node at {rate:g} Hz for {duration:g} s")
                    cpu0 = node_proc.cpu_seconds()
                    result = _run_rate(
                        float(rate), float(duration), pubs, received, diags, steps_seen
                    )
                    used = node_proc.cpu_seconds() - cpu0
                    answered = max(result["frames_out"], 1)
                    result["node_cpu_ms_per_frame"] = round(1e3 * used / answered, 1)
                    result["node_cpus"] = node_cpus or "all"
                    result["model"] = str(path) + (
                        " (untrained, same network)" if untrained else ""
                    )
                    result["node"] = ready.split("ready: ", 1)[-1]
                    results.append(result)
            finally:
                executor.shutdown(timeout_sec=2.0)
                spin.join(timeout=5.0)
                if cpus is not None:
                    os.sched_setaffinity(0, cpus)
    return results


def write_node_report(results: list[dict[str, Any]], path: str | Path) -> Path:
    """``{created, machine, results}`` as JSON at ``path``, written atomically."""
    import json

    import torch

    from radar_diffusion_ros.io_utils import atomic_write_text
    from radar_diffusion_ros.machine import machine_info

    doc = {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": machine_info(torch.device("cpu")),
        "results": results,
    }
    return atomic_write_text(path, json.dumps(doc, indent=1) + "\n")


def format_node_table(results: list[dict[str, Any]]) -> str:
    """Markdown table of the rates, plus the node's stage medians under each row."""
    lines = [
        "| input Hz | output Hz | dropped | p50 ms | p90 ms | p99 ms | drift ms | backend "
        "| node CPUs | node CPU ms / frame |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['input_hz']} | {r['output_hz']} | {100 * r['dropped_fraction']:.1f} % | "
            f"{r['latency_ms_median']} | {r['latency_ms_p90']} | {r['latency_ms_p99']} | "
            f"{r['latency_drift_ms']} | {r['node_backend']} | {r.get('node_cpus', 'all')} | "
            f"{r.get('node_cpu_ms_per_frame')} |"
        )
        stages = ", ".join(f"{k} {v:.1f}" for k, v in r["node_stage_ms_median"].items())
        lines.append(f"node stage medians (ms): {stages}")
        steps = r.get("node_steps_reported") or {}
        if steps:
            counts = ", ".join(f"{n} steps x {c}" for n, c in steps.items())
            lines.append(
                f"sampling steps at the /diagnostics reports: {counts} "
                f"(lowered {r.get('node_steps_lowered')} times)"
            )
    return "\n".join(lines)
