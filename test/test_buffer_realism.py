"""Buffer realism (core.buffer_realism), the RaFlow clip reader and the buffer report."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros.config import BEVConfig
from radar_diffusion_ros.core.buffer_realism import (
    aggregate_buffer_stats,
    buffer_frame_stats,
    compare_buffer,
)
from radar_diffusion_ros.core.geometry import invert, relative
from radar_diffusion_ros.datasets.raflow_clips import read_raflow_clip, read_raflow_clips
from radar_diffusion_ros.errors import DatasetError, InputError

STEP = 1.3  # sensor motion per frame (m), along its heading
TURNS = np.radians([0.0, 1.5, -1.0, 2.0, -0.5, 1.0, -2.0, 1.0])  # heading change per frame


def _pose(k: int) -> np.ndarray:
    """T_world_sensor of frame k: 1.3 m along the heading, which turns by TURNS[k] (the
    steps differ, so composing them in the wrong order gives wrong poses)."""
    heading = np.cumsum(TURNS)
    xy = np.zeros(2)
    for j in range(k):
        xy += STEP * np.array([math.cos(heading[j]), math.sin(heading[j])])
    c, s = math.cos(heading[k]), math.sin(heading[k])
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = xy
    return T


def _scene(rng: np.random.Generator) -> np.ndarray:
    """Static structure, always in view: a grid jittered by +-0.2 m, x 10..18 m every 3.9 m
    (3 steps: an uncompensated or doubled step lands >= 0.9 m from any point), |y| <= 3 m
    every 1.5 m."""
    x, y = np.meshgrid(np.arange(10.0, 18.0, 3.9), np.arange(-3.0, 3.1, 1.5))
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    pts[:, :2] += rng.uniform(-0.2, 0.2, (len(pts), 2))
    return pts


def _ghosts(k: int) -> np.ndarray:
    """Frame k's two ghosts, at world spots used by no other frame and far from structure."""
    xs = np.arange(16.0, 29.0, 2.5)
    return np.array([[xs[k], -8.0, 0.0], [xs[k], -10.5, 0.0]])


def _sequence(n: int = 6, ghosts: bool = False) -> tuple[list[np.ndarray], list]:
    """A static scene seen from the moving sensor: frames in the sensor frame, T_prev_cur."""
    world = _scene(np.random.default_rng(3))
    frames, motions = [], []
    for k in range(n):
        pts = np.vstack([world, _ghosts(k)]) if ghosts else world
        T = invert(_pose(k))
        frames.append(pts @ T[:3, :3].T + T[:3, 3])
        motions.append(None if k == 0 else relative(_pose(k), _pose(k - 1)))
    return frames, motions


def test_static_scene_persists_after_ego_motion_only() -> None:
    frames, motions = _sequence()
    rows = buffer_frame_stats(frames, motions)
    n = len(_scene(np.random.default_rng(3)))
    assert [r["n_box"] for r in rows] == [n] * 6
    assert math.isnan(rows[0]["persist_0.5"]) and math.isnan(rows[0]["ego_step"])
    assert all(r["persist_0.5"] == 1.0 for r in rows[1:])
    assert all(math.isnan(r["isolated_1"]) for r in rows[:4])  # buffer not full yet
    assert rows[4]["isolated_1"] == rows[5]["isolated_1"] == 0.0
    assert rows[1]["ego_step"] == pytest.approx(STEP)
    # no ego-motion compensation: the 1.3 m step leaves almost nothing within 0.5 m
    still = buffer_frame_stats(frames, [None] + [np.eye(4)] * 5)
    assert max(r["persist_0.5"] for r in still[1:]) < 0.1
    # the motion inverted (T_cur_prev instead of T_prev_cur) is a 2.6 m error: no match
    wrong = buffer_frame_stats(frames, [None] + [invert(T) for T in motions[1:]])
    assert max(r["persist_0.5"] for r in wrong[1:]) < 0.1


def test_isolated_ghosts_are_counted() -> None:
    frames, motions = _sequence(ghosts=True)
    rows = buffer_frame_stats(frames, motions)
    n = len(_scene(np.random.default_rng(3)))
    assert all(r["persist_0.5"] == pytest.approx(n / (n + 2)) for r in rows[1:])
    for r in rows[4:]:  # 5 frames x 2 ghosts, none near structure or each other
        assert r["isolated_1"] == pytest.approx(10 / (5 * (n + 2)))
    agg = aggregate_buffer_stats("synthetic", rows)
    assert agg.n_defined["isolated_1"] == 2 and agg.n_defined["persist_0.5"] == 5
    assert agg.values["isolated_1"] == pytest.approx(10 / (5 * (n + 2)))


def test_buffer_chains_large_motions() -> None:
    # All around view (a 60 m box, 180 deg), 25-30 deg turns and steps up to 3 m: composing
    # the motions in the wrong order misplaces the older frames by metres.
    wide = BEVConfig(x_range=(-30.0, 30.0), y_range=(-30.0, 30.0), resolution=0.5, fov_deg=180)
    rng = np.random.default_rng(5)
    x, y = np.meshgrid(np.arange(-8.0, 9.0, 4.0), np.arange(-8.0, 9.0, 4.0))
    world = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    poses = [np.eye(4)]
    for turn in (28.0, -25.0, 30.0, -27.0, 26.0):
        c, s = math.cos(math.radians(turn)), math.sin(math.radians(turn))
        step = np.eye(4)
        step[:2, :2] = [[c, -s], [s, c]]
        step[:2, 3] = rng.uniform(-3.0, 3.0, 2)
        poses.append(poses[-1] @ step)
    frames = [world @ invert(T)[:3, :3].T + invert(T)[:3, 3] for T in poses]
    motions = [None] + [relative(poses[k], poses[k - 1]) for k in range(1, len(poses))]
    rows = buffer_frame_stats(frames, motions, wide)
    assert all(r["n_box"] == len(world) for r in rows)
    assert rows[4]["isolated_1"] == rows[5]["isolated_1"] == 0.0


def test_none_motion_breaks_the_buffer() -> None:
    frames, motions = _sequence(n=8)
    motions[3] = None
    rows = buffer_frame_stats(frames, motions)
    assert math.isnan(rows[3]["persist_0.5"]) and rows[4]["persist_0.5"] == 1.0
    assert [math.isnan(r["isolated_1"]) for r in rows] == [True] * 7 + [False]


def test_box_range_and_spread_by_hand() -> None:
    pts = np.array(
        [
            [10.0, 0.0, 0.0],
            [10.0, 4.0, 0.0],
            [20.0, -4.0, 0.0],
            [5.0, 2.0, 0.0],
            [35.0, 0.0, 0.0],  # beyond the box
            [1.0, 10.0, 0.0],  # outside the +-60 deg wedge
            [10.0, 1.0, 3.0],  # above the z window
        ]
    )
    (row,) = buffer_frame_stats([pts], [None])
    assert row["n_box"] == 4
    r = np.hypot([10.0, 10.0, 20.0, 5.0], [0.0, 4.0, -4.0, 2.0])
    assert row["range_median"] == pytest.approx(np.median(r))
    q1, q3 = np.percentile([0.0, 4.0, -4.0, 2.0], [25, 75])
    assert row["lateral_iqr"] == pytest.approx(q3 - q1)
    # a ground-referenced window at a 0.5 m mount cuts the radar-frame z differently
    ground = BEVConfig(z_reference="ground", z_range=(-0.3, 2.2), gamma=-0.3)
    (low,) = buffer_frame_stats([pts[:4] - [0, 0, 0.7]], [None], ground, 0.5)
    assert low["n_box"] == 4
    (too_low,) = buffer_frame_stats([pts[:4] - [0, 0, 0.9]], [None], ground, 0.5)
    assert too_low["n_box"] == 0 and math.isnan(too_low["range_median"])


def test_bad_input_and_compare() -> None:
    with pytest.raises(InputError):
        buffer_frame_stats([np.zeros((3, 3))], [None, None])
    with pytest.raises(InputError):
        buffer_frame_stats([np.zeros((3, 2))], [None])
    with pytest.raises(InputError):
        buffer_frame_stats([np.zeros((3, 3)), np.zeros((3, 3))], [None, np.eye(3)])
    a = aggregate_buffer_stats("a", [{"n_box": 100.0, "persist_0.5": 0.5}] * 2)
    b = aggregate_buffer_stats("b", [{"n_box": 130.0, "persist_0.5": 0.55}])
    comps = {c.key: c for c in compare_buffer(b, a)}
    assert comps["n_box"].deviation == pytest.approx(0.3) and not comps["n_box"].passed
    assert comps["persist_0.5"].deviation == pytest.approx(0.1) and comps["persist_0.5"].passed
    assert math.isnan(comps["isolated_1"].deviation) and not comps["isolated_1"].passed


# -- RaFlow clips ----------------------------------------------------------------------


def _pair(pc1: np.ndarray, pc2: np.ndarray, pred_t: np.ndarray) -> dict:
    """One result file in RaFlow's layout: 3 x N point lists, per-point flow and mask."""
    return {
        "pc1": pc1.T.tolist(),
        "pc2": pc2.T.tolist(),
        "pred_f": np.zeros_like(pc1.T).tolist(),
        "pred_m": np.zeros(len(pc1)).tolist(),
        "pred_t": pred_t.tolist(),
    }


def _write_clip(folder: Path, first: int = 10, n: int = 3, broken: bool = False) -> list:
    """``n`` pair files from the synthetic sequence; ``broken``: the last pair's pc1 is not
    the previous pc2. pred_t maps pc1 into pc2's frame (T_cur_prev)."""
    frames, motions = _sequence(n + 1)
    folder.mkdir(parents=True)
    for i in range(n):
        pc1 = frames[i] + (0.3 if broken and i == n - 1 else 0.0)
        data = _pair(pc1, frames[i + 1], invert(motions[i + 1]))
        (folder / f"{first + i}.json").write_text(json.dumps(data))
    return motions


def test_raflow_reader(tmp_path: Path) -> None:
    motions = _write_clip(tmp_path / "delft_3")
    clip = read_raflow_clip(tmp_path / "delft_3")
    frames, _ = _sequence(4)
    assert clip.name == "delft_3" and clip.breaks == 0 and len(clip.frames) == 4
    assert all(np.allclose(a, b) for a, b in zip(clip.frames, frames, strict=True))
    assert clip.pred_motions[0] is None
    assert all(np.allclose(a, b) for a, b in zip(clip.pred_motions[1:], motions[1:], strict=True))
    _write_clip(tmp_path / "delft_12", first=13, broken=True)
    clips = read_raflow_clips(tmp_path)
    assert [c.name for c in clips] == ["delft_3", "delft_12"]  # by clip number
    broken = clips[1]
    assert broken.breaks == 1 and len(broken.frames) == 5
    assert [m is None for m in broken.pred_motions] == [True, False, False, True, False]
    assert len(read_raflow_clips(tmp_path / "delft_3")) == 1  # a clip folder itself


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{not json", "not valid JSON"),
        (json.dumps({"pc1": [[0.0]] * 3, "pred_t": np.eye(4).tolist()}), "'pc2' missing"),
        (json.dumps({"pc1": [[0.0, 1.0, 2.0]] * 2, "pc2": [[0.0]] * 3}), "3 x N"),
        (json.dumps({"pc1": [[0.0]] * 3, "pc2": [[0.0]] * 3, "pred_t": [[2.0] * 4] * 4}), "rigid"),
        (json.dumps({"pc1": [[0.0]] * 3, "pc2": [[0.0]] * 3, "pred_t": [1.0, 2.0]}), "4x4"),
        (json.dumps([1, 2]), "JSON object"),
    ],
)
def test_raflow_reader_errors(tmp_path: Path, content: str, match: str) -> None:
    (tmp_path / "0.json").write_text(content)
    with pytest.raises(DatasetError, match=match):
        read_raflow_clip(tmp_path)


def test_raflow_reader_empty(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"no K\.json"):
        read_raflow_clip(tmp_path)
    with pytest.raises(DatasetError, match="no clip folders"):
        read_raflow_clips(tmp_path)
    with pytest.raises(DatasetError, match="not found"):
        read_raflow_clips(tmp_path / "missing")


def test_gicp_motion_and_report(tmp_path: Path) -> None:
    from radar_diffusion_ros.lab.buffer_report import (
        buffer_markdown,
        estimate_motions,
        in_camera_image,
        raflow_buffer_stats,
    )

    frames, motions = _sequence()
    off = [None] + [T @ _shift(0.25, -0.1) for T in motions[1:]]
    est, summary = estimate_motions(frames, off)
    assert summary["refined"] == 5 and summary["kept"] == 0
    for T, T_true in zip(est[1:], motions[1:], strict=True):
        assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.05
    _write_clip(tmp_path / "delft_3", n=5)
    real = raflow_buffer_stats(tmp_path, "gicp", radar_height=0.0, bev=BEVConfig())
    assert real.n_frames == 6 and real.values["persist_0.5"] == pytest.approx(1.0)
    slow = raflow_buffer_stats(tmp_path, "pred_t", bev=BEVConfig(), stride=2)
    assert slow.n_frames == 6 and slow.values["ego_step"] == pytest.approx(2 * STEP, rel=0.01)
    text = buffer_markdown(real, [slow])
    assert "| ego translation / frame (m) | **1.30** | 2.60 | +100 % OUT |" in text
    # the camera crop: in front of a forward-looking camera 1 m above the radar
    T_cam_radar = np.array([[0, -1, 0, 0], [0, 0, -1, 1.0], [1, 0, 0, 0], [0, 0, 0, 1.0]])
    P = np.array([[1500.0, 0, 968, 0], [0, 1500, 608, 0], [0, 0, 1, 0]])
    pts = np.array([[10.0, 0.0, 0.0], [-10.0, 0.0, 0.0], [10.0, 9.0, 0.0], [2.0, 0.0, 0.0]])
    assert in_camera_image(pts, P, T_cam_radar).tolist() == [True, False, False, False]


def _shift(dx: float, dy: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, 3] = dx, dy
    return T
