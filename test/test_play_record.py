"""play and record without rosbag2: a simulated drive's bag goes through DDS and back.

Recorder and player run as separate processes on loopback, on a domain of this file's own.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from rosbags.highlevel import AnyReader

from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag
from radar_diffusion_ros.cli import main
from radar_diffusion_ros.datasets.vod import VoDDataset

pytestmark = pytest.mark.ros
DOMAIN = str(10 + os.getpid() % 30)  # apart from conftest's 40..89


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from radar_diffusion_ros.lab.simulator import SimConfig, simulate

    root = tmp_path_factory.mktemp("playrec")
    simulate(root / "vod", frames=6, seed=3, clips=1, config=SimConfig(sensors=None))
    return convert_vod_to_bag(VoDDataset(root / "vod"), root / "bag").out


def ros_env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=DOMAIN)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def cli(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "radar_diffusion_ros.cli", *args],
        env=ros_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def read_raw(path: Path) -> dict[str, list[bytes]]:
    got: dict[str, list[bytes]] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            got.setdefault(conn.topic, []).append(bytes(raw))
    return got


def wait_line(proc: subprocess.Popen, text: str, timeout: float = 30.0) -> list[str]:
    """Lines of ``proc`` up to and including the first one containing ``text``."""
    lines: list[str] = []
    done = threading.Event()

    def reader() -> None:
        for line in proc.stdout:
            lines.append(line)
            if text in line:
                done.set()
                return

    threading.Thread(target=reader, daemon=True).start()
    assert done.wait(timeout), f"no {text!r} within {timeout} s:\n{''.join(lines)}"
    return lines


def stop(proc: subprocess.Popen, sig: int, timeout: float = 20.0) -> tuple[int, str]:
    proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"no exit on {sig!r}:\n{out}") from None
    return proc.returncode, out


def same_payload(original: bytes, received: bytes) -> bool:
    """Equal bytes; DDS may append up to 3 zero bytes that align the payload to 4 (a CDR
    reader ignores them; rosbag2 stores them as well)."""
    pad = received[len(original) :]
    return received[: len(original)] == original and len(pad) < 4 and not pad.strip(b"\0")


def _play_and_record(bag: Path, out: Path, storage: str, sig: int) -> tuple[int, str]:
    rec = cli("record", str(out), "--topics", "/radar/points", "/odom", "--storage", storage)
    try:
        wait_line(rec, "Ctrl-C to stop")
        play = cli("play", str(bag), "--rate", "5", "--quiet", "--wait-for", "/radar/points",
                   "/odom")  # fmt: skip
        log, _ = play.communicate(timeout=60)
        assert play.returncode == 0, log
        assert "/radar/points 6" in log and "/odom 6" in log, log
        assert "not playing /tf_static" in log or "/tf_static 1" in log, log
        time.sleep(1.0)  # the last messages are in flight
        return stop(rec, sig)
    finally:
        if rec.poll() is None:
            rec.kill()


@pytest.mark.parametrize(("storage", "sig"), [("mcap", signal.SIGINT), ("sqlite3", signal.SIGTERM)])
def test_played_messages_are_recorded_unchanged(bag: Path, tmp_path: Path, storage, sig) -> None:
    original = read_raw(bag)
    # A volatile subscription can miss a sample sent while DDS discovery is still settling
    # (seen on this machine now and then, with any domain id, also on the code of the last
    # landing): up to three tries, each a fresh recorder; every try must stop cleanly and
    # a try keeps every message or the test fails. (The player now also waits, at the end,
    # until reliable subscribers acknowledged every message, so the last ones are no longer
    # lost when it exits.)
    for attempt in range(3):
        out = tmp_path / f"rec{attempt}"
        rc, log = _play_and_record(bag, out, storage, sig)
        assert rc == 0, log
        assert "wrote" in log and not list(tmp_path.glob(f".rec{attempt}*")), log
        recorded = read_raw(out)
        if all(len(recorded.get(t, [])) == 6 for t in ("/radar/points", "/odom")):
            break
    assert set(recorded) == {"/radar/points", "/odom"}
    for topic in recorded:
        assert len(recorded[topic]) == len(original[topic]) == 6, topic
        for a, b in zip(original[topic], recorded[topic], strict=True):
            assert same_payload(a, b), topic
    with AnyReader([out]) as reader:
        assert {c.msgtype for c in reader.connections} == {
            "sensor_msgs/msg/PointCloud2",
            "nav_msgs/msg/Odometry",
        }
        assert all(c.ext.offered_qos_profiles for c in reader.connections)


def test_sigint_mid_stream_leaves_a_valid_bag(bag: Path, tmp_path: Path) -> None:
    out = tmp_path / "interrupted"
    play = cli("play", str(bag), "--loop", "--rate", "2", "--topics", "/radar/points", "--quiet")
    rec = cli("record", str(out), "--topics", "/radar/points", "/never/published")
    try:
        wait_line(rec, "subscribed /radar/points")
        time.sleep(1.5)  # messages are arriving while the signal comes
        rc, log = stop(rec, signal.SIGINT)
        assert rc == 0, log
        assert "/never/published: no publisher appeared" in log, log
        prc, plog = stop(play, signal.SIGTERM)
        assert prc == 0 and "stopped after" in plog, plog
    finally:
        for p in (play, rec):
            if p.poll() is None:
                p.kill()
    assert out.is_dir() and not list(tmp_path.glob(".interrupted*"))
    assert (out / "interrupted.mcap").is_file()
    got = read_raw(out)
    assert list(got) == ["/radar/points"] and len(got["/radar/points"]) >= 1
    originals = read_raw(bag)["/radar/points"]
    assert all(any(same_payload(o, m) for o in originals) for m in got["/radar/points"])


def test_in_process_timing_loop_and_qos(bag: Path) -> None:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.ros.play import BagPlayer, message_class, playback_qos, ros_node
    from radar_diffusion_ros.ros.record import subscription_qos

    os.environ["ROS_DOMAIN_ID"] = DOMAIN  # read by rclpy.init in ros_node
    with ros_node("test_player") as node:
        player = BagPlayer(node, bag, topics=["/radar/points", "odom"])
        try:
            assert set(player.publishers) == {"/radar/points", "/odom"}
            got: list[bytes] = []
            sub = node.create_subscription(
                message_class("sensor_msgs/msg/PointCloud2"),
                "/radar/points",
                got.append,
                playback_qos("/radar/points", [], 6),
                raw=True,
            )
            player.wait_for_subscribers({"/radar/points": 1})
            s = player.play(rate=2.0)
            assert s.messages == {"/radar/points": 6, "/odom": 6} and s.loops == 1
            # reliable: acknowledged by the (unspun) subscription's reader; /odom has none
            assert player.wait_for_acks(timeout=5.0) == []
            with pytest.raises(InputError, match="ack timeout"):
                player.wait_for_acks(timeout=-1.0)
            node.destroy_subscription(sub)
            assert 0.24 <= s.seconds < 2.0  # 0.5 s of bag time at twice the speed
            stopper = threading.Event()
            threading.Timer(1.4, stopper.set).start()
            s = player.play(rate=2.0, loop=True, stop=stopper)
            assert s.stopped and s.loops >= 2 and s.seconds < 3.0
        finally:
            player.close()

    latched = playback_qos("/tf_static", [], 3)
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth >= 3
    assert playback_qos("/radar/points", [], 6).durability == DurabilityPolicy.VOLATILE
    assert playback_qos("/x", [], 6).reliability == ReliabilityPolicy.RELIABLE
    reliable = playback_qos("/x", [], 1)
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert subscription_qos([reliable], 5).reliability == ReliabilityPolicy.RELIABLE
    assert subscription_qos([reliable, best_effort], 5).reliability == (
        ReliabilityPolicy.BEST_EFFORT
    )
    assert subscription_qos([latched], 5).durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_bad_input_is_one_line_exit_2(bag: Path, tmp_path: Path, capsys) -> None:
    os.environ["ROS_DOMAIN_ID"] = DOMAIN
    assert main(["play", str(tmp_path / "missing")]) == 2
    assert "no such bag" in capsys.readouterr().err
    assert main(["play", str(bag), "--topics", "/nope", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no topic /nope" in err and "/radar/points" in err
    assert main(["play", str(bag), "--rate", "0", "--quiet"]) == 2
    assert main(["play", str(bag), "--ack-timeout", "-1", "--quiet"]) == 2
    assert "--ack-timeout must be >= 0" in capsys.readouterr().err
    assert main(["record", str(bag), "--topics", "/radar/points"]) == 2  # OUT exists
    assert "already exists" in capsys.readouterr().err
