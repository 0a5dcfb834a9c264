"""The paper suite on a short simulated drive: every table, the pair rule, the GT convention."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.networks import build_network
from radar_diffusion_ros.datasets.vod import VoDDataset
from radar_diffusion_ros.lab.paper_suite import registration_pairs, run_paper_suite, write_results
from radar_diffusion_ros.lab.simulator import simulate
from radar_diffusion_ros.runtime.enhancer import Enhancer, default_model_path
from radar_diffusion_ros.runtime.export import export_model


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    root = tmp_path_factory.mktemp("suite")
    simulate(root / "sim", frames=14, seed=7)
    return root, VoDDataset(root / "sim")


def test_pairs_are_more_than_min_distance_apart_in_one_sequence(drive):
    _, ds = drive
    pairs = registration_pairs(ds, range(len(ds)), min_distance=1.0)
    assert pairs
    for i, j in pairs:
        assert j > i and ds.sequence(i) == ds.sequence(j)
        d = np.linalg.norm(ds.pose(j)[:3, 3] - ds.pose(i)[:3, 3])
        d_prev = np.linalg.norm(ds.pose(j - 1)[:3, 3] - ds.pose(i)[:3, 3])
        assert d > 1.0 and (j - 1 == i or d_prev <= 1.0)  # the first frame past 1 m


def test_suite_tables_and_results_file(drive):
    root, ds = drive
    ours = Enhancer.from_file(default_model_path())
    hd = {"model": {"kind": "radarhd", "preset": "tiny"}, "inference": {"steps": 1}}
    hd_cfg = Config.from_dict({**ours.config.to_dict(), **hd})
    hd_path = export_model(build_network(hd_cfg.model).eval(), hd_cfg, root / "hd.ts")
    baseline = Enhancer.from_file(hd_path)
    missing = root / "no_inception_weights.pth"  # so FID is unavailable on every machine
    result = run_paper_suite(
        ds, ours, baseline, ablations={"same model again": ours}, steps=(1, 2), every=3,
        progress=False, log=lambda _m: None, fid_weights=str(missing),
    )  # fmt: skip
    assert result.frames == 5 and result.pairs >= 3
    for name in ("radar", "RadarHD baseline", "ours (1 steps)"):
        assert f"| {name} |" in result.table1
    assert "unavailable" in result.table1  # no Inception weights: said, not made up
    assert str(missing) in result.table1 or "pytorch_fid" in result.table1  # and why
    # LiDAR registered with the ground-truth convention must mostly succeed
    assert result.registration["lidar"]["recall"] >= 0.6, result.registration["lidar"]
    assert math.isfinite(result.registration["radar"]["rte_all"])
    # The frontier at the default steps reproduces Table I (same seed, same frames)
    row1 = next(r for r in result.frontier_rows if r["steps"] == 1)
    t1 = next(line for line in result.table1.splitlines() if "ours" in line).split("|")
    assert f"{row1['cd_2d']:.3f}" == t1[3].strip()
    assert "| **1** (default)" in result.frontier and "same model again" in result.table3
    path = write_results(result, root / "docs", "sim", "radar-diffusion evaluate --suite paper",
                         {"ours": "models/x.ts"})  # fmt: skip
    text = path.read_text()
    assert "Table II" in text and "--suite paper" in text
    assert (root / "docs" / "frontier.png").stat().st_size > 1000


def test_cli_suite_writes_results_and_rejects_bad_ablation(drive, capsys):
    from radar_diffusion_ros.cli import main

    root, _ = drive
    hd = root / "hd.ts"  # written by the test above (module order); rebuild if run alone
    if not hd.is_file():
        ours = Enhancer.from_file(default_model_path())
        cfg = Config.from_dict({**ours.config.to_dict(), "model": {"kind": "radarhd"}})
        export_model(build_network(cfg.model).eval(), cfg, hd)
    args = ["evaluate", "--suite", "paper", "--dataset", str(root / "sim"), "--baseline", str(hd),
            "--frontier-steps", "1", "--every", "6", "--out", str(root / "cli")]  # fmt: skip
    assert main(args) == 0
    text = (root / "cli" / "results.md").read_text()
    assert "Table III" in text and "--suite paper" in text and "RadarHD baseline" in text
    assert main([*args, "--ablation", "no-equals-sign"]) == 2
    assert "LABEL=MODEL" in capsys.readouterr().err
