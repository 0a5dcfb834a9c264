"""Atomic writes: the one helper, and every writer of the package that goes through it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros import io_utils
from radar_diffusion_ros.io_utils import atomic_path, atomic_write_text, replace_into

OLD = b"the previous, complete content\n"


class Boom(RuntimeError):
    pass


def test_clean_exit_renames_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "a.txt"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp.suffix == ".txt" and tmp.name.startswith(".")
        tmp.write_text("new")
    assert target.read_text() == "new"
    assert [p.name for p in target.parent.iterdir()] == ["a.txt"]
    assert atomic_write_text(target, "newer") == target and target.read_text() == "newer"


def test_partial_bytes_then_error_leave_the_target_untouched(tmp_path: Path) -> None:
    target = tmp_path / "a.bin"
    target.write_bytes(OLD)
    with pytest.raises(Boom), atomic_path(target) as tmp:
        tmp.write_bytes(b"half of the new")
        raise Boom
    assert target.read_bytes() == OLD
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]
    fresh = tmp_path / "fresh.bin"
    with pytest.raises(KeyboardInterrupt), atomic_path(fresh) as tmp:
        tmp.write_bytes(b"partial")
        raise KeyboardInterrupt
    assert not fresh.exists() and [p.name for p in tmp_path.iterdir()] == ["a.bin"]


def test_folders_replace_an_existing_folder(tmp_path: Path) -> None:
    out = tmp_path / "data"
    (out / "old").mkdir(parents=True)
    tmp = tmp_path / ".data.tmp"
    (tmp / "new").mkdir(parents=True)
    replace_into(tmp, out)
    assert [p.name for p in out.iterdir()] == ["new"]
    assert [p.name for p in tmp_path.iterdir()] == ["data"]
    with pytest.raises(Boom), atomic_path(tmp_path / "d2") as t:
        (t / "x").mkdir(parents=True)
        (t / "x" / "f").write_bytes(b"partial")
        raise Boom
    assert [p.name for p in tmp_path.iterdir()] == ["data"]


# --- every writer of the package -------------------------------------------------------------


def _rows() -> list[dict]:
    return [
        {"frame": "00000", "method": "radar", "cd_2d": 1.0, "ucd_2d": 2.0},
        {"frame": "00001", "method": "radar", "cd_2d": 1.5, "ucd_2d": 2.5},
    ]


def _bench_result() -> dict:
    stage = {"median_ms": 1.0, "p90_ms": 2.0, "n": 1}
    row = {"threads": 1, "steps": 1, "variant": "fp32-eager", "correct": True, "stages": {}}
    row["stages"]["end_to_end"] = stage
    return {
        "settings": {"threads": [1], "variants": ["fp32-eager"]},
        "machine": {"cpu_model": "cpu", "device": "cpu", "cpu_affinity": [0]},
        "results": [row],
    }


def _writers():
    from radar_diffusion_ros.lab.benchmark import write_json, write_plot
    from radar_diffusion_ros.lab.evaluation import write_cdf_plot, write_csv
    from radar_diffusion_ros.lab.paper_suite import write_frontier_plot
    from radar_diffusion_ros.lab.training import train
    from radar_diffusion_ros.runtime.offline import write_cloud_bin
    from radar_diffusion_ros.viz import write_png

    frontier = [{"steps": 1, "cd_2d": 1.0, "ucd_2d": 1.0, "latency_ms": 1.0}]
    return {
        "evaluation.write_csv": ("a.csv", lambda p: write_csv(_rows(), p)),
        "evaluation.write_cdf_plot": ("a.png", lambda p: write_cdf_plot(_rows(), p)),
        "viz.write_png": ("a.png", lambda p: write_png(p, np.zeros((4, 4), np.uint8))),
        "offline.write_cloud_bin": ("a.bin", lambda p: write_cloud_bin(p, np.zeros((3, 4)))),
        "benchmark.write_json": ("a.json", lambda p: write_json({"a": 1}, p)),
        "benchmark.write_plot": ("a.png", lambda p: write_plot(_bench_result(), p)),
        "training.checkpoint": ("a.pt", lambda p: train._atomic_save({"a": 1}, p)),
        "paper_suite.write_frontier_plot": (
            "a.png",
            lambda p: write_frontier_plot(frontier, 1, p),
        ),
        "training.plot_log": ("a.png", lambda p: train.plot_log(_train_log(p), p)),
        "io_utils.atomic_write_text (summary.md, report.md, results.md)": (
            "a.md",
            lambda p: atomic_write_text(p, "# new\n"),
        ),
    }


def _train_log(png: Path) -> Path:
    log = png.parent.parent / "log.csv"  # outside the folder the test lists
    log.write_text("step,loss,j_target,j_blank,occupancy_ratio\n1,1.0,0.5,0.5,1.0\n")
    return log


@pytest.mark.parametrize("name", sorted(_writers()))
def test_a_failing_writer_leaves_the_old_file_and_no_temporary(
    name: str, tmp_path: Path, monkeypatch
) -> None:
    """The writer works, then the final rename fails (say, a full disk at close): the old
    file must be intact and nothing else left, which only holds if it wrote through the
    helper. The same call without the failure replaces the file."""
    filename, write = _writers()[name]
    tmp_path = tmp_path / "out"
    tmp_path.mkdir()
    target = tmp_path / filename
    target.write_bytes(OLD)

    def fail(tmp: Path, path: Path) -> Path:
        assert Path(tmp).exists() and Path(tmp).stat().st_size > 0  # it had written there
        raise Boom

    monkeypatch.setattr(io_utils, "replace_into", fail)
    with pytest.raises(Boom):
        write(target)
    assert target.read_bytes() == OLD
    assert [p.name for p in tmp_path.iterdir()] == [filename]
    monkeypatch.undo()
    write(target)
    assert target.read_bytes() != OLD
    assert [p.name for p in tmp_path.iterdir()] == [filename]
