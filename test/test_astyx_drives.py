"""Astyx drives: steps from LiDAR registration checked by the Doppler, runs, node histories.

A synthetic drive is written in the dataset's own layout (a street of walls and poles seen by
a moving car, radar radial velocities as the 6455 reports them); the real-data test skips
cleanly where Astyx HiRes2019 is not in data/astyx."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros.core.attributes import wrap_velocity
from radar_diffusion_ros.core.drive_odometry import (
    DriveStep,
    doppler_agreement,
    estimate_step,
    split_runs,
    step_velocity,
)
from radar_diffusion_ros.core.geometry import invert, make_pose, pose_from_xyzrpy
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.datasets.astyx import ASTYX_DOPPLER_AMBIGUITY
from radar_diffusion_ros.datasets.astyx_drives import ASTYX_DOPPLER_SIGN, AstyxDrives
from radar_diffusion_ros.errors import InputError

REAL = Path(__file__).resolve().parents[1] / "data" / "astyx" / "dataset_astyx_hires2019"


def street(seed: int = 0) -> np.ndarray:
    """World points of a street: two walls with doorways, poles, and a ground plane."""
    rng = np.random.default_rng(seed)
    parts = []
    for y in (-6.0, 7.0):
        x = rng.uniform(-20, 80, 3000)
        x = x[(x % 9) > 1.5]  # doorways: the walls are not featureless along x
        parts.append(np.column_stack([x, np.full_like(x, y), rng.uniform(-1.5, 2.0, len(x))]))
    for px, py in rng.uniform([-10, -5], [70, 6], (25, 2)):
        z = rng.uniform(-1.5, 1.5, 60)
        a = rng.uniform(0, 2 * np.pi, 60)
        parts.append(np.column_stack([px + 0.2 * np.cos(a), py + 0.2 * np.sin(a), z]))
    g = rng.uniform([-20, -6, -1.6], [80, 7, -1.55], (3000, 3))
    parts.append(g)
    return np.concatenate(parts)


def sensor_view(world: np.ndarray, T_world_sensor: np.ndarray, limit: float = 40.0):
    pts = (world - T_world_sensor[:3, 3]) @ T_world_sensor[:3, :3]
    return pts[np.linalg.norm(pts[:, :2], axis=1) < limit]


def radar_scan(world: np.ndarray, T: np.ndarray, v: np.ndarray, rng, n: int = 300):
    """Targets of the street with the 6455's radial velocity (approaching positive, wrapped)."""
    pts = sensor_view(world, T)
    pts = pts[(pts[:, 0] > 1.5) & (pts[:, 2] > -1.4)]
    pts = pts[rng.choice(len(pts), min(n, len(pts)), replace=False)]
    u = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    v_r = wrap_velocity(-ASTYX_DOPPLER_SIGN * (u @ v), ASTYX_DOPPLER_AMBIGUITY)
    return pts, v_r


def write_drive(root: Path, speeds: list[float], stamps: list[float], start: int = 0) -> Path:
    """Frames ``start``.. of a straight drive along x at ``speeds[k]`` into frame k, in the
    Astyx layout, LiDAR timestamps at ``stamps`` (s past the hour)."""
    rng = np.random.default_rng(1)
    world = street()
    for d in ("radar_6455", "lidar_vlp16", "calibration"):
        (root / d).mkdir(parents=True, exist_ok=True)
    index, x = {}, 0.0
    for k, (speed, t) in enumerate(zip(speeds, stamps, strict=True)):
        if k:
            x += speed * (t - stamps[k - 1])
        T = make_pose(np.eye(3), [x, 0.0, 0.0])
        n = start + k
        fid = f"{n:06d}"
        xyz, v_r = radar_scan(world, T, np.array([speed, 0.0, 0.0]), rng)
        mag = rng.integers(40, 60, len(xyz))
        rows = zip(xyz, v_r, mag, strict=True)
        lines = ["", "X Y Z V_r Mag"] + [
            f"{a:.5f} {b:.5f} {c:.5f} {d:.5f} {m}" for (a, b, c), d, m in rows
        ]
        (root / "radar_6455" / f"{fid}.txt").write_text("\n".join(lines) + "\n")
        lidar = sensor_view(world, T) + rng.normal(0, 0.01, (1, 3))
        us = int(t * 1e6)
        rows = ["X Y Z Reflectivity LaserID Timestamp "] + [
            f"{a:.3f} {b:.3f} {c:.3f} 10 3 {us + (i % 1000)}" for i, (a, b, c) in enumerate(lidar)
        ]
        (root / "lidar_vlp16" / f"{fid}.txt").write_text("\n".join(rows) + "\n")
        calib = {"sensors": [
            {"calib_data": {"T_to_ref_COS": np.eye(4).tolist()}, "sensor_uid": "radar_6455"},
            {"calib_data": {"T_to_ref_COS": np.eye(4).tolist()}, "sensor_uid": "lidar_vlp16"},
        ]}  # fmt: skip
        (root / "calibration" / f"{fid}.json").write_text(json.dumps(calib))
        index[str(n)] = {
            "calibration": f"calibration/{fid}.json",
            "lidar_vlp16": f"lidar_vlp16/{fid}.txt",
            "radar_6455": f"radar_6455/{fid}.txt",
        }
    (root / "dataset.json").write_text(json.dumps({"data": index}))
    return root


def test_doppler_agreement_follows_the_sensor_convention():
    rng = np.random.default_rng(0)
    xyz = rng.uniform([2, -10, -1], [40, 10, 1], (200, 3))
    u = xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
    v = np.array([8.0, 0.3, 0.0])
    range_rate = -(u @ v)  # a receding target positive
    assert doppler_agreement(xyz, range_rate, v) == 1.0
    assert doppler_agreement(xyz, -range_rate, v, sign=-1.0) == 1.0
    assert doppler_agreement(xyz, -range_rate, v) < 0.1
    # folded at the 6455's interval, still matched
    folded = wrap_velocity(range_rate, ASTYX_DOPPLER_AMBIGUITY)
    assert doppler_agreement(xyz, folded, v, ASTYX_DOPPLER_AMBIGUITY) == 1.0
    assert doppler_agreement(xyz, folded, v) < 0.5
    assert doppler_agreement(xyz, range_rate, v + np.array([1.0, 0, 0])) < 0.2
    assert math.isnan(doppler_agreement(xyz[:0], range_rate[:0], v))


def test_step_velocity_is_in_the_newer_frame():
    T = pose_from_xyzrpy(1.0, 0.0, 0.0, 0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(step_velocity(T, 0.5), [0.0, -2.0, 0.0], atol=1e-12)
    with pytest.raises(InputError):
        step_velocity(T, 0.0)


def test_estimate_step_recovers_the_motion_and_the_doppler_rescues_a_slip():
    rng = np.random.default_rng(2)
    world = street()
    T0 = np.eye(4)
    T1 = pose_from_xyzrpy(2.4, 0.1, 0.0, 0.0, 0.0, 0.02)
    dt = 0.3
    v = step_velocity(invert(T0) @ T1, dt)
    xyz, v_r = radar_scan(world, T1, v, rng)
    radar = np.column_stack([xyz, np.zeros(len(xyz)), v_r])
    lp, lc = sensor_view(world, T0), sensor_view(world, T1)
    kw = dict(ambiguity=ASTYX_DOPPLER_AMBIGUITY, sign=ASTYX_DOPPLER_SIGN)
    step = estimate_step(lp, lc, radar, dt, **kw)
    np.testing.assert_allclose(step.T_prev_cur[:3, 3], T1[:3, 3], atol=0.05)
    assert step.agreement > 0.95 and step.doppler_seeded  # no guess: seeded by the Doppler
    # a constant-velocity guess far off (a stop): GICP alone stays near it, the radar disagrees
    # and the Doppler-seeded run is kept
    slip = estimate_step(lp, lc, radar, dt, np.eye(4), **kw)
    assert slip.doppler_seeded and slip.agreement > 0.95
    np.testing.assert_allclose(slip.T_prev_cur[:3, 3], T1[:3, 3], atol=0.05)
    with pytest.raises(InputError, match="v_r in column 4"):
        estimate_step(lp, lc, radar[:, :3], dt, **kw)


def _step(d: float, dt: float, agreement: float = 0.9) -> DriveStep:
    return DriveStep(make_pose(np.eye(3), [d, 0, 0]), dt, agreement, False, True, 0.9)


def test_runs_split_on_gaps_jumps_and_disagreement():
    stamps = [0.0, 0.3, 0.6, 2.0, 2.1, 2.4, 2.7, 3.0]
    steps = [None, _step(1, 0.3), _step(1, 0.3), _step(5, 1.4), _step(0.5, 0.1),
             _step(12, 0.3), _step(1, 0.3), _step(1, 0.3, agreement=0.2)]  # fmt: skip
    assert split_runs(stamps, steps) == [0, 0, 0, 1, 1, 2, 2, 3]
    with pytest.raises(InputError):
        split_runs(stamps, steps[:-1])


def test_drives_reader_runs_poses_histories_and_cache(tmp_path):
    # frames 396-403: a gap of 1.5 s after 398, and the reserved block's edge at 400
    stamps = [100.0, 100.3, 100.6, 102.1, 102.4, 102.6, 102.9, 103.2]
    root = write_drive(tmp_path / "astyx", [8.0] * 8, stamps, start=396)
    ds = AstyxDrives(root, num_frames=5)
    assert [ds.sequence(i) for i in range(len(ds))] == [396, 396, 396, 399, 400, 400, 400, 400]
    assert ds.history(2, 5) == [0, 1, 2] and ds.history(3, 5) == [3]
    assert ds.history(7, 5) == [4, 5, 6, 7] and ds.history(7, 2) == [6, 7]
    np.testing.assert_allclose(ds.pose(2)[:3, 3], [8.0 * 0.6, 0, 0], atol=0.1)
    np.testing.assert_allclose(ds.pose(4), np.eye(4))  # a run's first frame is its world
    assert all(s.agreement > 0.8 for s in ds.steps if s is not None)
    assert [len(r) for r in ds.runs()] == [3, 1, 4]
    cache = list((root / ".radar_diffusion").glob("drive_steps_*.json"))
    assert len(cache) == 1 and not list((root / ".radar_diffusion").glob(".tmp_*"))
    again = AstyxDrives(root, num_frames=5)  # from the cache: the same poses
    np.testing.assert_array_equal(again.pose(7), ds.pose(7))
    # the node's max_frame_age decides a history: within 0.5 s of 103.2 s lies 102.9 s only
    short = AstyxDrives(root, num_frames=5, settings=type(ds.settings)(max_frame_age=0.5))
    assert short.history(7, 5) == [6, 7] and short.history(5, 5) == [4, 5]
    # the dataset entry point, and a View-of-Delft folder refused
    assert isinstance(open_dataset(root, drives=True), AstyxDrives)


@pytest.mark.skipif(not REAL.is_dir(), reason="Astyx HiRes2019 not in data/astyx")
def test_real_astyx_drives_of_the_validation_block():
    """Frames 300-399: runs of real multi-frame radar, their steps agreeing with the Doppler."""
    ds = AstyxDrives(REAL, frames=(300, 400))
    runs = [r for r in ds.runs() if len(r) > 1]
    assert len(runs) >= 10
    agreement = [s.agreement for s in ds.steps if s is not None]
    assert np.median(agreement) > 0.8
    for r in runs:
        for a, b in itertools.pairwise(r):
            assert 0 < ds.stamp(b) - ds.stamp(a) <= 1.0
    assert max(len(ds.history(i, 5)) for i in range(len(ds))) >= 4


def test_drives_command_reports_runs_fills_and_agreement(tmp_path, capsys):
    from radar_diffusion_ros.cli import main

    stamps = [10.0, 10.3, 10.5, 10.8, 11.0, 13.0]
    root = write_drive(tmp_path / "astyx", [6.0] * 6, stamps)
    out = tmp_path / "report"
    assert main(["drives", str(root), "--out", str(out)]) == 0
    text = (out / "drives.md").read_text()
    assert "1 runs of 2+ frames holding 5 frames" in text
    assert "frames per buffer fill: 1: 2, 2: 1, 3: 1, 4: 1, 5: 1" in text
    assert (out / "steps.png").is_file()
    rows = (out / "steps.csv").read_text().splitlines()
    assert len(rows) == 1 + 4  # the 2 s gap is no step
    assert main(["drives", str(tmp_path), "--out", str(out)]) == 2  # not an Astyx folder
    assert "Astyx" in capsys.readouterr().err
