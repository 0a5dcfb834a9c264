"""The ``mount`` input channel: the radar's height above the ground, per pair in training and
per frame at inference, so one network can tell a 0.5 m radar from a 1.6 m one."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
import torch
from _synthetic import small_config, synthetic_pairs

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.bev import MOUNT_SCALE, extra_channels
from radar_diffusion_ros.core.networks import build_network
from radar_diffusion_ros.errors import ConfigError, DatasetError, InputError
from radar_diffusion_ros.lab.training.checkpoint import load_checkpoint_network
from radar_diffusion_ros.lab.training.pairs import BEVPairs
from radar_diffusion_ros.lab.training.train import PairBatcher, TrainingError, fit

GROUND = {"z_reference": "ground", "z_range": [-0.3, 2.2], "gamma": -0.3, "radar_height": 0.47}


def mount_config(out_dir: str, channels: tuple[str, ...], **train) -> Config:
    cfg = small_config(out_dir, **train)
    bev = dataclasses.replace(cfg.bev, **{**GROUND, "z_range": (-0.3, 2.2)})
    model = dataclasses.replace(
        cfg.model, occupancy_head=True, prediction="x0", input_channels=channels
    )
    inference = dataclasses.replace(cfg.inference, steps=1, threshold=1.0)
    return cfg.replace(bev=bev, model=model, inference=inference)


def mounted_pairs(n: int) -> BEVPairs:
    p = synthetic_pairs(n)
    heights = np.where(np.arange(n) % 2 == 0, 0.47, 1.55)
    return BEVPairs(p.mu, p.x0, p.frame_ids, heights)


def test_channel_is_the_mount_over_its_scale_and_needs_a_ground_window():
    cfg = Config.from_dict({"bev": GROUND, "model": {"input_channels": ["range", "mount"]}})
    ex = extra_channels(cfg.model.input_channels, cfg.bev, radar_height=1.55)
    assert ex.shape == (2, 256, 256)
    np.testing.assert_allclose(ex[1], 1.55 / MOUNT_SCALE)
    default = extra_channels(["mount"], cfg.bev)  # no mount given: the model's own
    np.testing.assert_allclose(default, 0.47 / MOUNT_SCALE)
    with pytest.raises(InputError, match="radar height"):
        extra_channels(["mount"], cfg.bev, radar_height=float("nan"))
    with pytest.raises(ConfigError, match="z_reference 'ground'"):
        Config.from_dict({"model": {"input_channels": ["mount"]}})
    with pytest.raises(ConfigError, match="input_channels"):
        Config.from_dict({"bev": GROUND, "model": {"input_channels": ["mounts"]}})


def test_pairs_carry_their_mounts_and_batches_get_each_pairs_own():
    pairs = BEVPairs.concat([mounted_pairs(4), mounted_pairs(2)])
    np.testing.assert_allclose(pairs.radar_height, [0.47, 1.55] * 3)
    with pytest.raises(DatasetError, match="mounts"):
        BEVPairs(pairs.mu, pairs.x0, pairs.frame_ids, np.zeros(2))
    cfg = mount_config("unused", ("range", "mount"))
    extra = extra_channels(cfg.model.input_channels, cfg.bev)
    batcher = PairBatcher(pairs, 16, 32, True, seed=0, extra=extra, mount_channel=1)
    state = batcher.rng.bit_generator.state
    cond, _ = batcher()
    batcher.rng.bit_generator.state = state
    drawn = batcher.rng.integers(0, len(pairs), 16)  # the batcher's first draw: the pair ids
    assert cond.shape == (16, 3, 32, 32)
    for k, i in enumerate(drawn):
        want = pairs.radar_height[i] / MOUNT_SCALE
        torch.testing.assert_close(cond[k, 2], torch.full((32, 32), float(want)))
    # the range channel is untouched by the mount
    assert not torch.allclose(cond[:, 1].std(dim=(1, 2)), torch.zeros(16))


def test_a_mount_model_trains_exports_and_follows_the_mount(tmp_path):
    from radar_diffusion_ros.lab.training.checkpoint import export_checkpoint
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    cfg = mount_config(str(tmp_path / "m"), ("range", "mount"), iterations=20, log_every=10)
    pairs = mounted_pairs(6)
    result = fit(cfg, pairs, progress=False)
    assert build_network(cfg.model).backbone.stem.in_channels == 4  # x_t - mu, mu, range, mount
    path, _ = export_checkpoint(result.last_checkpoint, tmp_path / "m.ts")
    enh = Enhancer.from_file(path)
    enh.occupancy_threshold = 0.01  # an untrained head: keep some pixels
    mu = pairs.mu[0]
    lo = enh.predict(mu, radar_height=0.47)[1]
    hi = enh.predict(mu, radar_height=1.55)[1]
    assert lo is not None and hi is not None and not np.allclose(lo, hi)
    np.testing.assert_array_equal(enh.predict(mu)[1], lo)  # default: the model's mount
    np.testing.assert_array_equal(enh.enhance_bev(mu, radar_height=1.55), enh.compose(
        enh.predict(mu, radar_height=1.55)[0], hi))  # fmt: skip


def test_init_from_a_model_without_the_channel_starts_where_it_was(tmp_path):
    """Fine-tuning a (range) model into a (range, mount) one: the new input weights start at
    zero, so before the first step the network computes what it computed, at any mount."""
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

    from radar_diffusion_ros.lab.training.train import _init_from

    pairs = mounted_pairs(4)
    base = fit(mount_config(str(tmp_path / "a"), ("range",), iterations=5), pairs, progress=False)
    state = torch.load(base.last_checkpoint, weights_only=False)
    old = build_network(mount_config("u", ("range",)).model)
    old.load_state_dict({k[7:]: v for k, v in state["ema"].items() if k.startswith("module.")})
    cfg = mount_config(str(tmp_path / "b"), ("range", "mount"), iterations=1)
    new = build_network(cfg.model)
    ema = AveragedModel(new, multi_avg_fn=get_ema_multi_avg_fn(0.99), use_buffers=True)
    _init_from(new, ema, cfg, base.last_checkpoint, "cpu")
    g = torch.Generator().manual_seed(0)
    x, mu = torch.rand(2, 1, 32, 32, generator=g), torch.rand(2, 2, 32, 32, generator=g)
    t = torch.tensor([3, 40])
    want = old(x, mu, t)
    for h in (0.3, 1.6):
        mount = torch.full((2, 1, 32, 32), h / MOUNT_SCALE)
        torch.testing.assert_close(new(x, torch.cat([mu, mount], 1), t), want)
        torch.testing.assert_close(ema.module(x, torch.cat([mu, mount], 1), t), want)
    assert fit(cfg.replace(train=dataclasses.replace(cfg.train, init_from=str(
        base.last_checkpoint))), pairs, progress=False).step == 1  # fmt: skip
    # the other way round (dropping a channel) is another network
    back = mount_config(str(tmp_path / "c"), (), init_from=str(base.last_checkpoint))
    with pytest.raises(TrainingError, match="another model section"):
        fit(back, pairs, progress=False)


def test_added_channel_lr_scale_moves_only_the_new_input_weights_faster(tmp_path):
    """train.added_channel_lr_scale: the stem's columns for channels init_from lacked take
    steps that many times larger (Lion's first step moves each weight by exactly lr), every
    other weight keeps lr, across a resume; without added channels the setting is refused."""
    from radar_diffusion_ros.errors import ConfigError

    pairs = mounted_pairs(4)
    base = fit(mount_config(str(tmp_path / "a"), ("range",), iterations=5), pairs, progress=False)
    init = str(base.last_checkpoint)
    start = torch.load(init, weights_only=False)["ema"]
    start = {k[7:]: v for k, v in start.items() if k.startswith("module.")}
    out = str(tmp_path / "b")
    cfg = mount_config(out, ("range", "mount"), iterations=2, init_from=init)
    cfg = cfg.replace(train=dataclasses.replace(cfg.train, added_channel_lr_scale=10.0))
    state = torch.load(fit(cfg, pairs, progress=False, stop_after=1).last_checkpoint,
                       weights_only=False)  # fmt: skip
    assert state["added_columns"] == {"backbone.stem.weight": 3}
    stem = state["net"]["backbone.stem.weight"]
    moved = stem[:, 3:].abs()  # started at zero
    assert moved.max() == pytest.approx(1e-2, rel=1e-4)
    old = (stem[:, :3] - start["backbone.stem.weight"]).abs()
    assert old.max() <= 1.0001e-3
    for k, v in state["net"].items():
        if k != "backbone.stem.weight":
            assert (v - start[k]).abs().max() <= 1.0001e-3, k
    again = torch.load(fit(cfg, pairs, resume=True, progress=False).last_checkpoint,
                       weights_only=False)  # fmt: skip
    assert again["step"] == 2
    assert (again["net"]["backbone.stem.weight"][:, 3:] - stem[:, 3:]).abs().max() > 2e-3
    same = mount_config(str(tmp_path / "c"), ("range",), iterations=1, init_from=init)
    same = same.replace(train=dataclasses.replace(same.train, added_channel_lr_scale=10.0))
    with pytest.raises(TrainingError, match="added_channel_lr_scale"):
        fit(same, pairs, progress=False)
    with pytest.raises(ConfigError, match=r"needs train\.init_from"):
        mount_config(out, ("range", "mount"), added_channel_lr_scale=10.0)


def test_occupancy_threshold_per_mount(tmp_path):
    """inference.occupancy_threshold_by_mount: interpolated between mounts, held beyond; the
    Enhancer decodes each frame at its mount's threshold unless a call gives its own."""
    from radar_diffusion_ros.cli import main
    from radar_diffusion_ros.config import InferenceConfig
    from radar_diffusion_ros.runtime.enhancer import Enhancer
    from radar_diffusion_ros.runtime.export import load_model

    inf = InferenceConfig(occupancy_threshold_by_mount=((0.5, 0.1), (1.5, 0.03)))
    assert inf.occupancy_threshold_at(0.3) == pytest.approx(0.1)
    assert inf.occupancy_threshold_at(1.0) == pytest.approx(0.065)
    assert inf.occupancy_threshold_at(2.0) == pytest.approx(0.03)
    assert InferenceConfig().occupancy_threshold_at(1.0) == 0.5  # no table: the one threshold
    for bad in ([[1.5, 0.1], [0.5, 0.03]], [[0.5, 1.2]], [[0.5]], [[-1, 0.1]]):
        with pytest.raises(ConfigError, match="occupancy_threshold_by_mount"):
            Config.from_dict({"inference": {"occupancy_threshold_by_mount": bad}})

    cfg = mount_config(str(tmp_path / "m"), ("range", "mount"), iterations=2)
    ckpt = fit(cfg, mounted_pairs(4), progress=False).last_checkpoint
    out = tmp_path / "m.ts"
    argv = ["export", str(ckpt), str(out), "--occupancy-threshold-by-mount", "1.55:0.3", "0.47:0.6"]
    assert main(argv) == 0
    assert load_model(out).config.inference.occupancy_threshold_by_mount == (
        (0.47, 0.6),
        (1.55, 0.3),
    )
    assert main([*argv[:4], "0.47-0.6"]) == 2  # one clear error
    enh = Enhancer.from_file(out)
    assert enh.occupancy_threshold is None  # the model's, per mount
    assert enh.occupancy_threshold_for(0.47) == pytest.approx(0.6)
    assert enh.occupancy_threshold_for(1.55) == pytest.approx(0.3)
    assert enh.occupancy_threshold_for() == pytest.approx(0.6)  # the model's mount: 0.47
    fixed = enh.with_settings(occupancy_threshold=0.2)
    assert enh.occupancy_threshold_for(1.55, fixed) == 0.2
    mu = mounted_pairs(1).mu[0]
    height, occ = enh.predict(mu, radar_height=1.55)
    np.testing.assert_array_equal(
        enh.enhance_bev(mu, radar_height=1.55), enh.compose(height, occ, 0.3)
    )


def test_occupancy_threshold_per_mount_and_history(tmp_path):
    """[height, one frame, full buffer] rows: linear in the frame count between the two, per
    mount as before; the Enhancer and evaluate decode each frame at its own history."""
    from radar_diffusion_ros.cli import main
    from radar_diffusion_ros.config import InferenceConfig
    from radar_diffusion_ros.runtime.enhancer import Enhancer
    from radar_diffusion_ros.runtime.export import load_model

    inf = InferenceConfig(occupancy_threshold_by_mount=((0.5, 0.1, 0.3), (1.5, 0.03, 0.03)))
    assert inf.occupancy_threshold_at(0.5, 1, 5) == pytest.approx(0.1)
    assert inf.occupancy_threshold_at(0.5, 3, 5) == pytest.approx(0.2)
    assert inf.occupancy_threshold_at(0.5, 5, 5) == pytest.approx(0.3)
    assert inf.occupancy_threshold_at(0.5, 9, 5) == pytest.approx(0.3)  # held at a full buffer
    assert inf.occupancy_threshold_at(0.5) == pytest.approx(0.3)  # None: a full buffer
    assert inf.occupancy_threshold_at(1.0, 1, 5) == pytest.approx(0.065)
    assert inf.occupancy_threshold_at(1.0, 5, 5) == pytest.approx(0.165)
    assert inf.occupancy_threshold_at(2.0, 3, 5) == pytest.approx(0.03)
    # one threshold per frame count (1 + num_frames entries): exact there, linear between
    per_count = InferenceConfig(occupancy_threshold_by_mount=((0.5, 0.1, 0.3, 0.35, 0.3, 0.2),))
    got = [per_count.occupancy_threshold_at(0.5, k, 5) for k in range(1, 6)]
    assert got == pytest.approx([0.1, 0.3, 0.35, 0.3, 0.2])
    odd = InferenceConfig(occupancy_threshold_by_mount=((0.5, 0.1, 0.2, 0.4),))  # at 1, 3, 5
    assert odd.occupancy_threshold_at(0.5, 2, 5) == pytest.approx(0.15)
    assert odd.occupancy_threshold_at(0.5, 4, 5) == pytest.approx(0.3)
    six = [[0.5, 0.1, 0.2, 0.3, 0.3, 0.3, 0.3]]  # six thresholds for five frame counts
    for bad in ([[0.5, 0.1, 0.3], [1.5, 0.03]], [[0.5, 0.1, 1.0]], six):
        with pytest.raises(ConfigError, match="occupancy_threshold_by_mount"):
            Config.from_dict({"inference": {"occupancy_threshold_by_mount": bad}})

    cfg = mount_config(str(tmp_path / "m"), ("range", "mount"), iterations=2)
    ckpt = fit(cfg, mounted_pairs(4), progress=False).last_checkpoint
    out = tmp_path / "m.ts"
    rows = ["1.55:0.3:0.3", "0.47:0.2:0.6"]
    assert main(["export", str(ckpt), str(out), "--occupancy-threshold-by-mount", *rows]) == 0
    assert load_model(out).config.inference.occupancy_threshold_by_mount == (
        (0.47, 0.2, 0.6),
        (1.55, 0.3, 0.3),
    )
    bad = ["export", str(ckpt), str(tmp_path / "x.ts"), "--occupancy-threshold-by-mount"]
    assert main([*bad, "0.47:0.2:0.6", "1.55:0.3"]) == 2  # mixed forms: one clear error
    assert main([*bad, "0.47:0.2:0.6:0.7:0.7:0.7:0.7"]) == 2  # more than num_frames
    assert not (tmp_path / "x.ts").exists()
    enh = Enhancer.from_file(out)
    n = enh.num_frames
    assert enh.occupancy_threshold_for(0.47, frames=1) == pytest.approx(0.2)
    assert enh.occupancy_threshold_for(0.47, frames=n) == pytest.approx(0.6)
    assert enh.occupancy_threshold_for(0.47) == pytest.approx(0.6)
    # enhance() decodes at the history it was given (num_frames 5: 1, 3, 5, and 7 -> 5)
    assert n == 5
    seen = []
    compose = enh.compose
    enh.compose = lambda h, o, thr=None, *rest: seen.append(thr) or compose(h, o, thr, *rest)
    rng = np.random.default_rng(0)
    clouds = [rng.uniform([1, -3, 0], [7, 3, 1], (50, 3)).astype(np.float32) for _ in range(7)]
    for k in (1, 3, 5, 7):
        enh.enhance(clouds[:k], [np.eye(4)] * k, radar_height=0.47)
    assert seen == pytest.approx([0.2, 0.4, 0.6, 0.6])


def test_init_from_drops_the_attention_of_a_larger_network(tmp_path):
    """A network without attention starts from one with it: every other weight is kept."""
    cfg = mount_config(str(tmp_path / "a"), ("range",), iterations=3)
    cfg = cfg.replace(model=dataclasses.replace(cfg.model, attention=True))
    base = fit(cfg, mounted_pairs(4), progress=False)
    small = mount_config(str(tmp_path / "b"), ("range", "mount"), iterations=1)
    small = small.replace(
        model=dataclasses.replace(small.model, attention=False),
        train=dataclasses.replace(small.train, init_from=str(base.last_checkpoint)),
    )
    state = fit(small, mounted_pairs(4), progress=False)
    teacher = torch.load(base.last_checkpoint, weights_only=False)["ema"]
    student = torch.load(state.last_checkpoint, weights_only=False)["net"]
    assert any("qkv" in k for k in teacher) and not any("qkv" in k for k in student)
    for k, v in student.items():  # one Lion step (lr 1e-3) from the teacher's EMA weights
        old = teacher[f"module.{k}"]
        if old.shape == v.shape:
            assert torch.allclose(v, old, atol=1.1e-3), k


def test_occupancy_target_tolerance_per_mount(tmp_path):
    """loss.occupancy_dilation_by_mount: each pair's target is dilated by the table's value at
    its mount (the one per-mount rule: linear between rows, here rounded to whole pixels;
    exact LiDAR pixels for the low rig, 3 x 3 for the high one), and a run with
    it trains on those targets, cropped and mirrored with the pairs."""
    from radar_diffusion_ros.config import LossConfig
    from radar_diffusion_ros.lab.training.objectives import dilated_occupancy
    from radar_diffusion_ros.lab.training.train import PairBatcher

    loss = LossConfig(occupancy_dilation=2, occupancy_dilation_by_mount=((0.47, 0), (1.55, 1)))
    np.testing.assert_array_equal(loss.dilation_at(np.array([0.3, 0.9, 1.1, 2.0])), [0, 0, 1, 1])
    np.testing.assert_array_equal(LossConfig(occupancy_dilation=2).dilation_at([1.55]), [2])
    for bad in ([[0.47]], [[0.47, -1]], [[0.47, 0.5]], [[-0.1, 1]]):
        with pytest.raises(ConfigError, match="occupancy_dilation_by_mount"):
            Config.from_dict({"loss": {"occupancy_dilation_by_mount": bad}})

    pairs = mounted_pairs(4)  # mounts 0.47, 1.55, 0.47, 1.55
    target = dilated_occupancy(pairs.x0, loss.dilation_at(pairs.radar_height))
    lidar = pairs.x0 > 0
    np.testing.assert_array_equal(target[0], lidar[0])  # low rig: the LiDAR pixels
    grown = cv2.dilate(lidar[1].astype(np.uint8), np.ones((3, 3), np.uint8))
    np.testing.assert_array_equal(target[1], grown)  # high rig: within one pixel
    assert target[1].sum() > lidar[1].sum()
    mu, x0, got = PairBatcher(pairs, 4, 32, True, seed=3, target=target)()
    assert got.shape == mu.shape and torch.equal(
        got >= (x0 > 0).float(), torch.ones_like(got, dtype=bool)
    )

    cfg = mount_config(str(tmp_path / "m"), ("range", "mount"), iterations=20, log_every=10)
    cfg = cfg.replace(
        loss=dataclasses.replace(cfg.loss, occupancy_dilation_by_mount=((0.47, 0), (1.55, 1)))
    )
    result = fit(cfg, pairs, progress=False)
    assert result.step == 20
    _, saved, _ = load_checkpoint_network(result.last_checkpoint)
    assert saved.loss.occupancy_dilation_by_mount == ((0.47, 0), (1.55, 1))  # self-describing


def test_far_range_threshold_and_radar_floor(tmp_path):
    """inference.occupancy_far_*: the threshold rises with range by the mount's factor (a
    setting's own threshold too), kept radar pixels need keep_radar_far_min * t; exported
    by flags, decoded alike by the Enhancer, numpy and torch."""
    from radar_diffusion_ros.cli import main
    from radar_diffusion_ros.config import BEVConfig, InferenceConfig
    from radar_diffusion_ros.core.bev import _pixel_centres, far_ramp
    from radar_diffusion_ros.core.generate import compose_bev, operating_point
    from radar_diffusion_ros.runtime.enhancer import Enhancer
    from radar_diffusion_ros.runtime.export import load_model

    bev = BEVConfig(x_range=(0.0, 7.5), y_range=(-3.75, 3.75))
    ramp = far_ramp(bev, 3.0, 6.0)
    r = np.hypot(*_pixel_centres(bev))
    assert (ramp[r <= 3.0] == 0).all() and (ramp[r >= 6.0] == 1).all()
    mid = (r > 3.2) & (r < 5.8)
    np.testing.assert_allclose(ramp[mid], (r[mid] - 3.0) / 3.0, rtol=1e-5)
    inf = InferenceConfig(occupancy_far_factor_by_mount=((0.5, 1.0), (1.5, 3.0)))
    assert [inf.far_factor_at(h) for h in (0.2, 1.0, 2.0)] == pytest.approx([1.0, 2.0, 3.0])
    assert operating_point(InferenceConfig(), bev, 0.3, 1.55) == (0.3, 0.0)  # no ramp: as is
    for bad in (
        {"occupancy_far_factor_by_mount": [[1.5, 0.5]]},  # a factor below 1
        {"occupancy_far_factor_by_mount": [[1.5, 2.0], [0.5, 2.0]]},  # not ascending
        {"occupancy_far_range": [20.0, 10.0]},
        {"keep_radar_far_min": 0.2},  # without keep_radar
    ):
        with pytest.raises(ConfigError, match="far"):
            Config.from_dict({"inference": bad})
    with pytest.raises(ConfigError, match="far_factor_by_mount needs an occupancy"):
        Config.from_dict({"inference": {"occupancy_far_factor_by_mount": [[1.5, 2.0]]}})

    cfg = mount_config(str(tmp_path / "m"), ("range", "mount"), iterations=2)
    ckpt = fit(cfg, mounted_pairs(4), progress=False).last_checkpoint
    out = tmp_path / "m.ts"
    far = ["--occupancy-far-factor-by-mount", "1.55:3", "0.47:1", "--occupancy-far-range", "3", "6"]
    argv = ["export", str(ckpt), str(out), *far, "--keep-radar", "on", "--keep-radar-far-min"]
    assert main([*argv, "0.5"]) == 0
    inf = load_model(out).config.inference
    assert inf.occupancy_far_factor_by_mount == ((0.47, 1.0), (1.55, 3.0))
    assert (inf.occupancy_far_range, inf.keep_radar_far_min) == ((3.0, 6.0), 0.5)
    bad = tmp_path / "x.ts"
    assert main(["export", str(ckpt), str(bad), "--occupancy-far-factor-by-mount", "1.55"]) == 2
    assert main([*argv[:2], str(bad), *argv[3:], "1.5"]) == 2 and not bad.exists()
    # --inference-from: new weights at another file's whole operating point; flags override
    again = tmp_path / "again.ts"
    assert main(["export", str(ckpt), str(again), "--inference-from", str(out),
                 "--keep-radar-far-min", "0.25"]) == 0  # fmt: skip
    copied = load_model(again).config.inference
    assert copied == dataclasses.replace(inf, keep_radar_far_min=0.25)
    assert main(["export", str(ckpt), str(bad), "--inference-from", str(tmp_path / "no.ts")]) == 2
    assert not bad.exists()

    enh = Enhancer.from_file(out)
    mu = mounted_pairs(1).mu[0]
    height, occ = enh.predict(mu, radar_height=1.55)
    p = float(np.median(occ[r >= 6.0]))  # half the far pixels pass a flat cut
    fixed = enh.with_settings(occupancy_threshold=p)
    radar = mu.astype(np.float32) / 255.0
    flat = compose_bev(height, occ, p, radar)
    for mount, factor in ((0.47, 1.0), (1.55, 3.0)):
        height, occ = enh.predict(mu, radar_height=mount)
        want = compose_bev(height, occ, p * (1 + (factor - 1) * ramp), radar, 0.5 * ramp)
        got = enh.enhance_bev(mu, fixed, radar_height=mount)
        np.testing.assert_allclose(got, want, atol=1e-6)
        t = compose_bev(*map(torch.from_numpy, (height, occ)), p * (1 + (factor - 1) * ramp),
                        torch.from_numpy(radar), torch.from_numpy(0.5 * ramp))  # fmt: skip
        np.testing.assert_allclose(t.numpy(), want, atol=1e-6)
    assert (got[r >= 6.0] > 0).sum() < (flat[r >= 6.0] > 0).sum()  # the far field thinned
    near = r <= 3.0
    np.testing.assert_array_equal(got[near], compose_bev(height, occ, p, radar)[near])

    # evaluate's sweep decodes one sampling at other far factors / floors / ramps; at the
    # model's own values it is the model's own cloud
    from radar_diffusion_ros.lab.evaluation import Sample, model_methods

    methods = model_methods(enh, "m", None, None, None, [1, 3], [0.5], [(3.0, 6.0)])
    assert [k[k.index("far") :] for k in methods] == [
        "far 1 floor 0.5 ramp 3-6 m",
        "far 3 floor 0.5 ramp 3-6 m",
    ]
    enh.occupancy_threshold = p  # the untrained net's own 0.5 would publish radar alone
    cloud = np.stack([np.linspace(1, 7, 200), np.linspace(-3, 3, 200), np.zeros(200)], 1)
    sample = Sample("0", [cloud], [np.eye(4)], 1.55, enh.bev_geometry(1.55), cloud)
    own = enh.enhance([cloud], [np.eye(4)], 1.55).points
    flat, ramped = (methods[k](sample)[0] for k in methods)
    np.testing.assert_array_equal(ramped[:, :4], own)
    assert len(flat) > len(ramped) > 0
    for bad in ({"far_factors": [0.5]}, {"radar_floors": [1.5]}, {"far_ranges": [(9.0, 3.0)]}):
        with pytest.raises(ConfigError, match="far"):
            model_methods(enh, "m", **bad)
