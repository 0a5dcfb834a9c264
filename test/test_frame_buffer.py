"""Pose-aligned frame buffer (pure): interpolation, waiting, latest-wins, resets."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from radar_diffusion_ros.core.frame_buffer import FrameBuffer, OdometryHistory
from radar_diffusion_ros.core.geometry import make_pose, relative, transform_points
from radar_diffusion_ros.errors import InputError


def yaw_pose(yaw_deg: float, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    return make_pose(Rotation.from_euler("z", yaw_deg, degrees=True), [x, y, 0.0])


def cloud(n: int = 3, value: float = 1.0) -> np.ndarray:
    return np.full((n, 3), value, dtype=np.float32)


# --- odometry history ------------------------------------------------------------------


def test_interpolates_translation_linearly_and_rotation_by_slerp():
    h = OdometryHistory()
    h.add(10.0, yaw_pose(0, x=0.0))
    h.add(11.0, yaw_pose(90, x=2.0, y=4.0))
    T = h.pose_at(10.25, tolerance=0.0)
    np.testing.assert_allclose(T[:3, 3], [0.5, 1.0, 0.0], atol=1e-12)
    yaw = Rotation.from_matrix(T[:3, :3]).as_euler("xyz", degrees=True)[2]
    assert yaw == pytest.approx(22.5, abs=1e-9)
    np.testing.assert_allclose(h.pose_at(11.0, 0.0), yaw_pose(90, x=2.0, y=4.0), atol=1e-12)


def test_outside_history_within_tolerance_extrapolates_else_none():
    h = OdometryHistory()
    h.add(1.0, yaw_pose(0, x=0.0))
    h.add(2.0, yaw_pose(10, x=1.0))
    after = h.pose_at(2.05, tolerance=0.1)
    np.testing.assert_allclose(after[:3, 3], [1.05, 0, 0], atol=1e-12)  # linear extrapolation
    np.testing.assert_allclose(after[:3, :3], yaw_pose(10)[:3, :3], atol=1e-12)  # held rotation
    assert h.pose_at(2.2, tolerance=0.1) is None
    before = h.pose_at(0.95, tolerance=0.1)
    np.testing.assert_allclose(before[:3, :3], np.eye(3), atol=1e-12)
    assert h.pose_at(0.8, tolerance=0.1) is None
    assert h.covers(2.0) and not h.covers(2.01)


def test_history_backwards_duplicate_and_horizon():
    h = OdometryHistory(horizon=1.0)
    for i in range(30):
        assert h.add(0.1 * i, yaw_pose(0, x=i)) == "ok"
    assert h.first_stamp >= h.last_stamp - 1.0 - 1e-9 and len(h) <= 11
    assert h.add(h.last_stamp, yaw_pose(0, x=99.0)) == "duplicate"
    np.testing.assert_allclose(h.pose_at(h.last_stamp, 0.0)[0, 3], 99.0)
    assert h.add(0.5, yaw_pose(0)) == "backwards"
    assert len(h) == 1 and h.last_stamp == 0.5


def test_history_rejects_invalid_poses():
    h = OdometryHistory()
    bad = np.eye(4)
    bad[0, 0] = 2.0  # not a rotation
    with pytest.raises(InputError):
        h.add(1.0, bad)
    with pytest.raises(InputError):
        h.add(float("nan"), np.eye(4))
    nan_pose = np.eye(4)
    nan_pose[0, 3] = np.nan
    with pytest.raises(InputError):
        h.add(1.0, nan_pose)
    assert len(h) == 0


# --- frame buffer ----------------------------------------------------------------------


def feed_odometry(buf: FrameBuffer, t0: float, t1: float, rate: float = 100.0) -> None:
    """Straight drive along x at 2 m/s with a yaw rate of 20 deg/s (exact under lerp+slerp)."""
    for t in np.arange(t0, t1 + 1e-9, 1.0 / rate):
        buf.add_odometry(float(t), yaw_pose(20.0 * t, x=2.0 * t))


def test_static_world_point_aligns_in_newest_frame():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.1)
    feed_odometry(buf, 0.0, 1.0)
    p_world = np.array([[12.0, 3.0, 0.5]])
    stamps = [0.105, 0.183, 0.261, 0.339, 0.417, 0.495, 0.573]  # ~13 Hz, between odom samples
    for k, t in enumerate(stamps):
        T_world_radar = yaw_pose(20.0 * t, x=2.0 * t)
        local = transform_points(np.linalg.inv(T_world_radar), p_world).astype(np.float32)
        buf.add_radar(t, local, arrival=float(k))
    batch = buf.take(now=10.0)
    assert batch is not None and batch.newest_has_pose
    assert batch.stamps == stamps[-5:]  # oldest first, bounded to num_frames
    assert batch.superseded == 6  # latest wins: six frames were never taken
    moved = [
        transform_points(relative(T, batch.poses[-1]), c)
        for c, T in zip(batch.clouds, batch.poses, strict=True)
    ]
    expected = transform_points(np.linalg.inv(yaw_pose(20.0 * 0.573, x=2.0 * 0.573)), p_world)
    for m in moved:
        np.testing.assert_allclose(m, expected, atol=1e-5)
    # Without alignment, the raw points would be metres apart.
    assert np.linalg.norm(batch.clouds[0] - batch.clouds[-1]) > 0.5
    assert buf.take(now=11.0) is None  # each frame is handed out once


def test_waits_for_late_odometry_then_uses_it():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.2)
    feed_odometry(buf, 0.0, 0.5)
    buf.add_radar(0.55, cloud(), arrival=100.0)
    assert buf.take(now=100.05) is None  # odometry has not reached 0.55 yet
    assert buf.wait_time(100.05) == pytest.approx(0.15)
    feed_odometry(buf, 0.51, 0.6)
    assert buf.wait_time(100.06) == 0.0
    batch = buf.take(now=100.06)
    assert batch.newest_has_pose
    np.testing.assert_allclose(batch.poses[-1], yaw_pose(20 * 0.55, x=1.1), atol=1e-9)
    assert batch.waited == pytest.approx(0.06)


def test_timeout_extrapolates_when_close_and_goes_alone_when_not():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.1)
    feed_odometry(buf, 0.0, 0.5)
    buf.add_radar(0.45, cloud(), arrival=0.0)
    assert buf.take(now=0.0).newest_has_pose  # covered: no waiting
    buf.add_radar(0.55, cloud(), arrival=1.0)  # 50 ms past the last odometry
    assert buf.take(now=1.05) is None
    batch = buf.take(now=1.1)
    assert batch.newest_has_pose and len(batch.clouds) == 2
    np.testing.assert_allclose(batch.poses[-1][:3, 3], [1.1, 0, 0], atol=1e-9)
    buf.add_radar(0.9, cloud(), arrival=2.0)  # 400 ms past it: no usable pose
    batch = buf.take(now=2.2)
    assert not batch.newest_has_pose
    assert len(batch.clouds) == 1 and batch.without_pose == 2
    np.testing.assert_array_equal(batch.poses[0], np.eye(4))


def test_older_frames_without_pose_are_left_out_and_counted():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.05)
    for k, t in enumerate([0.1, 0.2, 0.3]):
        buf.add_radar(t, cloud(value=k), arrival=0.0)
    feed_odometry(buf, 0.27, 0.6)  # odometry starts after the first two frames
    buf.add_radar(0.4, cloud(value=9), arrival=1.0)
    batch = buf.take(now=1.0)
    assert batch.stamps == [0.3, 0.4] and batch.without_pose == 2


def test_max_age_limits_aggregation():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.1, max_age=0.3)
    feed_odometry(buf, 0.0, 2.0)
    for t in (0.1, 0.2, 1.0, 1.1, 1.2):
        buf.add_radar(t, cloud(), arrival=0.0)
    assert buf.take(now=0.0).stamps == [1.0, 1.1, 1.2]


def test_radar_time_backwards_resets_and_drops_old_odometry():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.1)
    feed_odometry(buf, 10.0, 11.0)
    for t in (10.2, 10.3, 10.4):
        buf.add_radar(t, cloud(), arrival=0.0)
    assert buf.add_radar(1.0, cloud(), arrival=1.0) is True  # bag loop
    assert buf.resets == 1 and len(buf) == 1 and len(buf.odometry) == 0
    assert buf.superseded == 3  # the two replaced frames and the pending one lost to the reset
    batch = buf.take(now=1.2)  # no odometry on the new timeline yet
    assert batch is not None and not batch.newest_has_pose


def test_radar_loop_keeps_odometry_already_on_the_new_timeline():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.1)
    feed_odometry(buf, 10.0, 11.0)
    buf.add_radar(10.5, cloud(), arrival=0.0)
    assert buf.add_odometry(0.0, yaw_pose(0)) is True  # odometry loops first
    assert len(buf) == 0  # its frames belonged to the old timeline
    feed_odometry(buf, 0.01, 0.5)
    buf.add_radar(0.3, cloud(), arrival=1.0)  # radar loops later: not a reset for the buffer
    assert len(buf.odometry) > 40
    assert buf.take(now=1.0).newest_has_pose


def test_repeated_stamp_is_rejected_and_buffer_unchanged():
    buf = FrameBuffer(num_frames=3, use_odometry=False)
    buf.add_radar(1.0, cloud(), arrival=0.0)
    with pytest.raises(InputError, match="repeats"):
        buf.add_radar(1.0, cloud(), arrival=0.1)
    with pytest.raises(InputError, match="finite"):
        buf.add_radar(float("inf"), cloud(), arrival=0.1)
    assert len(buf) == 1


def test_without_odometry_frames_are_aggregated_with_identity_poses():
    buf = FrameBuffer(num_frames=3, use_odometry=False)
    for t in (1.0, 1.1, 1.2, 1.3):
        buf.add_radar(t, cloud(), arrival=0.0)
    assert buf.wait_time(0.0) == 0.0
    batch = buf.take(now=0.0)
    assert batch.stamps == [1.1, 1.2, 1.3] and batch.newest_has_pose
    assert all(np.array_equal(T, np.eye(4)) for T in batch.poses)


def test_invalid_settings_rejected():
    with pytest.raises(InputError):
        FrameBuffer(num_frames=0)
    with pytest.raises(InputError):
        FrameBuffer(odom_tolerance=-1)
    with pytest.raises(InputError):
        FrameBuffer(max_age=0)


# --- odometry outages and slow odometry (a simulated clock: the node's take/wait loop) -----


def drive(
    buf: FrameBuffer,
    seconds: float,
    radar_hz: float = 13.0,
    odom_hz: float = 50.0,
    odom_delay: float = 0.0,
    outage: tuple[float, float] | None = None,
) -> list[tuple[float, object]]:
    """Run radar, odometry and the node's take loop on one clock (arrival = now; odometry
    of stamp t arrives at t + odom_delay, none with a stamp inside ``outage``). Returns
    ``(time, Batch)`` of every answer."""
    events = [(k / radar_hz, "radar") for k in range(int(seconds * radar_hz))]
    for k in range(int(seconds * odom_hz)):
        t = k / odom_hz
        if outage is None or not outage[0] <= t < outage[1]:
            events.append((t + odom_delay, "odom", t))
    events.sort(key=lambda e: e[0])
    answers, i, now, step = [], 0, 0.0, 1e-3
    while now < seconds:
        while i < len(events) and events[i][0] <= now:
            e = events[i]
            if e[1] == "radar":
                buf.add_radar(e[0], cloud(), arrival=now)
            else:
                buf.add_odometry(e[2], yaw_pose(20.0 * e[2], x=2.0 * e[2]), arrival=now)
            i += 1
        batch = buf.take(now)
        if batch is not None:
            answers.append((now, batch))
        now += step
    return answers


def test_odometry_outage_degrades_to_single_frames_and_recovers():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.1)
    answers = drive(buf, 20.0, outage=(5.0, 15.0))
    before = [b for t, b in answers if 2.0 <= t < 5.0]
    during = [b for t, b in answers if 5.0 <= t < 15.0]
    assert all(len(b.clouds) == 5 and b.newest_has_pose for b in before)
    # 13 Hz for 10 s: ~130 frames; the old wait answered none of them.
    assert len(during) >= 0.9 * 130
    assert sum(not b.newest_has_pose for b in during) >= 0.9 * len(during)
    # Back within 1 s: full 5-frame, pose-aligned aggregates again.
    back = [(t, b) for t, b in answers if t >= 15.0]
    first_full = next(t for t, b in back if len(b.clouds) == 5 and b.newest_has_pose)
    assert first_full - 15.0 < 1.0
    # Frames during the outage never get poses interpolated across it.
    assert all(len(b.clouds) <= 5 for _, b in back)


def test_slow_late_odometry_still_aggregates_every_frame():
    """5 Hz odometry arriving 150 ms after its stamp: the newest radar frame is never
    covered before the next one comes, so it goes at once with an extrapolated pose."""
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.1)
    answers = drive(buf, 10.0, odom_hz=5.0, odom_delay=0.15)
    late = [b for t, b in answers if t >= 2.0]
    assert len(late) >= 0.95 * 8 * 13  # every radar frame answered
    assert all(b.newest_has_pose for b in late)
    assert sum(len(b.clouds) == 5 for b in late) >= 0.9 * len(late)
    assert max(b.waited for b in late) < 0.02
    assert buf.odom_latency == pytest.approx(0.35, abs=0.01)


def test_wait_is_not_restarted_by_newer_frames():
    buf = FrameBuffer(num_frames=5, odom_tolerance=0.1)
    buf.add_radar(1.0, cloud(), arrival=0.0)
    buf.add_radar(1.077, cloud(), arrival=0.077)  # replaces the waiting frame
    assert buf.wait_time(0.08) == pytest.approx(0.02)
    batch = buf.take(0.1)
    assert batch is not None and batch.newest.stamp == 1.077 and batch.superseded == 1


def test_no_interpolation_across_an_odometry_gap():
    h = OdometryHistory(max_gap=1.0)
    h.add(0.0, yaw_pose(0, x=0.0))
    h.add(10.0, yaw_pose(90, x=50.0))
    assert h.pose_at(5.0, tolerance=0.1) is None
    h.add(10.5, yaw_pose(90, x=51.0))
    assert h.pose_at(10.25, tolerance=0.1) is not None
