"""benchmarks/clip_pooled.py: several evaluate runs pooled, the interval over whole clips."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

TOOL = Path(__file__).parents[1] / "benchmarks" / "clip_pooled.py"


def _tool():
    spec = importlib.util.spec_from_file_location("clip_pooled", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(
    folder: Path,
    values: dict[str, list[tuple[float, float]]],
    sequences: list[int] | None = None,
) -> Path:
    """An evaluate --out folder whose per_frame.csv has these (CD, UCD) per frame, and with
    ``sequences`` (one per frame) the sequence column evaluate writes."""
    folder.mkdir(parents=True)
    with open(folder / "per_frame.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", *(["sequence"] if sequences else []), "method", "points", "cd_2d",
                    "ucd_2d"])  # fmt: skip
        for method, rows in values.items():
            for i, (cd, ucd) in enumerate(rows):
                seq = [sequences[i]] if sequences else []
                w.writerow([f"{i:05d}", *seq, method, 10, cd, ucd])
    return folder


def test_pooled_means_and_clip_counts(tmp_path):
    tool = _tool()
    # two runs of 2 clips of 3 frames; the model wins clips 0, 2 and 3 on CD
    a = _run(
        tmp_path / "a",
        {
            "dilation 5x5": [(0.4, 0.3)] * 6,
            "model m 1 steps": [(0.2, 0.3)] * 3 + [(0.6, 0.3)] * 3,
        },
    )
    b = _run(
        tmp_path / "b",
        {
            "dilation 5x5": [(0.4, 0.2)] * 6,
            "model m 1 steps": [(0.3, 0.1)] * 6,
        },
    )
    sums = tool.clip_sums([a, b], clip_frames=3)
    assert sums["model m 1 steps"].shape == (4, 3)
    model, ref = sums["model m 1 steps"], sums["dilation 5x5"]
    np.testing.assert_allclose(model[:, 0] / model[:, 2], [0.2, 0.6, 0.3, 0.3])
    (dc, du), (c0, c1, u0, u1) = tool.pooled_change(model, ref, resamples=500)
    assert dc == pytest.approx(0.35 / 0.4 - 1)  # pooled 0.35 against 0.4
    assert du == pytest.approx(0.2 / 0.25 - 1)
    assert c0 < dc < c1 and u0 <= du <= u1
    assert c1 > 0  # one clip far behind: the interval over clips reaches past zero


def test_a_clear_winner_has_an_interval_below_zero_and_the_cli_prints_it(tmp_path):
    rng = np.random.default_rng(1)
    ref = [(0.5 + 0.05 * rng.standard_normal(), 0.3) for _ in range(40)]
    run = _run(
        tmp_path / "r",
        {
            "radar": [(0.6, 0.5)] * 40,
            "dilation 5x5": ref,
            "model m 1 steps": [(cd * 0.8, ucd * 0.9) for cd, ucd in ref],
        },
    )
    out = subprocess.run(
        [sys.executable, str(TOOL), str(run), "--clip-frames", "5"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    line = next(row for row in out.splitlines() if row.startswith("| model m"))
    assert "-20.0 % [-20.0, -20.0], -10.0 % [-10.0, -10.0]" in line and "8/8" in line
    assert "| radar | 0.600 / 0.500 | - | - |" in out


def test_bad_input_is_a_clear_message(tmp_path):
    run = _run(tmp_path / "r", {"dilation 5x5": [(0.4, 0.3)] * 4})
    bad = subprocess.run(
        [sys.executable, str(TOOL), str(run), "--clip-frames", "2", "--against", "dilation 9x9"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "no method 'dilation 9x9'" in bad.stderr
    missing = subprocess.run(
        [sys.executable, str(TOOL), str(tmp_path / "nowhere"), "--clip-frames", "2"],
        capture_output=True,
        text=True,
    )
    assert missing.returncode == 2 and "per_frame.csv" in missing.stderr


def test_clips_are_the_sequences_evaluate_wrote(tmp_path):
    tool = _tool()
    # clips of 2 and 4 frames: by sequence, not by a fixed clip length
    run = _run(
        tmp_path / "r",
        {
            "dilation 5x5": [(0.4, 0.3)] * 6,
            "model m 1 steps": [(0.2, 0.3)] * 2 + [(0.5, 0.3)] * 4,
        },
        sequences=[7, 7, 9, 9, 9, 9],
    )
    model = tool.clip_sums([run])["model m 1 steps"]
    np.testing.assert_allclose(model[:, 2], [2, 4])
    np.testing.assert_allclose(model[:, 0] / model[:, 2], [0.2, 0.5])
    out = subprocess.run(
        [sys.executable, str(TOOL), str(run)], capture_output=True, text=True, check=True
    ).stdout
    assert "1 runs, 2 clips, 6 frames" in out
    assert "1/2" in next(row for row in out.splitlines() if row.startswith("| model m"))


def test_an_old_csv_without_sequences_needs_the_clip_length(tmp_path):
    run = _run(tmp_path / "r", {"dilation 5x5": [(0.4, 0.3)] * 4})
    bad = subprocess.run([sys.executable, str(TOOL), str(run)], capture_output=True, text=True)
    assert bad.returncode == 2 and "--clip-frames" in bad.stderr
