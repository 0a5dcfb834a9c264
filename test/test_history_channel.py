"""The ``history`` input channel: how many radar frames the BEV aggregates, per pair in
training and per call at inference, so one network can tell a snapshot from a full buffer."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_mount_channel import GROUND, mount_config, mounted_pairs

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.bev import extra_channels
from radar_diffusion_ros.errors import DatasetError, InputError
from radar_diffusion_ros.lab.training.pairs import BEVPairs
from radar_diffusion_ros.lab.training.train import PairBatcher, fit

CHANNELS = ("range", "mount", "history")


def history_pairs(n: int) -> BEVPairs:
    p = mounted_pairs(n)
    return BEVPairs(p.mu, p.x0, p.frame_ids, p.radar_height, 1 + np.arange(n) % 5)


def test_channel_is_the_frame_count_over_the_buffer():
    cfg = Config.from_dict({"bev": GROUND, "model": {"input_channels": list(CHANNELS)}})
    ex = extra_channels(cfg.model.input_channels, cfg.bev, radar_height=1.55, frames=2)
    assert ex.shape == (3, 256, 256)
    np.testing.assert_allclose(ex[2], 2 / 5)
    np.testing.assert_allclose(extra_channels(["history"], cfg.bev), 1.0)  # a full buffer
    for bad in (0, 6):
        with pytest.raises(InputError, match=r"radar frame count must be 1\.\.5"):
            extra_channels(["history"], cfg.bev, frames=bad)


def test_pairs_carry_their_frame_counts_and_batches_get_each_pairs_own():
    pairs = BEVPairs.concat([history_pairs(5), history_pairs(3)])
    assert pairs.frames.tolist() == [1, 2, 3, 4, 5, 1, 2, 3]
    assert BEVPairs(pairs.mu, pairs.x0, pairs.frame_ids).frames.tolist() == [1] * 8
    for bad in (np.ones(3), np.zeros(8)):
        with pytest.raises(DatasetError, match="frame counts"):
            BEVPairs(pairs.mu, pairs.x0, pairs.frame_ids, None, bad)
    cfg = mount_config("unused", CHANNELS)
    extra = extra_channels(cfg.model.input_channels, cfg.bev)
    batcher = PairBatcher(
        pairs, 16, 32, True, seed=0, extra=extra, mount_channel=1, history_channel=2,
        num_frames=5,
    )  # fmt: skip
    state = batcher.rng.bit_generator.state
    cond, _ = batcher()
    batcher.rng.bit_generator.state = state
    drawn = batcher.rng.integers(0, len(pairs), 16)
    assert cond.shape == (16, 4, 32, 32)
    for k, i in enumerate(drawn):
        torch.testing.assert_close(cond[k, 3], torch.full((32, 32), pairs.frames[i] / 5))
        torch.testing.assert_close(cond[k, 2], torch.full((32, 32), pairs.radar_height[i] / 2))


def test_a_history_model_trains_exports_and_follows_the_frame_count(tmp_path):
    from radar_diffusion_ros.lab.training.checkpoint import export_checkpoint
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    cfg = mount_config(str(tmp_path / "h"), CHANNELS, iterations=20, log_every=10)
    pairs = history_pairs(6)
    result = fit(cfg, pairs, progress=False)
    path, _ = export_checkpoint(result.last_checkpoint, tmp_path / "h.ts")
    enh = Enhancer.from_file(path)
    assert enh.config.model.input_channels == CHANNELS  # the file describes itself
    enh.occupancy_threshold = 0.01
    mu = pairs.mu[0]
    one = enh.predict(mu, frames=1)[1]
    full = enh.predict(mu, frames=5)[1]
    assert one is not None and full is not None and not np.allclose(one, full)
    np.testing.assert_array_equal(enh.predict(mu)[1], full)  # default: a full buffer
    np.testing.assert_array_equal(
        enh.enhance_bev(mu, frames=1), enh.compose(enh.predict(mu, frames=1)[0], one)
    )
    # enhance() tells the network how many of its clouds it aggregated (at most num_frames)
    rng = np.random.default_rng(0)
    clouds = [np.c_[rng.uniform(1, 7, (40, 1)), rng.uniform(-3, 3, (40, 2))] for _ in range(7)]
    poses = [np.eye(4)] * 7
    for n in (1, 3, 5, 7):
        res = enh.enhance(clouds[:n], poses[:n])
        want = enh.enhance_bev(res.radar_bev, frames=min(n, 5))
        np.testing.assert_array_equal(res.bev_float, want)
    with pytest.raises(InputError, match="frame count"):
        enh.enhance_bev(mu, frames=6)
