"""The CLI chain on a few simulated frames: simulate -> enhance -> evaluate, and demo."""

from __future__ import annotations

import csv

import cv2
import numpy as np
import pytest
from _synthetic import small_config, synthetic_pairs

from radar_diffusion_ros.cli import main
from radar_diffusion_ros.lab.training.checkpoint import export_checkpoint
from radar_diffusion_ros.lab.training.train import fit


@pytest.fixture(scope="module")
def model_and_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    cfg = small_config(str(root / "run"), iterations=4, ckpt_every=4)
    result = fit(cfg, synthetic_pairs(4), progress=False)
    model, _ = export_checkpoint(result.last_checkpoint, root / "model.ts")
    assert main(["simulate", "--out", str(root / "sim"), "--frames", "6", "--seed", "3",
                 "--quiet"]) == 0  # fmt: skip
    return root, model


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for command in ("simulate", "train", "export", "enhance", "evaluate", "demo"):
        assert command in out


def test_enhance_then_evaluate(model_and_data, capsys):
    root, model = model_and_data
    out = root / "enhanced"
    assert main(["enhance", str(root / "sim"), str(out), "--model", str(model), "--steps", "2",
                 "--pngs", "1"]) == 0  # fmt: skip
    bins = sorted(out.glob("*.bin"))
    assert len(bins) == 6
    assert all(b.stat().st_size % 16 == 0 for b in bins)
    assert len(list(out.glob("bev_*.png"))) == 1
    assert not list(out.glob(".*tmp*"))
    ev = root / "eval"
    assert main(["evaluate", "--dataset", str(root / "sim"), "--model", str(model),
                 "--steps", "1", "2", "--enhanced", str(out), "--out", str(ev)]) == 0  # fmt: skip
    summary = (ev / "summary.md").read_text()
    labels = ("radar", "dilation 3x3", "outlier removal + dilation", "dilation 5x5",
              "model 1 steps", "model 2 steps", "enhanced (folder)")  # fmt: skip
    for label in labels:
        assert f"| {label} |" in summary
    rows = (ev / "per_frame.csv").read_text().splitlines()
    assert len(rows) == 1 + 6 * len(labels)
    # each row names its frame's sequence (the clip a pooled reading resamples as a whole)
    from radar_diffusion_ros.datasets import open_dataset

    ds = open_dataset(root / "sim")
    want = {ds[i].frame_id: str(ds.sequence(i)) for i in range(len(ds))}
    with open(ev / "per_frame.csv", newline="") as f:
        got = {(r["frame"], r["sequence"]) for r in csv.DictReader(f)}
    assert got == set(want.items())
    assert (ev / "cdf_2d.png").stat().st_size > 1000
    # The folder written by `enhance` (seed 0, 2 steps) and the in-process run agree.
    means, paired = summary.split("## Frame by frame")
    table = {line.split("|")[1].strip(): line for line in means.splitlines() if "|" in line}
    assert table["model 2 steps"].split("|")[2] == table["enhanced (folder)"].split("|")[2]
    # frame by frame: each model row against raw radar and the classical rows, and the
    # later model rows against the first
    pairs = [ln.split("|")[1:4] for ln in paired.splitlines() if ln.startswith("| model")]
    pairs += [ln.split("|")[1:4] for ln in paired.splitlines() if ln.startswith("| enhanced")]
    assert {(a.strip(), b.strip()) for a, b, _ in pairs} == {
        *((a, b) for a in labels[4:] for b in labels[:4]),
        ("model 2 steps", "model 1 steps"),
        ("enhanced (folder)", "model 1 steps"),
    }
    # frames with an empty cloud are unscored, and left out of the pairs
    unscored = {a: int(table[a.strip()].split("|")[-2]) for a, _, _ in pairs}
    assert all(int(n) == 6 - unscored[a] for a, _, n in pairs)
    picture = cv2.imread(str(ev / "topdown.png"))  # 4 frames (the default), a row each
    assert picture is not None and picture.shape[1] > len(labels) * 300


def test_errors_are_one_line_and_exit_2(tmp_path, capsys):
    assert main(["enhance", str(tmp_path / "missing"), str(tmp_path / "o"),
                 "--model", str(tmp_path / "nope.ts")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "error: model file not found" in err and len(err.strip().splitlines()) == 1


def test_demo_runs_end_to_end(model_and_data, tmp_path):
    _, model = model_and_data
    from test_astyx import write_astyx

    out = tmp_path / "demo"
    real = write_astyx(tmp_path / "astyx", frames=3)
    assert main(["demo", "--out", str(out), "--frames", "6", "--model", str(model),
                 "--real", f"{real}#0:2"]) == 0  # fmt: skip
    report = (out / "report.md").read_text()
    assert "| radar |" in report and "| enhanced (" in report
    # the classical rows beside the node, and the real frames' own table
    assert report.count("| dilation 3x3 |") == 2 and f"Real frames, `{real}#0:2`" in report
    assert len(list(out.glob("bev_*.png"))) >= 1 and len(list(out.glob("topdown_*.png"))) >= 1
    assert np.isfinite(float(report.split("| radar |")[1].split("|")[0]))
    # every frame went through the node process and came back over DDS
    assert "Radar frames played: 6; enhanced clouds recorded: 6;" in report
    assert (out / "recorded" / "metadata.yaml").is_file() and not list(out.glob(".*"))


def test_threshold_sweep_samples_once_and_matches_single_runs(model_and_data):
    root, model = model_and_data

    def table(out, *extra):
        assert main(["evaluate", "--dataset", str(root / "sim"), "--model", str(model),
                     "--steps", "1", "--out", str(out), *extra]) == 0  # fmt: skip
        means = (out / "summary.md").read_text().split("## Frame by frame")[0]
        lines = means.splitlines()
        return {ln.split("|")[1].strip(): ln.split("|")[2:] for ln in lines if "| model" in ln}

    sweep = table(root / "sweep", "--thresholds", "1", "200")
    one = table(root / "one", "--thresholds", "1")
    assert sweep["model 1 steps thr 1"][:8] == one["model 1 steps"][:8]  # same metrics
    assert int(sweep["model 1 steps thr 200"][8]) < int(sweep["model 1 steps thr 1"][8])


def test_evaluate_history(model_and_data, capsys):
    root, model = model_and_data

    def radar_row(out, *extra):
        assert main(["evaluate", "--dataset", str(root / "sim"), "--model", str(model),
                     "--no-classical", "--steps", "1", "--out", str(out), *extra]) == 0  # fmt: skip
        text = (out / "summary.md").read_text()
        row = next(ln for ln in text.splitlines() if ln.startswith("| radar |"))
        return text, int(row.split("|")[-5])  # mean raw points per frame

    full, n_full = radar_row(root / "h_full")
    one, n_one = radar_row(root / "h_one", "--history", "1", "--figures", "0")
    assert (root / "h_full" / "topdown.png").is_file()
    assert not (root / "h_one" / "topdown.png").exists()  # --figures 0: no picture
    assert "1-frame radar history" in one and "-frame radar history" in full
    assert 0 < n_one < n_full  # one snapshot has fewer raw points than the aggregated history
    capsys.readouterr()
    assert main(["evaluate", "--dataset", str(root / "sim"), "--model", str(model),
                 "--history", "9", "--out", str(root / "h_bad")]) == 2  # fmt: skip
    assert "--history must be 1.." in capsys.readouterr().err
    assert main(["evaluate", "--dataset", str(root / "sim"), "--model", str(model),
                 "--figures", "-1", "--out", str(root / "f_bad")]) == 2  # fmt: skip
    assert "--figures must be 0 or more" in capsys.readouterr().err
    assert not (root / "f_bad").exists()


def test_shipped_baseline_enhances_from_the_cli(model_and_data):
    from radar_diffusion_ros.runtime.enhancer import (
        BASELINE_MODEL_NAME,
        Enhancer,
        default_model_path,
    )

    root, _ = model_and_data
    path = default_model_path(BASELINE_MODEL_NAME)
    enh = Enhancer.from_file(path)
    assert enh.config.model.kind == "radarhd" and enh.steps == enh.max_steps == 1
    out = root / "enhanced_hd"
    assert main(["enhance", str(root / "sim"), str(out), "--model", str(path)]) == 0
    assert len(sorted(out.glob("*.bin"))) == 6
