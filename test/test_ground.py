"""Ground removal (Patchwork++ + contact guard) on simulated scans whose truth is known."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from radar_diffusion_ros.config import Config, GroundConfig
from radar_diffusion_ros.core.ground import ground_mask, remove_ground
from radar_diffusion_ros.errors import ConfigError, InputError
from radar_diffusion_ros.lab import simulator as sim
from radar_diffusion_ros.lab.simulator import labels as L

CFG = GroundConfig()


def _scans(
    terrain: str, seed: int, lidar: sim.LidarConfig | None = None
) -> list[sim.SimulatedFrame]:
    # The HDL-64-like rig (no per-clip sensor draws) unless another LiDAR is given.
    cfg = sim.SimConfig(
        scene=sim.SceneConfig(terrain=terrain), lidar=lidar or sim.LidarConfig(), sensors=None
    )
    # Two clips (two scenes), two frames each.
    return list(sim.iter_frames(4, seed, clips=2, config=cfg))


@pytest.fixture(scope="module")
def flat() -> list[sim.SimulatedFrame]:
    return _scans("flat", 101)


@pytest.fixture(scope="module")
def hilly() -> list[sim.SimulatedFrame]:
    frames = _scans("hilly", 202)
    assert all(f.hilly for f in frames)
    return frames


def _rates(f: sim.SimulatedFrame, cfg: GroundConfig = CFG) -> tuple[float, float]:
    """(fraction of ground removed, fraction of object points removed).

    Ground counts within Patchwork++'s working range (min_range..max_range); curbs are
    neither (a 10-15 cm step).
    """
    keep = remove_ground(f.lidar, cfg)
    r = np.linalg.norm(f.lidar[:, :2], axis=1)
    in_range = (r >= cfg.min_range) & (r <= cfg.max_range)
    ground = f.ground_mask & in_range
    objects = f.object_mask
    scale = 1 if f.lidar_beams == 64 else 8  # a VLP-16 scan has ~1/5 of the points
    assert ground.sum() > 20_000 // scale and objects.sum() > 5_000 // scale
    return float(np.mean(~keep[ground])), float(np.mean(~keep[objects]))


@pytest.mark.parametrize("scene", ["flat", "hilly"])
def test_removes_ground_keeps_objects(scene: str, request) -> None:
    for f in request.getfixturevalue(scene):
        ground_removed, objects_removed = _rates(f)
        assert ground_removed >= 0.95, (scene, f.index, ground_removed)
        assert objects_removed <= 0.05, (scene, f.index, objects_removed)


def test_removes_ground_on_16_beam_scans() -> None:
    """VLP-16-like scans (the Astyx-like clips): Patchwork++ on 16 sparse rings."""
    from radar_diffusion_ros.lab.simulator.lidar import vlp16

    rates = [_rates(f) for t in ("flat", "hilly") for f in _scans(t, 303, vlp16())]
    assert min(g for g, _ in rates) >= 0.85  # measured 0.90-0.97 (64 beams: >= 0.95)
    assert max(o for _, o in rates) <= 0.1  # measured 2.6-5.6 % (64 beams: <= 5 %)


def _far_residual(f: sim.SimulatedFrame) -> float:
    """75th percentile of |far ground - plane fitted to the near ground| (m)."""
    g = f.lidar[f.lidar_label == L.GROUND]
    r = np.linalg.norm(g[:, :2], axis=1)
    near, far = r < 10, (r > 30) & (r < 70)
    A = np.column_stack([g[near, :2], np.ones(near.sum())])
    coef, *_ = np.linalg.lstsq(A, g[near, 2], rcond=None)
    resid = g[far, 2] - np.column_stack([g[far, :2], np.ones(far.sum())]) @ coef
    return float(np.percentile(np.abs(resid), 75))


def test_hilly_ground_is_really_sloped_in_the_sensor_frame(flat, hilly) -> None:
    """The sloped scene must not be one plane, or it would not test anything."""
    assert max(_far_residual(f) for f in hilly) > 0.3
    assert max(_far_residual(f) for f in flat) < 0.05


def test_contact_guard_gives_object_bases_back(flat) -> None:
    f = flat[0]
    off = dataclasses.replace(CFG, contact_guard=False)
    _, with_guard = _rates(f, CFG)
    _, without = _rates(f, off)
    assert with_guard < without
    # The bases of standing things are what the guard restores.
    base = f.object_mask & (f.lidar[:, 2] < -1.73 + 0.3)
    assert np.mean(remove_ground(f.lidar, CFG)[base]) > np.mean(remove_ground(f.lidar, off)[base])


def test_disabled_keeps_everything_and_empty_input(flat) -> None:
    f = flat[0]
    off = dataclasses.replace(CFG, enabled=False)
    assert remove_ground(f.lidar, off).all()
    assert remove_ground(np.zeros((0, 4), np.float32), CFG).shape == (0,)
    assert ground_mask(np.zeros((0, 4), np.float32), CFG).shape == (0,)


def test_xyz_only_input_and_non_finite_rows(flat) -> None:
    f = flat[1]
    xyz = f.lidar[:, :3].copy()
    keep3 = remove_ground(xyz, CFG)
    keep4 = remove_ground(f.lidar, CFG)
    assert np.mean(keep3 == keep4) > 0.99  # intensity barely matters
    xyz[:10] = np.nan
    keep = remove_ground(xyz, CFG)
    assert not keep[:10].any() and keep.shape == (len(xyz),)


def test_results_do_not_depend_on_earlier_calls(flat, hilly) -> None:
    first = remove_ground(flat[0].lidar, CFG)
    remove_ground(hilly[0].lidar, CFG)
    np.testing.assert_array_equal(remove_ground(flat[0].lidar, CFG), first)


def test_bad_input_and_config() -> None:
    with pytest.raises(InputError, match="N, >=3"):
        remove_ground(np.zeros((5, 2)), CFG)
    with pytest.raises(ConfigError, match="guard_band"):
        Config.from_dict({"ground": {"guard_band": [0.5, 0.1]}})


def test_sensor_height_matches_the_simulated_lidar() -> None:
    assert sim.SensorRig().lidar_xyz[2] == pytest.approx(GroundConfig().sensor_height)
