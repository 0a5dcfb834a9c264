"""Per-point confidence: calibration fit and map, config checks, the Enhancer's output,
the evaluation's reliability files and the export of a fitted table."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from _synthetic import SMALL_BEV, TINY_NET

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.bev import decode
from radar_diffusion_ros.core.confidence import (
    calibrate,
    calibration_error,
    fit_calibration,
    reliability,
)
from radar_diffusion_ros.errors import ConfigError


def miscalibrated(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Raw probabilities whose true hit rate is p**2 (over-confident everywhere)."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 1, n)
    return p, rng.uniform(0, 1, n) < p**2


def test_calibrate_is_piecewise_linear_held_and_identity_without_table():
    p = np.array([0.0, 0.2, 0.5, 0.75, 1.0], np.float32)
    np.testing.assert_array_equal(calibrate(p, ()), p)
    table = ((0.2, 0.1), (0.6, 0.3), (0.8, 0.9))
    out = calibrate(p, table)
    assert out.dtype == np.float32 and out.shape == p.shape
    np.testing.assert_allclose(out, [0.1, 0.1, 0.25, 0.75, 0.9], atol=1e-6)
    assert calibrate(0.4, table).shape == ()


def test_fit_brings_a_known_miscalibration_back_to_the_diagonal():
    raw, hit = miscalibrated(40_000, seed=1)
    before = calibration_error(reliability(raw, hit))
    assert before == pytest.approx(1 / 6, abs=0.02)  # E|p - p^2|
    fit = fit_calibration(raw, hit, bins=20)
    table = np.array(fit.table)
    assert (np.diff(table[:, 0]) > 0).all()  # raw strictly ascending
    assert (np.diff(table[:, 1]) >= 0).all()  # monotone
    assert fit.reliability and sum(b.count for b in fit.reliability) == raw.size
    # on fresh frames the fitted map is calibrated, and it follows p^2
    raw2, hit2 = miscalibrated(40_000, seed=2)
    after = calibration_error(reliability(calibrate(raw2, fit.table), hit2))
    assert after < 0.02 < before / 5
    np.testing.assert_allclose(calibrate([0.3, 0.5, 0.9], fit.table), [0.09, 0.25, 0.81], atol=0.04)
    # the fitted table is one the config accepts
    Config.from_dict({"inference": {"confidence_calibration": [list(r) for r in fit.table]}})


def test_fit_pools_violators_and_survives_degenerate_input():
    # hit rate falls from the 2nd to the 3rd group: pooled into one monotone step
    raw = np.repeat([0.1, 0.3, 0.5, 0.7], 100)
    hit = np.concatenate([np.arange(100) < k for k in (10, 60, 40, 90)])
    table = fit_calibration(raw, hit, bins=4).table
    np.testing.assert_allclose(table, [(0.1, 0.1), (0.4, 0.5), (0.7, 0.9)])
    assert fit_calibration(np.zeros(0), np.zeros(0, bool)).table == ()
    one = fit_calibration(np.full(50, 0.8), np.arange(50) < 10).table
    assert one == ((pytest.approx(0.8), pytest.approx(0.2)),)
    with pytest.raises(ValueError, match="hit flags"):
        fit_calibration(np.zeros(3), np.zeros(2, bool))


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ([[0.5, 0.2], [0.3, 0.4]], "strictly ascending"),
        ([[0.3, 0.2], [0.3, 0.4]], "strictly ascending"),
        ([[0.3, 0.6], [0.5, 0.4]], "non-decreasing"),
        ([[0.3, 1.2]], r"both in \[0, 1\]"),
        ([[-0.1, 0.2]], r"both in \[0, 1\]"),
        ([[0.3]], "expected 2 values"),
    ],
)
def test_config_rejects_a_bad_table(table, match):
    with pytest.raises(ConfigError, match=match):
        Config.from_dict({"inference": {"confidence_calibration": table}})


def test_config_checks_the_radius_and_keeps_a_good_table():
    with pytest.raises(ConfigError, match="confidence_radius"):
        Config.from_dict({"inference": {"confidence_radius": 0.0}})
    cfg = Config.from_dict({"inference": {"confidence_calibration": [[0.1, 0.0], [0.9, 0.7]]}})
    assert cfg.inference.confidence_calibration == ((0.1, 0.0), (0.9, 0.7))
    assert Config.from_json(cfg.to_json()) == cfg  # what a model file embeds


def test_decode_extra_column_is_the_image_at_each_point():
    cfg = Config.from_dict({"bev": SMALL_BEV}).bev.in_radar_frame()
    rng = np.random.default_rng(0)
    bev = np.where(rng.random((64, 64)) < 0.1, rng.integers(1, 256, (64, 64)), 0).astype(np.uint8)
    extra = rng.random((64, 64)).astype(np.float32)
    plain, both = decode(bev, cfg, 1.0), decode(bev, cfg, 1.0, extra=extra)
    assert plain.shape[1] == 4 and both.shape == (plain.shape[0], 5)
    np.testing.assert_array_equal(both[:, :4], plain)
    rows, cols = np.nonzero(bev >= 1)
    np.testing.assert_array_equal(both[:, 4], extra[rows, cols])


def occupancy_model(path: Path, calibration=(), occupancy: bool = True) -> Path:
    """An untrained tiny diffusion model (64 x 64 BEV, 1 step) whose head has random weights:
    heights and occupancy probabilities vary over the image."""
    from radar_diffusion_ros.core.networks import build_network
    from radar_diffusion_ros.runtime.export import export_model

    inference = {"steps": 1, "threshold": 1.0, "bf16": False, "occupancy_threshold": 0.3,
                 "confidence_calibration": [list(r) for r in calibration]}  # fmt: skip
    cfg = Config.from_dict(
        {"bev": SMALL_BEV, "model": {**TINY_NET, "occupancy_head": occupancy},
         "inference": inference, "sde": {"T": 10}}
    )  # fmt: skip
    torch.manual_seed(0)
    net = build_network(cfg.model)
    torch.nn.init.normal_(net.backbone.head.weight, std=0.3)
    torch.nn.init.constant_(net.backbone.head.bias, 0.4)
    return export_model(net, cfg, path)


def radar_cloud(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = 200
    return np.stack(
        [rng.uniform(0.5, 7, n), rng.uniform(-3, 3, n), rng.uniform(-0.5, 1.5, n)], axis=1
    ).astype(np.float32)


def pixel_values(image: np.ndarray, points: np.ndarray, bev) -> np.ndarray:
    rows = np.floor((bev.x_range[1] - points[:, 0]) / bev.resolution).astype(int)
    cols = np.floor((bev.y_range[1] - points[:, 1]) / bev.resolution).astype(int)
    return image[rows, cols]


def test_enhancer_confidence_is_the_occupancy_of_each_point(tmp_path):
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    enh = Enhancer.from_file(occupancy_model(tmp_path / "occ.ts"), backend="torchscript")
    res = enh.enhance([radar_cloud()], [np.eye(4)])
    k = len(res.points)
    assert k > 50 and res.points.shape == (k, 4) and res.confidence.shape == (k,)
    assert res.confidence.dtype == np.float32
    assert res.confidence.min() >= 0 and res.confidence.max() <= 1
    bev = enh.bev_geometry()
    # identity table: the confidence is the occupancy probability at the point's pixel
    np.testing.assert_array_equal(res.confidence, pixel_values(res.occupancy, res.points, bev))
    assert res.confidence.min() >= 0.3 and np.ptp(res.confidence) > 0.05  # kept pixels vary
    cloud = res.with_confidence()
    assert cloud.shape == (k, 5) and cloud.dtype == np.float32
    np.testing.assert_array_equal(cloud[:, :4], res.points)
    np.testing.assert_array_equal(cloud[:, 4], res.confidence)

    table = ((0.3, 0.05), (0.6, 0.5), (0.9, 0.6))
    cal = Enhancer.from_file(occupancy_model(tmp_path / "cal.ts", table), backend="torchscript")
    again = cal.enhance([radar_cloud()], [np.eye(4)])
    np.testing.assert_array_equal(again.points, res.points)  # same net, same seed
    np.testing.assert_allclose(again.confidence, calibrate(res.confidence, table), atol=1e-6)

    plain = tmp_path / "plain.ts"
    none = Enhancer.from_file(occupancy_model(plain, occupancy=False), backend="torchscript")
    out = none.enhance([radar_cloud()], [np.eye(4)])
    assert len(out.points) > 0 and out.occupancy is None
    np.testing.assert_array_equal(out.confidence, np.ones(len(out.points), np.float32))


def test_recorder_counts_lidar_within_the_radius_in_2d(tmp_path):
    from radar_diffusion_ros.config import InferenceConfig
    from radar_diffusion_ros.lab.evaluation import ConfidenceRecorder, write_reliability

    inf = InferenceConfig(confidence_radius=0.5)
    rec = ConfidenceRecorder({"model": inf})
    pts = np.array([[1, 0, 0, 0.1, 0.9], [5, 0, 0, 0.1, 0.8], [9, 0, 0, 0.1, 0.2]], np.float32)
    ref = np.array([[1.3, 0.2, 5.0], [5.0, 0.6, 0.0]], np.float32)  # z is ignored
    rec("f0", "model", pts, ref)
    rec("f0", "radar", pts, ref)  # not a model with occupancy: ignored
    rec("f1", "model", pts[:1], np.zeros((0, 3), np.float32))  # no LiDAR: no hit
    raw, hit, frames = rec.samples("model")
    np.testing.assert_allclose(raw, [0.9, 0.8, 0.2, 0.9])
    assert hit.tolist() == [True, False, False, False] and frames == 2
    assert rec.samples("model", {"f1"})[2] == 1
    files = write_reliability(rec, tmp_path)
    assert sorted(p.name for p in files) == [
        "confidence_calibration_model.json", "reliability.png", "reliability_model.csv"
    ]  # fmt: skip
    doc = json.loads((tmp_path / "confidence_calibration_model.json").read_text())
    assert doc["radius_m"] == 0.5 and doc["points"] == 4 and doc["frames"] == 2
    lines = (tmp_path / "reliability_model.csv").read_text().splitlines()
    assert lines[0] == "bin_low,bin_high,mean_confidence,hit_rate,count"
    assert len(lines) == 3  # two bins: 0.2 and 0.8-0.9


def test_export_embeds_a_fitted_calibration(tmp_path):
    import dataclasses

    from _synthetic import small_config, synthetic_pairs

    from radar_diffusion_ros.cli import main
    from radar_diffusion_ros.lab.training.train import fit
    from radar_diffusion_ros.runtime.export import load_model

    cfg = small_config(str(tmp_path / "run"), iterations=2, ckpt_every=2)
    cfg = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, occupancy_head=True))
    ckpt = fit(cfg, synthetic_pairs(2), progress=False).last_checkpoint
    fitted = tmp_path / "confidence_calibration_model.json"
    fitted.write_text(json.dumps({"confidence_calibration": [[0.2, 0.1], [0.8, 0.6]],
                                  "radius_m": 0.4}))  # fmt: skip
    out = tmp_path / "m.ts"
    argv = ["export", str(ckpt), str(out), "--confidence-calibration", str(fitted)]
    assert main(argv) == 0
    inf = load_model(out).config.inference
    assert inf.confidence_calibration == ((0.2, 0.1), (0.8, 0.6)) and inf.confidence_radius == 0.4
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"confidence_calibration": [[0.8, 0.1], [0.2, 0.6]]}))
    bad_argv = ["export", str(ckpt), str(tmp_path / "x.ts"), "--confidence-calibration", str(bad)]
    assert main(bad_argv) == 2
    assert not (tmp_path / "x.ts").exists()
