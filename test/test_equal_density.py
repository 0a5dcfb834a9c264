"""benchmarks/equal_density.py: a candidate's CD / UCD at the default's point count."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

HEADER = "| method | CD 2D | MHD 2D | UCD 2D | points | frames |\n|---|---|---|---|---|---|\n"


def _tool(monkeypatch, name: str = "equal_density"):
    """The module ``benchmarks/<name>.py``, importing its neighbours (card_table, ...) as
    ``python benchmarks/<name>.py`` does."""
    folder = Path(__file__).parents[1] / "benchmarks"
    monkeypatch.syspath_prepend(str(folder))
    spec = importlib.util.spec_from_file_location(name, folder / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _summary(path: Path, rows: list[tuple[str, float, float, int]]) -> Path:
    body = "".join(f"| {m} | {cd} | 0.1 | {ucd} | {n} | 80 |\n" for m, cd, ucd, n in rows)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# Evaluation\n\n" + HEADER + "| radar | 0.6 | 0.1 | 0.7 | 100 | 80 |\n" + body)
    return path


def test_candidate_is_read_at_the_defaults_point_count(tmp_path, capsys, monkeypatch):
    tool = _tool(monkeypatch)
    sweep = _summary(
        tmp_path / "low1" / "summary.md",
        [("model candidate 1 steps p x0.8", 0.48, 0.30, 5000), ("model c p x1", 0.46, 0.34, 4000)],
    )
    ref = _summary(tmp_path / "ref.md", [("model default 1 steps", 0.50, 0.30, 4500)])
    cd, ucd = tool.at_points(tool.model_means(sweep), 4500)
    assert (cd, ucd) == (pytest.approx(0.47), pytest.approx(0.32))  # halfway
    with pytest.raises(ValueError, match="outside the sweep's 4000-5000"):
        tool.at_points(tool.model_means(sweep), 6000)
    monkeypatch.setattr(sys, "argv", ["equal_density.py", str(sweep), str(ref)])
    assert tool.main() == 0
    out = capsys.readouterr().out
    assert "| low1 | 0.500 / 0.300, 4500 points | 0.470 / 0.320 | -6.0 %, +6.7 % |" in out
