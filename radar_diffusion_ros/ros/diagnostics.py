"""What the ``radar_enhancer`` node reports on /diagnostics: its shared counters, the health
level they give, and the DiagnosticStatus message."""

from __future__ import annotations

import collections
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from radar_diffusion_ros.runtime.realtime import StageTimes

__all__ = ["STALL_ERROR_S", "NodeStats", "health", "make_status"]

# Radar coming in and nothing going out for this long is an error, not a slow spell.
STALL_ERROR_S = 3.0


class NodeStats:
    """Counters shared by the callbacks and the worker (guarded by one lock)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.counts: collections.Counter[str] = collections.Counter()
        self.skipped: collections.Counter[str] = collections.Counter()  # enhancer rejections
        self.latencies: collections.deque[float] = collections.deque(maxlen=200)
        self.timings: dict[str, float] = {}
        self.stages = StageTimes()  # per frame: the worker's stages and the inputs' receive
        self.last_steps = 0
        self.last_frames = 0
        self.last_network = 0  # which network of the model file ran the last frame
        self.last_output = time.monotonic()  # start-up counts as the last output

    def add(self, key: str, n: int = 1) -> None:
        with self.lock:
            self.counts[key] += n


def health(
    delta: collections.Counter[str], over_budget: bool = False, since_output: float = 0.0
) -> tuple[bytes, str]:
    """(DiagnosticStatus level, message) from the counters' change since the last report
    and the seconds since the last output: ERROR when inference failed, or radar came in
    and nothing went out for ``STALL_ERROR_S``; WARN without radar input, when input was
    skipped, when the newest frame had no odometry, or when the median latency is over
    ``latency_budget``; else OK (noting dropped frames)."""
    if delta["inference_errors"]:
        return DiagnosticStatus.ERROR, "inference failing"
    if delta["frames_in"] == 0:
        return DiagnosticStatus.WARN, "no radar input"
    if delta["frames_out"] == 0 and since_output >= STALL_ERROR_S:
        return DiagnosticStatus.ERROR, f"radar in, no output for {since_output:.1f} s"
    if delta["frames_skipped"] or delta["odom_skipped"]:
        return DiagnosticStatus.WARN, "bad input skipped"
    if delta["frames_without_odometry"]:
        return DiagnosticStatus.WARN, "odometry missing or late: enhancing single frames"
    if over_budget:
        return DiagnosticStatus.WARN, "latency over budget"
    if delta["frames_dropped"]:
        return DiagnosticStatus.OK, "enhancing (dropping frames to keep up)"
    return DiagnosticStatus.OK, "enhancing"


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def make_status(
    name: str, hardware_id: str, values: dict[str, Any], level: bytes, message: str
) -> DiagnosticStatus:
    """One DiagnosticStatus with every value as a KeyValue string."""
    return DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=_fmt(v)) for k, v in values.items()],
    )
