"""The node on a bag, live: the enhancer in its own process, a bag played into it, its output
recorded, all over DDS on loopback, as a robot would run it.

``EnhancerProcess`` starts ``python -m radar_diffusion_ros.ros.node`` and always stops it
(SIGINT, then SIGTERM, then SIGKILL), also when the caller fails or is interrupted.
``enhance_live`` plays the radar and odometry of a bag into it (one in-process node holds the
player's publishers and the recorder's subscriptions) and records its output topics.
``bags.dataset.BagDataset(bag, enhanced_bag=recording)`` then scores the recorded clouds
against the bag's LiDAR, frame by frame, as ``evaluate --bag`` does for ``enhance-bag``.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from radar_diffusion_ros.errors import ConfigError, InputError
from radar_diffusion_ros.topics import DIAGNOSTICS_TOPIC, ENHANCED_TOPIC, ODOM_TOPIC, RADAR_TOPIC

__all__ = [
    "DIAGNOSTICS_TOPIC",
    "ENHANCED_TOPIC",
    "EnhancerProcess",
    "LiveSummary",
    "enhance_live",
]

READY_MARK = "ready: model"  # the node logs this once warmed up and subscribed


def ros_env(domain_id: int) -> dict[str, str]:
    """This process's environment with DDS kept on loopback on ``domain_id``."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _param(value: Any) -> str:
    """A node parameter as ``-p name:=value`` text (YAML, as rcl parses it)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_param(v) for v in value) + "]"
    return str(value)


class EnhancerProcess:
    """The radar_enhancer node as a child process, logging to ``log``; a context manager
    that waits until the node is ready and stops it on exit, whatever happened."""

    def __init__(
        self,
        params: Mapping[str, Any],
        domain_id: int,
        log: str | Path,
        ready_timeout: float = 180.0,
        cpus: Sequence[int] | None = None,
    ) -> None:
        self.params = dict(params)
        self.domain_id = int(domain_id)
        self.log = Path(log)
        self.ready_timeout = ready_timeout
        self.cpus = None if cpus is None else sorted(set(cpus))  # pinned there from its start
        self.proc: subprocess.Popen | None = None
        self.returncode: int | None = None

    def command(self) -> list[str]:
        args = [sys.executable, "-m", "radar_diffusion_ros.ros.node", "--ros-args"]
        for name, value in self.params.items():
            args += ["-p", f"{name}:={_param(value)}"]
        return args

    def cpu_seconds(self) -> float:
        """User plus system CPU time the node process has used so far (NaN where unknown)."""
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (AttributeError, OSError, ValueError, IndexError):
            return math.nan

    def log_text(self) -> str:
        return self.log.read_text(errors="replace") if self.log.is_file() else ""

    def start(self) -> None:
        """Start the node and wait for its ready line; ConfigError with the node's own
        reason if it exits first or takes longer than ``ready_timeout``."""
        self.log.parent.mkdir(parents=True, exist_ok=True)
        with self.log.open("w") as log:  # the child keeps its own copy of the descriptor
            cpus = self.cpus
            self.proc = subprocess.Popen(
                self.command(),
                env=ros_env(self.domain_id),
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                # every thread the node (torch, OpenVINO, DDS) starts inherits the mask
                preexec_fn=None if cpus is None else lambda: os.sched_setaffinity(0, cpus),
            )
        end = time.monotonic() + self.ready_timeout
        while READY_MARK not in self.log_text():
            if self.proc.poll() is not None:
                lines = self.log_text().strip().splitlines()
                why = next((ln for ln in lines if "cannot start" in ln), lines[-1] if lines else "")
                self.returncode = self.proc.returncode
                raise ConfigError(
                    f"the enhancer node exited with code {self.proc.returncode} before it was "
                    f"ready: {why.strip()} (log: {self.log})"
                )
            if time.monotonic() > end:
                self.stop()
                raise ConfigError(
                    f"the enhancer node was not ready after {self.ready_timeout:g} s "
                    f"(log: {self.log})"
                )
            time.sleep(0.1)

    def stop(self, timeout: float = 15.0) -> int | None:
        """SIGINT (the node finishes the inference in progress), then SIGTERM, then SIGKILL;
        returns the exit code."""
        proc = self.proc
        if proc is None:
            return self.returncode
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if proc.poll() is not None:
                break
            proc.send_signal(sig)
            try:  # bounded even after SIGKILL: a caller must never hang on a dead child
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        self.returncode = proc.returncode
        self.proc = None
        return self.returncode

    def __enter__(self) -> EnhancerProcess:
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


@dataclass
class LiveSummary:
    """What went in and came out of a live run, and how long each part took (seconds)."""

    out: Path
    played: dict[str, int] = field(default_factory=dict)
    recorded: dict[str, int] = field(default_factory=dict)
    node_exit: int | None = None
    seconds: dict[str, float] = field(default_factory=dict)


def _wait(pred: Any, timeout: float, what: str, stop: threading.Event) -> None:
    end = time.monotonic() + timeout
    while not pred():
        if stop.is_set():
            raise KeyboardInterrupt
        if time.monotonic() > end:
            raise InputError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.02)


def enhance_live(
    bag: str | Path,
    out: str | Path,
    params: Mapping[str, Any],
    domain_id: int,
    node_log: str | Path,
    rate: float = 0.25,
    play_topics: Sequence[str] = (RADAR_TOPIC, ODOM_TOPIC),
    record_topics: Sequence[str] = (ENHANCED_TOPIC, DIAGNOSTICS_TOPIC),
    storage: str = "mcap",
    drain_timeout: float = 10.0,
    pace: bool = False,
    progress: bool = False,
    stop: threading.Event | None = None,
) -> LiveSummary:
    """Start the node with ``params``, play ``play_topics`` of ``bag`` into it at ``rate``,
    record ``record_topics`` into the bag ``out`` until every radar frame has its output
    (or none came for ``drain_timeout`` s: the node dropped some), then stop the node.

    Unpaced, ``rate`` must leave the node time for each frame, or it drops frames (by
    design: the newest frame wins). With ``pace``, each radar message waits (up to
    ``drain_timeout``) until the previous one's output is recorded, so none is dropped on
    any machine and ``rate`` is only an upper bound. The first topic of ``play_topics`` is
    the radar. ``stop`` (e.g. set by a signal handler) interrupts cleanly.
    """
    from radar_diffusion_ros.ros.play import BagPlayer, require_rclpy, ros_node
    from radar_diffusion_ros.ros.record import BagRecorder

    require_rclpy()
    from rclpy.executors import SingleThreadedExecutor

    stop = stop or threading.Event()
    out = Path(out)
    summary = LiveSummary(out=out)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # read by rcl at init
    t0 = time.monotonic()
    node_proc = EnhancerProcess(params, domain_id, node_log)
    with node_proc, ros_node(f"radar_diffusion_live_{os.getpid()}", domain_id) as node:
        summary.seconds["node_start"] = time.monotonic() - t0
        player = BagPlayer(node, bag, topics=play_topics)
        recorder = None
        executor = SingleThreadedExecutor(context=node.context)
        spinner = threading.Thread(target=executor.spin, name="live-recorder", daemon=True)
        try:
            recorder = BagRecorder(node, out, record_topics, storage)
            executor.add_node(node)
            spinner.start()
            _wait(
                lambda: ENHANCED_TOPIC in recorder.subscribed,
                30.0,
                f"the node's {ENHANCED_TOPIC}",
                stop,
            )
            player.wait_for_subscribers({t: 1 for t in player.publishers}, stop=stop)
            radar_topic = node.resolve_topic_name(play_topics[0])
            sent = [0]

            def outputs() -> int:
                return recorder.summary.messages.get(ENHANCED_TOPIC, 0)

            def hold(topic: str) -> None:
                if topic != radar_topic:
                    return
                end = time.monotonic() + drain_timeout
                while pace and outputs() < sent[0] and time.monotonic() < end:
                    if stop.wait(0.005):
                        return
                sent[0] += 1

            t1 = time.monotonic()
            played = player.play(rate=rate, stop=stop, progress=progress, before_publish=hold)
            if played.stopped:
                raise KeyboardInterrupt
            summary.played = played.messages
            summary.seconds["play"] = time.monotonic() - t1
            radar = played.messages.get(radar_topic, 0)
            t2 = time.monotonic()
            last, last_change = -1, time.monotonic()
            while outputs() < radar:
                n = outputs()
                if n != last:
                    last, last_change = n, time.monotonic()
                if time.monotonic() - last_change > drain_timeout or stop.is_set():
                    break
                time.sleep(0.05)
            if DIAGNOSTICS_TOPIC in record_topics:  # one more report, counting the last frame
                period = float(params.get("diagnostics_period", 1.0))
                stop.wait(period + 0.3)
            summary.seconds["drain"] = time.monotonic() - t2
        except BaseException:
            executor.shutdown()
            if recorder is not None:
                recorder.abort()
            raise
        finally:
            player.close()
        executor.shutdown()
        spinner.join(timeout=5.0)
        rec = recorder.close()
        summary.recorded = rec.messages
    summary.node_exit = node_proc.returncode
    summary.seconds["total"] = time.monotonic() - t0
    return summary
