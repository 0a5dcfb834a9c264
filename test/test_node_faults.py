"""The real node process through faults, at 13 Hz in real time: an odometry outage, slow and
late odometry, stamps jumping backwards and forwards, the driver restarted as a new process,
a CPU hog on both cores. Each fault is a real process event; the node must keep answering
(answers resume within 1 s) and its counters must add up to the frames sent.

One drive runs every phase in order (module fixture); each test checks one phase of it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
import itertools

import rclpy
from _fault_driver import Driver
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from test_node import export_test_model

from radar_diffusion_ros.ros.live import EnhancerProcess, ros_env

pytestmark = pytest.mark.ros
HERE = Path(__file__).resolve().parent
DIAG_PERIOD = 0.25
OUTAGE_S = 10.0  # the outage of the field report: 130 radar frames at 13 Hz


@dataclass
class Record:
    outputs: list[float] = field(default_factory=list)  # monotonic receive times
    diags: list[tuple[float, int, str, dict[str, str]]] = field(default_factory=list)
    phases: dict[str, tuple[float, float]] = field(default_factory=dict)
    restarted_first_radar: float = 0.0
    sent: int = 0

    def answers(self, phase: str, skip: float = 0.0) -> int:
        start, end = self.phases[phase]
        return sum(start + skip <= t < end for t in self.outputs)

    def rate(self, phase: str, skip: float = 0.0) -> float:
        start, end = self.phases[phase]
        return self.answers(phase, skip) / (end - start - skip)

    def first_answer_after(self, t: float) -> float:
        return next(o for o in self.outputs if o >= t) - t

    def diags_in(self, phase: str) -> list[tuple[float, int, str, dict[str, str]]]:
        start, end = self.phases[phase]
        return [d for d in self.diags if start <= d[0] < end]


def _hog(seconds: float) -> list[subprocess.Popen]:
    burn = f"import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end: pass"
    return [subprocess.Popen([sys.executable, "-c", burn]) for _ in range(2)]


@pytest.fixture(scope="module")
def drive(tmp_path_factory) -> Record:
    tmp = tmp_path_factory.mktemp("faults")
    model = export_test_model(tmp / "tiny_test.ts")
    domain = int(os.environ["ROS_DOMAIN_ID"])
    params = {
        "model_path": str(model),
        "warmup_runs": 1,
        "backend": "torchscript",
        "torch_threads": 1,
        "diagnostics_period": DIAG_PERIOD,
    }
    rec = Record()
    rclpy.init()
    try:
        with EnhancerProcess(params, domain, tmp / "node.log"):
            node = rclpy.create_node(f"fault_test_{os.getpid()}")
            reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
            node.create_subscription(
                PointCloud2,
                "radar/enhanced_points",
                lambda m: rec.outputs.append(time.monotonic()),
                reliable,
            )

            def on_diag(msg: DiagnosticArray) -> None:
                for s in msg.status:
                    if s.name.startswith("radar_enhancer"):
                        values = {kv.key: kv.value for kv in s.values}
                        rec.diags.append((time.monotonic(), s.level, s.message, values))

            node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, reliable)
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            stop = threading.Event()

            def spin() -> None:
                # spin_once with a stop flag, not executor.spin: the thread is out of the
                # executor before it is shut down and the node destroyed (shutting down an
                # executor that another thread is spinning once hung the suite).
                while not stop.is_set():
                    executor.spin_once(timeout_sec=0.05)

            spinner = threading.Thread(target=spin, daemon=True)
            spinner.start()
            try:
                driver = Driver(node, stamp0=1000.0)
                end = time.monotonic() + 20.0
                while driver.radar_pub.get_subscription_count() == 0 and time.monotonic() < end:
                    time.sleep(0.02)
                rec.phases["warm"] = driver.phase(1.0)
                rec.phases["before"] = driver.phase(3.0)
                rec.phases["outage"] = driver.phase(OUTAGE_S, odom="none")
                rec.phases["after"] = driver.phase(2.0)
                rec.phases["slow"] = driver.phase(3.0, odom="slow")
                driver.jump(-32.0)  # a looping bag
                rec.phases["backwards"] = driver.phase(2.0)
                driver.jump(+32.0)
                rec.phases["forwards"] = driver.phase(2.0)
                # The driver restarted as a new process, its stamps continuing from the clock.
                start = time.monotonic()
                proc = subprocess.run(
                    [sys.executable, str(HERE / "_fault_driver.py"), "3", str(driver.stamp(start))],
                    env={**ros_env(domain), "PYTHONPATH": os.pathsep.join(sys.path)},
                    capture_output=True,
                    text=True,
                    timeout=60,
                    check=True,
                )
                rec.restarted_first_radar = float(proc.stdout.split("first_radar")[1].split()[0])
                rec.phases["restart"] = (start, time.monotonic())
                hogs = _hog(3.0)
                try:
                    rec.phases["hog"] = driver.phase(3.0)
                finally:
                    for h in hogs:
                        h.wait()
                rec.phases["tail"] = driver.phase(1.5, odom="none")  # ends in an outage
                rec.sent = len(driver.sent) + int(3 * 13.0)
                time.sleep(2 * DIAG_PERIOD + 0.2)
            finally:
                stop.set()
                spinner.join(timeout=5.0)
                executor.shutdown(timeout_sec=5.0)
                node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return rec


def test_odometry_outage_degrades_to_single_frames(drive):
    """The old wait answered none of the 13 Hz frames during an outage."""
    before, during = drive.rate("before"), drive.rate("outage", skip=0.3)
    print(f"answers: {before:.2f} Hz before the {OUTAGE_S:g} s outage, {during:.2f} Hz during it")
    assert before > 0.8 * 13.0
    assert during >= 0.7 * before, (before, during)
    warn = [d for d in drive.diags_in("outage") if d[1] == DiagnosticStatus.WARN]
    assert warn and any("odometry" in d[2] for d in warn)
    last = drive.diags_in("outage")[-1][3]
    assert int(last["frames_without_odometry"]) > 0 and last["odometry_silent"] == "True"


def test_five_frame_buffer_is_back_within_one_second_of_odometry(drive):
    start, _ = drive.phases["after"]
    full = [d for d in drive.diags_in("after") if d[3]["last_frames_aggregated"] == "5"]
    assert full and full[0][0] - start < 1.0 + DIAG_PERIOD
    assert drive.rate("after", skip=0.5) >= 0.8 * drive.rate("before")


def test_slow_late_odometry_keeps_every_frame_and_the_buffer(drive):
    # From 50 Hz on time to 5 Hz 150 ms late: the buffer relearns the latency in ~1 s.
    assert drive.rate("slow", skip=1.0) >= 0.8 * drive.rate("before")
    late = drive.diags_in("slow")[-1][3]
    assert late["last_frames_aggregated"] == "5"
    assert float(late["odometry_latency_ms"]) == pytest.approx(350.0, abs=60.0)


@pytest.mark.parametrize("phase", ["backwards", "forwards"])
def test_time_jumps_answer_again_within_one_second(drive, phase):
    assert drive.first_answer_after(drive.phases[phase][0]) < 1.0
    assert drive.rate(phase, skip=1.0) >= 0.8 * drive.rate("before")


def test_restarted_driver_is_answered_within_one_second(drive):
    assert drive.first_answer_after(drive.restarted_first_radar) < 1.0


def test_cpu_hog_keeps_answers_coming(drive):
    start, end = drive.phases["hog"]
    out = drive.outputs
    gaps = [b - a for a, b in itertools.pairwise(out) if start <= a < end]
    assert gaps and max(gaps) < 1.0


def test_counters_add_up_to_the_frames_sent(drive):
    last = drive.diags[-1][3]
    frames_in = int(last["frames_in"])
    # radar arrives best effort: on a loaded machine DDS may lose a message before the node
    # sees it, so what it received is checked, not the exact delivery count
    assert 0.98 * drive.sent <= frames_in <= drive.sent
    accounted = int(last["frames_out"]) + int(last["frames_dropped"]) + int(last["frames_skipped"])
    assert accounted == frames_in
    assert int(last["frames_out"]) == len(drive.outputs)
