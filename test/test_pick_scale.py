"""benchmarks/pick_scale.py: the base networks' threshold rule (lowest CD within the UCD bound)."""

from __future__ import annotations

import sys
from pathlib import Path

from test_equal_density import _summary, _tool

SWEEP = [
    ("model c 1 steps p x1", 0.52, 0.23, 5800),
    ("model c 1 steps p x1.25", 0.50, 0.27, 4700),
    ("model c 1 steps p x1.4", 0.49, 0.29, 4300),  # the pick: lowest CD with UCD <= 0.293
    ("model c 1 steps p x1.6", 0.47, 0.31, 3800),  # lower CD, but past the bound
]


def _run(tmp_path: Path, row: str, default: tuple[float, float], capsys, monkeypatch):
    """pick_scale's command line on SWEEP as row ``row``, against a default's CD / UCD:
    (exit status, what it printed)."""
    tool = _tool(monkeypatch, "pick_scale")
    sweep = _summary(tmp_path / row / "summary.md", SWEEP)
    ref = _summary(tmp_path / "ref.md", [("model default 1 steps", *default, 5000)])
    monkeypatch.setattr(sys, "argv", ["pick_scale.py", str(sweep), str(ref)])
    return tool.main(), capsys.readouterr().out


def test_the_lowest_cd_inside_the_ucd_bound_is_picked(tmp_path, capsys, monkeypatch):
    status, out = _run(tmp_path, "val_low_1", (0.494, 0.293), capsys, monkeypatch)
    assert status == 0
    assert "| val_low_1 | default 0.494 / 0.293 | x1.4: 0.490 / 0.290, 4300 points |" in out


def test_no_scale_inside_the_bound_says_so_and_fails(tmp_path, capsys, monkeypatch):
    status, out = _run(tmp_path, "val_high_1", (1.0, 0.2), capsys, monkeypatch)
    assert status == 1
    assert "no scale keeps UCD <= 0.200" in out
