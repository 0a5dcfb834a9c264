"""Paired per-frame comparisons and the top-down picture of `evaluate`."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from radar_diffusion_ros.lab.per_frame import (
    TopDownRecorder,
    comparison_pairs,
    paired,
    paired_table,
)


def test_paired_counts_wins_and_brackets_the_mean_difference():
    p = paired([1.0, 2.0, 3.0, 0.5], [2.0, 2.0, 2.0, 1.0])
    assert (p.frames, p.wins) == (4, 2)  # 1 < 2 and 0.5 < 1; a tie is no win
    assert p.diff == pytest.approx(-0.125) and p.base == pytest.approx(1.75)
    assert p.low <= p.diff <= p.high and p.low >= -1.0 and p.high <= 1.0  # inside the range
    assert p.relative == pytest.approx(-0.125 / 1.75)
    # the same difference on every frame: no spread to resample
    q = paired([0.9, 1.9, 2.9], [1.0, 2.0, 3.0])
    assert q.wins == 3 and q.low == pytest.approx(-0.1) and q.high == pytest.approx(-0.1)


def test_paired_leaves_out_unscored_frames():
    p = paired([1.0, math.nan, 3.0], [2.0, 1.0, math.inf])
    assert (p.frames, p.wins, p.diff) == (1, 1, -1.0)
    assert paired([math.nan], [1.0]) is None and paired([], []) is None


def test_bootstrap_interval_narrows_with_more_frames():
    rng = np.random.default_rng(1)
    d = rng.normal(-0.05, 0.1, 400)
    few = paired(d[:8], np.zeros(8))
    many = paired(d, np.zeros(400))
    assert many.high - many.low < 0.5 * (few.high - few.low)
    assert many.low < -0.05 < many.high


def test_comparison_pairs():
    methods = ["radar", "dilation 3x3", "model 1 steps", "model 2 steps"]
    assert comparison_pairs(methods, ["radar", "dilation 3x3", "dilation 5x5"]) == [
        ("model 1 steps", "radar"),
        ("model 1 steps", "dilation 3x3"),
        ("model 2 steps", "radar"),
        ("model 2 steps", "dilation 3x3"),
        ("model 2 steps", "model 1 steps"),
    ]
    assert comparison_pairs(["radar", "dilation 3x3"], ["radar", "dilation 3x3"]) == []


def _rows(values: dict[str, list[float]]) -> list[dict]:
    return [
        {"frame": f"{i:05d}", "method": m, "cd_2d": v, "ucd_2d": 2 * v}
        for m, vs in values.items()
        for i, v in enumerate(vs)
    ]


def test_paired_table_reads_the_per_frame_rows():
    rows = _rows({"radar": [1.0, 1.0, 1.0], "model": [0.5, 1.5, 0.7]})
    text = paired_table(rows, [("model", "radar"), ("model", "missing")])
    lines = text.splitlines()
    assert lines[0].startswith("| A | B | frames | CD 2D: A won")
    assert lines[2].startswith("| model | radar | 3 | 2/3, -0.100 (-10.0 %) [")
    assert "| 2/3, -0.200 (-10.0 %) [" in lines[2]  # UCD: twice the values
    assert lines[3] == "| model | missing | 0 | - | - |"


def test_topdown_recorder_keeps_evenly_spread_frames_and_draws_them(tmp_path):
    rec = TopDownRecorder(3, total=7)
    ref = np.array([[5.0, 0.0, 0.0], [10.0, 2.0, 0.0]])
    for i in range(7):
        for method in ("radar", "model"):
            pts = np.array([[5.0, 0.1, 0.0, 1.0], [20.0, -5.0, 0.0, 1.0]])
            rec(f"{i:05d}", method, pts, ref, np.array([0.1, 9.0]))
    assert list(rec.frames) == ["00000", "00003", "00006"]
    assert [m for m, _, _ in rec.frames["00003"]["clouds"]] == ["radar", "model"]
    path = rec.write(tmp_path / "topdown.png", (0.0, 30.0), (-15.0, 15.0))
    img = cv2.imread(str(path))
    assert img.shape[0] > 3 * 320 and img.shape[1] > 2 * 320
    # the point on the reference is drawn blue, the far one red (BGR)
    tile = img[: 28 + 28 + 320, :320]
    assert (tile[..., 0] > 100).any() and (tile[..., 2] > 100).any()
    assert TopDownRecorder(0, total=7).write(tmp_path / "none.png", (0, 30), (-15, 15)) is None
    assert not (tmp_path / "none.png").exists()
    first = TopDownRecorder(2)  # the total unknown (a bag): the first frames
    for i in range(4):
        first(f"{i:05d}", "radar", ref, ref, np.zeros(len(ref)))
    assert list(first.frames) == ["00000", "00001"]
