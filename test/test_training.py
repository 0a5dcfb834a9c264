from __future__ import annotations

import csv
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from _synthetic import small_config, synthetic_pairs

from radar_diffusion_ros.lab.training.train import PairBatcher, TrainingError, fit


def _losses(log: Path) -> list[float]:
    with open(log) as f:
        return [float(r["loss"]) for r in csv.DictReader(f)]


def test_loss_falls_on_a_tiny_overfit_set(tmp_path):
    cfg = small_config(str(tmp_path / "run"), iterations=150, log_every=25, ckpt_every=150)
    result = fit(cfg, synthetic_pairs(8), progress=False)
    losses = _losses(result.log_path)
    assert len(losses) == 6
    assert losses[-1] < 0.7 * losses[0], losses
    assert (tmp_path / "run" / "loss.png").is_file()


def test_resume_continues_and_rejects_other_maths(tmp_path):
    out = str(tmp_path / "run")
    pairs = synthetic_pairs(8)
    first = fit(small_config(out, iterations=40), pairs, progress=False, stop_after=20)
    assert first.step == 20
    with pytest.raises(TrainingError, match="--resume"):
        fit(small_config(out, iterations=40), pairs, progress=False)
    second = fit(small_config(out, iterations=40), pairs, resume=True, progress=False)
    assert second.step == 40
    assert torch.load(second.last_checkpoint, weights_only=False)["step"] == 40
    other = small_config(out, iterations=60)
    other = dataclasses.replace(other, loss=dataclasses.replace(other.loss, w=5.0))
    with pytest.raises(TrainingError, match="different config"):
        fit(other, pairs, resume=True, progress=False)


def test_init_from_fine_tunes_from_ema_weights_and_checks_the_network(tmp_path):
    pairs = synthetic_pairs(8)
    base = fit(small_config(str(tmp_path / "a"), iterations=10), pairs, progress=False)
    ema = torch.load(base.last_checkpoint, weights_only=False)["ema"]
    ft = small_config(str(tmp_path / "b"), iterations=1, init_from=str(base.last_checkpoint))
    ft = dataclasses.replace(ft, loss=dataclasses.replace(ft.loss, w=0.2))
    state = torch.load(fit(ft, pairs, progress=False).last_checkpoint, weights_only=False)
    assert state["step"] == 1  # a fresh run: its own step count and optimiser
    # one Lion step moves every weight by at most lr (1e-3) from the EMA it started from
    start = {k.removeprefix("module."): v for k, v in ema.items() if k.startswith("module.")}
    for k, v in state["net"].items():
        assert torch.allclose(v, start[k], atol=1.1e-3), k
    wider = small_config(str(tmp_path / "c"), init_from=str(base.last_checkpoint))
    wider = dataclasses.replace(wider, model=dataclasses.replace(wider.model, nf=16))
    with pytest.raises(TrainingError, match="another model section"):
        fit(wider, pairs, progress=False)
    with pytest.raises(TrainingError, match="no checkpoint"):
        fit(small_config(str(tmp_path / "d"), init_from=str(tmp_path / "nope.pt")), pairs)


def test_cosine_schedule_warms_up_decays_and_resumes(tmp_path):
    """The log's lr column is the schedule's, across a resume; a bad warm-up is refused."""
    from radar_diffusion_ros.errors import ConfigError

    out = str(tmp_path / "run")
    cfg = small_config(out, iterations=40, log_every=1, lr_schedule="cosine", warmup=4)
    tc = cfg.train
    assert tc.lr_at(0) < tc.lr_at(3) < tc.lr_at(4) == pytest.approx(1e-3)
    assert tc.lr_at(22) == pytest.approx(0.5e-3)  # half way down the cosine
    assert 0 < tc.lr_at(39) < 1e-5
    pairs = synthetic_pairs(8)
    fit(cfg, pairs, progress=False, stop_after=20)
    fit(cfg, pairs, resume=True, progress=False)
    with open(Path(out) / "log.csv") as f:
        logged = [float(r["lr"]) for r in csv.DictReader(f)]
    assert logged == pytest.approx([tc.lr_at(s) for s in range(40)])
    assert small_config(out).train.lr_at(39) == 1e-3  # constant: the default
    with pytest.raises(ConfigError, match="warmup"):
        small_config(out, iterations=40, warmup=40)


def test_resumed_run_draws_the_same_batches(tmp_path):
    pairs = synthetic_pairs(8)
    a = PairBatcher(pairs, 4, 32, True, seed=3)
    [a() for _ in range(3)]
    state = a.rng.bit_generator.state
    want = a()
    b = PairBatcher(pairs, 4, 32, True, seed=99)
    b.rng.bit_generator.state = state
    got = b()
    assert all(torch.equal(x, y) for x, y in zip(want, got, strict=True))
    assert want[0].shape == (4, 1, 32, 32)


def test_nan_guard_stops_with_a_clear_message(tmp_path, monkeypatch):
    def bad_loss(*args, **kwargs):
        return torch.tensor(float("nan"), requires_grad=True), {}

    monkeypatch.setattr("radar_diffusion_ros.lab.training.objectives.training_loss", bad_loss)
    with pytest.raises(TrainingError, match="loss became nan at iteration 1"):
        fit(small_config(str(tmp_path / "run")), synthetic_pairs(4), progress=False)


def test_validation_reports_model_and_radar(tmp_path):
    cfg = small_config(str(tmp_path / "run"), iterations=10, val_every=10)
    result = fit(cfg, synthetic_pairs(4), synthetic_pairs(2, seed=1), progress=False)
    assert {"model_cd", "radar_cd", "occupancy_ratio", "step"} <= set(result.val)
    assert np.isfinite(result.val["radar_cd"])


DDP_SCRIPT = """
import sys, torch
sys.path.insert(0, {test_dir!r})
torch.set_num_threads(1)
from _synthetic import small_config, synthetic_pairs
from radar_diffusion_ros.lab.training.train import fit
import torch.distributed as dist
r = fit(small_config({out!r}, iterations=6, log_every=3, ckpt_every=6), synthetic_pairs(8),
        progress=False)
if dist.get_rank() == 0:
    print("WORLD", dist.get_world_size(), "STEP", r.step)
dist.destroy_process_group()
"""


@pytest.mark.slow
def test_two_process_ddp_smoke(tmp_path):
    script = tmp_path / "ddp.py"
    script.write_text(
        DDP_SCRIPT.format(test_dir=str(Path(__file__).parent), out=str(tmp_path / "run"))
    )
    # --standalone rendezvous on localhost; gloo pinned to loopback: nothing leaves the host.
    env = {**os.environ, "OMP_NUM_THREADS": "1", "GLOO_SOCKET_IFNAME": "lo"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           str(script)]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "WORLD 2 STEP 6" in proc.stdout
    assert (tmp_path / "run" / "last.pt").is_file()


def test_radarhd_baseline_trains_exports_and_enhances(tmp_path):
    from radar_diffusion_ros.lab.training.checkpoint import export_checkpoint
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    cfg = small_config(
        str(tmp_path / "hd"), iterations=200, log_every=20, ckpt_every=200, ema_decay=0.9
    )
    cfg = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, kind="radarhd"))
    result = fit(cfg, synthetic_pairs(8), progress=False)
    losses = _losses(result.log_path)
    assert losses[-1] < 0.8 * losses[0], losses
    path, _ = export_checkpoint(result.last_checkpoint, tmp_path / "hd.ts")
    enh = Enhancer.from_file(path)
    assert enh.max_steps == 1 and enh.config.model.kind == "radarhd"
    mu = synthetic_pairs(1).mu[0]
    out = enh.enhance_bev(mu)
    assert out.shape == mu.shape and out.dtype == np.float32
    assert out.min() >= 0 and out.max() <= 1 and (out > 0).any()


def test_data_source_history_suffix(tmp_path):
    """``PATH@1`` builds single-snapshot pairs beside the num_frames ones, cached apart."""
    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.core.attributes import BUFFER_SCALE
    from radar_diffusion_ros.core.bev import POINT_CHANNELS
    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.lab.simulator import SimConfig, simulate
    from radar_diffusion_ros.lab.training.pairs import load_or_build_pairs

    simulate(tmp_path / "sim", frames=8, seed=5, clips=1, config=SimConfig(sensors=None))
    cfg = Config.from_dict({"bev": {"num_frames": 3}, "ground": {"enabled": False}})
    cache = tmp_path / "cache"
    full = load_or_build_pairs(str(tmp_path / "sim"), cfg, cache)
    one = load_or_build_pairs(f"{tmp_path / 'sim'}@1", cfg, cache)
    assert one.frame_ids == full.frame_ids
    np.testing.assert_array_equal(one.x0, full.x0)  # the same LiDAR targets
    # one snapshot of radar occupies fewer pixels than three aggregated ones, frame by frame
    occ_one, occ_full = (p.mu.reshape(len(p), -1).astype(bool).sum(1) for p in (one, full))
    assert (occ_one <= occ_full).all() and occ_one.sum() < occ_full.sum()
    # each pair knows how many frames it holds: fewer at the clip's start
    assert one.frames.tolist() == [1] * len(one)
    assert full.frames.tolist() == [1, 2] + [3] * (len(full) - 2)
    assert len(list(cache.glob("*.npz"))) == 2
    again = load_or_build_pairs(f"{tmp_path / 'sim'}@1", cfg, cache)  # from its own cache
    np.testing.assert_array_equal(again.mu, one.mu)
    np.testing.assert_array_equal(again.frames, one.frames)
    # the buffer's hits image: one frame gives at most 1 / BUFFER_SCALE, three can give more
    hits = POINT_CHANNELS.index("hits")
    assert one.attrs[:, hits].max() == round(255 / BUFFER_SCALE)
    assert full.attrs[:, hits].max() > one.attrs[:, hits].max()
    # a cache of an earlier version (RCS and Doppler images only) is built again, not read
    for path in cache.glob("*.npz"):
        with np.load(path) as z:
            fields = {k: z[k] for k in z.files}
        np.savez_compressed(path, **{**fields, "attrs": fields["attrs"][:, :2]})
    rebuilt = load_or_build_pairs(f"{tmp_path / 'sim'}@1", cfg, cache)
    np.testing.assert_array_equal(rebuilt.attrs, one.attrs)
    for bad in ("@0", "@4", "@x"):
        with pytest.raises(InputError, match="@N suffix"):
            load_or_build_pairs(f"{tmp_path / 'sim'}{bad}", cfg, cache)


def test_rollout_states_are_the_samplers_second_step() -> None:
    """``train.rollout``: the chosen samples get the few-step sampler's state after one step
    from x_T (times in 1..T-1), the others keep their forward-process draw."""
    import torch

    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.core.networks import build_network
    from radar_diffusion_ros.core.sde import MeanRevertingSDE
    from radar_diffusion_ros.lab.training.train import rollout_states

    cfg = Config.from_dict(
        {
            "model": {
                "preset": "custom",
                "nf": 8,
                "ch_mult": [1, 2],
                "num_res_blocks": 1,
                "attention": False,
                "occupancy_head": True,
                "stem_stride": 2,
            },
            "train": {"crop": 32, "rollout": 0.5},
        }
    )
    net = build_network(cfg.model).eval()
    sde = MeanRevertingSDE(cfg.sde)
    gen = torch.Generator().manual_seed(0)
    mu = torch.rand(64, 1, 16, 16, generator=gen)
    x_t = torch.full_like(mu, 7.0)  # recognisable: no real state is 7 everywhere
    t = torch.full((64,), sde.T, dtype=torch.long)
    new_x, new_t = rollout_states(net, sde, cfg, mu, x_t, t, 0.5, gen)
    changed = new_t != sde.T
    assert 16 <= int(changed.sum()) <= 48
    assert ((new_t[changed] >= 1) & (new_t[changed] < sde.T)).all()
    assert torch.equal(new_x[~changed], x_t[~changed])
    assert (new_x[changed] != 7.0).all() and torch.isfinite(new_x).all()
    assert torch.equal(x_t, torch.full_like(mu, 7.0))  # the caller's tensors are untouched
    none_x, none_t = rollout_states(net, sde, cfg, mu, x_t, t, 0.0, gen)
    assert none_x is x_t and none_t is t


def test_teacher_occupancy_is_the_teachers_and_becomes_the_target(tmp_path):
    """``train.teacher``: the teacher's one-step occupancy of each pair (as the Enhancer
    decodes it) replaces that pair's target; a teacher source outside train.data is refused."""
    from radar_diffusion_ros.errors import ConfigError
    from radar_diffusion_ros.lab.training.checkpoint import export_checkpoint
    from radar_diffusion_ros.lab.training.distill import teacher_occupancy
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    cfg = small_config(str(tmp_path / "teacher"), iterations=20, ckpt_every=20)
    cfg = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model, occupancy_head=True))
    pairs = synthetic_pairs(4)
    result = fit(cfg, pairs, progress=False)
    path, _ = export_checkpoint(result.last_checkpoint, tmp_path / "teacher.ts")
    maps = teacher_occupancy(str(path), cfg, pairs.mu, pairs.radar_height, pairs.frames, False)
    assert maps.shape == pairs.mu.shape and maps.dtype == np.float32
    enh = Enhancer.from_file(path, backend="torchscript", self_check=False)
    one = enh.with_settings(steps=1)  # the teacher's target is its one-step occupancy
    _, occ = enh.predict(pairs.mu[2], one, float(pairs.radar_height[2]), int(pairs.frames[2]))
    assert np.allclose(maps[2], occ, atol=1e-5)
    student = dataclasses.replace(cfg.train, out_dir=str(tmp_path / "student"))
    out = fit(
        dataclasses.replace(cfg, train=student),
        pairs,
        progress=False,
        teacher_rows=(np.array([0, 2]), maps[[0, 2]]),
    )
    assert np.isfinite(_losses(out.log_path)).all()
    with pytest.raises(ConfigError, match="teacher_data"):
        dataclasses.replace(cfg.train, teacher="t.ts", teacher_data=("elsewhere",)).validate()
    both = dataclasses.replace(
        cfg.train, data=("a", "b"), teacher="t.ts", teacher_data=("a",), anchor="s.ts"
    )
    with pytest.raises(ConfigError, match="anchor and"):
        both.validate()
    with pytest.raises(ConfigError, match="share sources"):
        dataclasses.replace(both, anchor_data=("a",)).validate()
    dataclasses.replace(both, anchor_data=("b",)).validate()


def test_anchor_keeps_its_sources_on_the_anchor_model(tmp_path, monkeypatch):
    """``train.anchor``: a second teacher, for its own sources; the first keeps its own."""
    from radar_diffusion_ros.lab.training import distill, train

    cfg = small_config(str(tmp_path / "run"))
    tc = dataclasses.replace(
        cfg.train,
        data=("a", "b", "c", "a"),
        teacher="teacher.ts",
        teacher_data=("a",),
        anchor="anchor.ts",
        anchor_data=("c",),
    )
    tc.validate()
    cfg = dataclasses.replace(cfg, train=tc)
    seen: list[str] = []

    def fake(path, cfg, mu, *args):
        seen.append(path)
        return np.full(mu.shape, 1.0 if path == "teacher.ts" else 2.0, np.float32)

    monkeypatch.setattr(distill, "teacher_occupancy", fake)
    parts = [synthetic_pairs(n) for n in (2, 3, 4, 2)]
    rows, maps = train._teacher_rows(cfg, parts, progress=False)
    assert seen == ["teacher.ts", "anchor.ts"]  # each source once
    assert rows.tolist() == [0, 1, 5, 6, 7, 8, 9, 10]
    assert maps[:, 0, 0].tolist() == [1, 1, 2, 2, 2, 2, 1, 1]
