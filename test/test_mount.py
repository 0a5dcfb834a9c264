"""Mount-aware BEVs: a ground-referenced window sees the same slice of the world on any car."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros.config import BEVConfig, Config
from radar_diffusion_ros.core.bev import decode, rasterise
from radar_diffusion_ros.errors import ConfigError, InputError

GROUND = BEVConfig(z_reference="ground", z_range=(-0.3, 2.2), gamma=-0.3, radar_height=0.47)
SHIPPED = Path(__file__).resolve().parents[1] / "models" / "radar_diffusion_tiny.ts"


def world_scene(rng: np.random.Generator) -> np.ndarray:
    """Points of a scene in a frame on the ground (z = height above the road)."""
    x, y = rng.uniform(1, 29, 400), rng.uniform(-10, 10, 400)
    return np.column_stack([x, y, rng.uniform(-0.5, 3.0, 400)])


def test_same_world_same_bev_at_any_mount_height():
    scene = world_scene(np.random.default_rng(0))
    bevs = []
    for h in (0.47, 1.55, 2.3):
        in_radar = scene - [0.0, 0.0, h]  # the radar h m above the road
        bevs.append(rasterise(in_radar, GROUND.in_radar_frame(h)))
    np.testing.assert_array_equal(bevs[0], bevs[1])
    np.testing.assert_array_equal(bevs[0], bevs[2])
    assert (bevs[0] > 0).sum() > 100
    # a radar-frame window does not: the higher radar sees another slice
    sensor = BEVConfig()
    assert not np.array_equal(
        rasterise(scene - [0, 0, 0.47], sensor), rasterise(scene - [0, 0, 1.55], sensor)
    )


def test_mount_is_the_given_height_else_the_default():
    assert GROUND.mount() == 0.47
    assert GROUND.mount(1.55) == 1.55
    assert GROUND.mount(0.0) == 0.0  # a radar on the ground is a height, not "unknown"
    assert GROUND.in_radar_frame().z_range == GROUND.in_radar_frame(0.47).z_range


def test_decode_returns_radar_frame_points():
    h = 1.55
    bev = GROUND.in_radar_frame(h)
    pts = np.array([[10.0, 2.0, 1.0 - h], [20.0, -3.0, 0.2 - h]])  # 1.0 and 0.2 m above ground
    out = decode(rasterise(pts, bev), bev)
    np.testing.assert_allclose(np.sort(out[:, 2]), np.sort(pts[:, 2]), atol=0.01)
    assert bev.z_reference == "sensor" and bev.gamma == pytest.approx(-0.3 - h)
    assert GROUND.in_radar_frame() == GROUND.in_radar_frame(0.47)


def test_ground_window_is_never_used_without_its_mount():
    pts = np.zeros((1, 3))
    with pytest.raises(InputError, match="in_radar_frame"):
        rasterise(pts, GROUND)
    with pytest.raises(InputError, match="in_radar_frame"):
        decode(np.zeros((GROUND.height, GROUND.width), np.uint8), GROUND)
    with pytest.raises(ConfigError, match="radar height"):
        GROUND.in_radar_frame(float("nan"))
    with pytest.raises(ConfigError, match="only used with z_reference"):
        Config.from_dict({"bev": {"radar_height": 1.0}})
    assert BEVConfig().in_radar_frame(1.55) == BEVConfig()  # sensor windows ignore the mount


def test_config_round_trip_records_the_convention():
    cfg = Config.from_dict({"bev": {"z_reference": "ground", "z_range": [-0.3, 2.2],
                                    "gamma": -0.3, "radar_height": 0.5}})  # fmt: skip
    again = Config.from_json(cfg.to_json())
    assert again.bev.z_reference == "ground" and again.bev.radar_height == 0.5
    # a config written before mount-aware BEVs (no such keys) loads as radar-frame
    old = cfg.to_dict()
    del old["bev"]["z_reference"], old["bev"]["radar_height"]
    old["bev"].update(z_range=[-0.8, 1.7], gamma=-0.8)
    assert Config.from_dict(old).bev.z_reference == "sensor"


@pytest.mark.skipif(not SHIPPED.is_file(), reason="shipped model absent")
def test_models_exported_before_keep_behaving_as_before():
    """The radar-frame model ignores any radar height: the same points for every mount."""
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    enh = Enhancer.from_file(SHIPPED)
    assert enh.config.bev.z_reference == "sensor"
    rng = np.random.default_rng(1)
    cloud = np.column_stack(
        [rng.uniform(2, 28, 200), rng.uniform(-8, 8, 200), rng.uniform(-0.5, 1, 200)]
    )
    a = enh.enhance([cloud], [np.eye(4)]).points
    b = enh.enhance([cloud], [np.eye(4)], radar_height=1.55).points
    np.testing.assert_array_equal(a, b)


def test_enhancer_shifts_a_ground_model_with_the_mount(tmp_path):
    """A ground-referenced model gets the same BEV for the same world at two mounts, and its
    points come back in each radar frame."""
    import torch
    from _synthetic import TINY_NET

    from radar_diffusion_ros.core.networks import build_network
    from radar_diffusion_ros.runtime.enhancer import Enhancer
    from radar_diffusion_ros.runtime.export import export_model, load_model

    bev = {"z_reference": "ground", "z_range": [-0.3, 2.2], "gamma": -0.3, "radar_height": 0.47}
    inference = {"steps": 1, "threshold": 1.0}
    cfg = Config.from_dict({"bev": bev, "model": TINY_NET, "inference": inference})
    net = build_network(cfg.model)
    torch.manual_seed(0)
    torch.nn.init.normal_(net.backbone.head.weight, std=0.5)  # an untrained net outputs 0
    torch.nn.init.constant_(net.backbone.head.bias, 0.3)
    path = export_model(net, cfg, tmp_path / "g.ts")
    enh = Enhancer(load_model(path))
    scene = world_scene(np.random.default_rng(2))
    lo = enh.enhance([scene - [0, 0, 0.47]], [np.eye(4)], radar_height=0.47)
    hi = enh.enhance([scene - [0, 0, 1.55]], [np.eye(4)], radar_height=1.55)
    np.testing.assert_array_equal(lo.radar_bev, hi.radar_bev)
    np.testing.assert_array_equal(lo.bev, hi.bev)
    assert len(lo.points) == len(hi.points) > 0
    np.testing.assert_allclose(hi.points[:, 2], lo.points[:, 2] - (1.55 - 0.47), atol=1e-5)
    default = enh.enhance([scene - [0, 0, 0.47]], [np.eye(4)])  # the model's own mount
    np.testing.assert_array_equal(default.points, lo.points)
    with pytest.raises(InputError, match="radar height"):
        enh.enhance([scene], [np.eye(4)], radar_height=-1.0)
