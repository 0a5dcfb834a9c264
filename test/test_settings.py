"""Sampling settings pass per call or are swapped whole: no shared state is edited."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from _synthetic import TINY_NET

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.networks import build_network
from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.runtime.enhancer import Enhancer, SamplingSettings
from radar_diffusion_ros.runtime.export import export_model, load_model


@pytest.fixture(scope="module")
def enh(tmp_path_factory) -> Enhancer:
    cfg = Config.from_dict({"model": TINY_NET, "inference": {"steps": 2, "threshold": 5.0}})
    net = build_network(cfg.model)
    torch.manual_seed(0)
    torch.nn.init.normal_(net.backbone.head.weight, std=0.3)
    path = export_model(net, cfg, tmp_path_factory.mktemp("settings") / "m.ts")
    return Enhancer(load_model(path))


def cloud() -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.column_stack(
        [rng.uniform(2, 28, 300), rng.uniform(-8, 8, 300), rng.uniform(-0.5, 1, 300)]
    )


def test_per_call_settings_leave_the_shared_ones_alone(enh):
    base = enh.settings
    a = enh.enhance([cloud()], [np.eye(4)]).points
    other = enh.with_settings(seed=7, steps=1)
    b = enh.enhance([cloud()], [np.eye(4)], settings=other).points
    assert enh.settings is base and enh.steps == 2 and enh.seed == 0
    assert not np.array_equal(a, b)
    np.testing.assert_array_equal(enh.enhance([cloud()], [np.eye(4)]).points, a)
    # the same settings given per call or swapped in give the same cloud
    enh.settings = other
    try:
        np.testing.assert_array_equal(enh.enhance([cloud()], [np.eye(4)]).points, b)
    finally:
        enh.settings = base
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.steps = 3  # type: ignore[misc]


def test_settings_are_checked_against_the_model(enh):
    for bad in ({"steps": 0}, {"steps": 101}, {"steps": 1.5}, {"threshold": 0},
                {"occupancy_threshold": 1.0}):  # fmt: skip
        with pytest.raises(InputError):
            enh.with_settings(**bad)
    with pytest.raises(InputError):
        enh.settings = SamplingSettings(steps=500)
    enh.threshold = 9.0  # the single-field setters swap a new object in
    assert enh.settings.threshold == 9.0
    enh.threshold = 5.0
