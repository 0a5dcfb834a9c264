"""Test-time ensemble: samples of the BEV and its mirror, averaged back in the BEV's frame."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from _synthetic import TINY_NET, synthetic_pairs
from test_astyx import write_astyx
from test_occupancy import occupancy_config

from radar_diffusion_ros.cli import main
from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.generate import average_samples, generate, mirrored_batch
from radar_diffusion_ros.core.networks import build_network
from radar_diffusion_ros.core.sde import MeanRevertingSDE
from radar_diffusion_ros.enhancer import Enhancer
from radar_diffusion_ros.errors import ConfigError, InputError
from radar_diffusion_ros.export import export_model, load_model
from radar_diffusion_ros.training.train import fit


def occupancy_cfg(**inference) -> Config:
    return Config.from_dict(
        {
            "model": {**TINY_NET, "occupancy_head": True, "prediction": "x0"},
            "inference": {"steps": 1, "threshold": 1.0, **inference},
        }
    )


def test_mirrored_batch_round_trips_and_averages_by_occupancy():
    x = torch.arange(2 * 1 * 3 * 4, dtype=torch.float32).reshape(2, 1, 3, 4)
    batch = mirrored_batch(x, 3)
    assert batch.shape == (6, 1, 3, 4)
    assert torch.equal(batch[2:4], x.flip(-1)) and torch.equal(batch[4:], x)
    same, none = average_samples(batch, None, 3)  # every sample the same world: itself
    assert none is None and torch.equal(same, x)
    # two samples of one pixel: sure of 0.8 (p 0.9) and unsure, blank (p 0.1)
    heights = torch.tensor([0.8, 0.0]).reshape(2, 1, 1, 1)
    probs = torch.tensor([0.9, 0.1]).reshape(2, 1, 1, 1)
    h, p = average_samples(heights, probs, 2)
    assert p.item() == pytest.approx(0.5) and h.item() == pytest.approx(0.72)
    h0, _ = average_samples(heights, torch.zeros_like(probs), 2)  # nobody sees it: the mean
    assert h0.item() == pytest.approx(0.4)


def test_generate_averages_a_sample_and_its_mirror_in_the_bev_frame():
    cfg = occupancy_cfg()
    sde = MeanRevertingSDE(cfg.sde)
    ramp = torch.linspace(0.0, 1.0, 16).expand(1, 1, 16, 16)

    def lopsided(x_t, cond, t):  # sees the left of the image only: not mirror-symmetric
        image = ramp.expand(x_t.shape[0], -1, -1, -1)
        return torch.cat([image, 8 * image - 4], dim=1)

    mu = torch.zeros(1, 1, 16, 16)
    one, occ1 = generate(lopsided, sde, cfg, mu, 1, torch.Generator().manual_seed(0))
    two, occ2 = generate(lopsided, sde, cfg, mu, 1, torch.Generator().manual_seed(0), ensemble=2)
    assert torch.allclose(one, ramp) and occ1 is not None and occ2 is not None
    # the mirrored sample, mirrored back, sees the right: the average is symmetric
    assert torch.allclose(occ2, occ2.flip(-1), atol=1e-6)
    assert torch.allclose(occ2, (occ1 + occ1.flip(-1)) / 2, atol=1e-6)
    assert torch.allclose(two, two.flip(-1), atol=1e-6)
    with pytest.raises(ConfigError, match="ensemble"):
        generate(lopsided, sde, cfg, mu, 1, ensemble=0)


def test_ensemble_is_validated_exported_and_set_per_call(tmp_path):
    with pytest.raises(ConfigError, match=r"inference.ensemble must be in 1\.\.8"):
        occupancy_cfg(ensemble=9)
    cfg = occupancy_cfg()
    torch.manual_seed(0)
    net = build_network(cfg.model)
    torch.nn.init.normal_(net.backbone.head.weight, std=0.3)
    ckpt_cfg = dataclasses.replace(cfg, inference=dataclasses.replace(cfg.inference, ensemble=2))
    enh = Enhancer(load_model(export_model(net, ckpt_cfg, tmp_path / "m.ts")))
    assert enh.ensemble == 2  # the model file carries its default
    rng = np.random.default_rng(0)
    cloud = np.column_stack(
        [rng.uniform(2, 28, 300), rng.uniform(-8, 8, 300), rng.uniform(-0.5, 1, 300)]
    )
    two = enh.enhance([cloud], [np.eye(4)])
    one = enh.enhance([cloud], [np.eye(4)], settings=enh.with_settings(ensemble=1))
    assert enh.ensemble == 2 and not np.array_equal(one.occupancy, two.occupancy)
    for bad in (0, 9, 1.5, True):
        with pytest.raises(InputError, match="ensemble"):
            enh.with_settings(ensemble=bad)


def test_export_embeds_the_ensemble_and_evaluate_compares_sizes(tmp_path):
    cfg = occupancy_config(str(tmp_path / "run"), iterations=20, log_every=10)
    result = fit(cfg, synthetic_pairs(4), progress=False)
    out = tmp_path / "m.ts"
    assert main(["export", str(result.last_checkpoint), str(out), "--ensemble", "2"]) == 0
    assert load_model(out).config.inference.ensemble == 2
    root = write_astyx(tmp_path / "astyx", frames=2)
    args = ["evaluate", "--dataset", str(root), "--model", str(out), "--no-classical"]
    assert main([*args, "--ensemble", "1", "2", "--out", str(tmp_path / "ev")]) == 0
    summary = (tmp_path / "ev" / "summary.md").read_text()
    assert " ens 1 |" in summary and " ens 2 |" in summary
