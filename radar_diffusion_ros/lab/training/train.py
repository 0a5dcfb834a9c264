"""Training loop: BEV pairs -> mean-reverting SDE with the masked objective.

Reads like the paper's training procedure: draw t, diffuse the LiDAR BEV towards the radar
BEV, predict, take the masked matching loss, step Lion, update the EMA weights. Everything a
long CPU run needs is here too: atomic checkpoints with ``resume``, a CSV log and a loss
plot, a NaN/inf guard, seeds, bf16 autocast and DDP under ``torchrun``.
"""

from __future__ import annotations

import csv
import math
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.bev import (
    ATTRIBUTE_CHANNELS,
    MOUNT_SCALE,
    POINT_CHANNELS,
    history_value,
)
from radar_diffusion_ros.errors import RadarDiffusionError
from radar_diffusion_ros.io_utils import atomic_path, save_figure
from radar_diffusion_ros.lab.training.checkpoint import adapted_state, added_channels
from radar_diffusion_ros.lab.training.pairs import BEVPairs, load_or_build_pairs
from radar_diffusion_ros.machine import cpu_capabilities

__all__ = ["PairBatcher", "TrainResult", "TrainingError", "fit", "train"]

LOG_FIELDS = ("step", "loss", "j_target", "j_blank", "occupancy_ratio", "lr", "sec_per_it")


class TrainingError(RadarDiffusionError):
    """Training cannot go on (diverged, or a checkpoint does not fit the config)."""


@dataclass
class TrainResult:
    step: int
    last_checkpoint: Path
    log_path: Path
    val: dict[str, float]


def _crop(image: np.ndarray, y: int, x: int, size: int, mirror: bool) -> np.ndarray:
    """The ``size`` x ``size`` crop of ``image`` (..., H, W) at row ``y``, column ``x``,
    left-right mirrored if ``mirror`` (the mirror of a scene is a valid scene: y -> -y)."""
    a = image[..., y : y + size, x : x + size]
    return a[..., ::-1] if mirror else a


class PairBatcher:
    """Random batches of (mu, x0) float tensors in [0, 1], with random crops and flips.

    Its only state is a numpy Generator, saved in checkpoints so a resumed run draws the
    same batches it would have drawn without the interruption. ``target`` (N, H, W) float
    images in [0, 1] (a soft occupancy target made from the full BEVs) are cropped and flipped
    with the pairs and returned as a third tensor; ``distance`` (N, H, W) float images (the
    LiDAR distance of ``loss.occupancy_precision_weight``) likewise, as the next one.
    ``extra`` (C, H, W): the model's extra input channels, appended to mu; channel
    ``mount_channel`` (if given) takes each pair's own mount
    (``pairs.radar_height / MOUNT_SCALE``), ``history_channel`` its own frame count, and
    ``attribute_channels`` (extra channel -> row of ``pairs.attrs``) its point images, the
    RCS/Doppler ones each blanked with probability ``attribute_dropout`` (a driver without
    the field), the buffer's ``hits``/``recency`` never (every cloud has them).
    """

    def __init__(
        self,
        pairs: BEVPairs,
        batch_size: int,
        crop: int | None,
        flip: bool,
        seed: int,
        target: np.ndarray | None = None,
        extra: np.ndarray | None = None,
        mount_channel: int | None = None,
        history_channel: int | None = None,
        num_frames: int = 1,
        attribute_channels: dict[int, int] | None = None,
        attribute_dropout: float = 0.0,
        distance: np.ndarray | None = None,
    ):
        self.pairs, self.batch_size, self.crop, self.flip = pairs, batch_size, crop, flip
        self.distance = distance
        self.target, self.extra, self.mount_channel = target, extra, mount_channel
        self.history_channel, self.num_frames = history_channel, num_frames
        self.attribute_channels = attribute_channels or {}
        self.attribute_dropout = attribute_dropout
        self.rng = np.random.default_rng(seed)

    def __call__(self) -> tuple[torch.Tensor, ...]:
        n, h, w = self.pairs.mu.shape
        idx = self.rng.integers(0, n, self.batch_size)
        c = self.crop or h
        ys = self.rng.integers(0, h - c + 1, self.batch_size)
        xs = self.rng.integers(0, w - min(c, w) + 1, self.batch_size)
        flips = self.rng.random(self.batch_size) < 0.5 if self.flip else np.zeros(self.batch_size)
        mu = np.empty((self.batch_size, 1, c, min(c, w)), dtype=np.uint8)
        x0 = np.empty_like(mu)
        soft = None if self.target is None else np.empty(mu.shape, np.float32)
        dmap = None if self.distance is None else np.empty(mu.shape, np.float32)
        for k, (i, y, x, f) in enumerate(zip(idx, ys, xs, flips, strict=True)):
            mu[k, 0], x0[k, 0] = (
                _crop(self.pairs.mu[i], y, x, c, f),
                _crop(self.pairs.x0[i], y, x, c, f),
            )
            if soft is not None:
                soft[k, 0] = _crop(self.target[i], y, x, c, f)
            if dmap is not None:
                dmap[k, 0] = _crop(self.distance[i], y, x, c, f)
        to = lambda a: torch.from_numpy(a).float().div_(255.0)  # noqa: E731
        mu_t = to(mu)
        if self.extra is not None:  # position channels: cropped (and mirrored) with the pair
            ex = np.stack(
                [_crop(self.extra, y, x, c, f) for y, x, f in zip(ys, xs, flips, strict=True)]
            )
            if self.mount_channel is not None:
                ex[:, self.mount_channel] = (self.pairs.radar_height[idx] / MOUNT_SCALE)[
                    :, None, None
                ]
            if self.history_channel is not None:
                value = history_value(self.pairs.frames[idx], self.num_frames)
                ex[:, self.history_channel] = value[:, None, None]
            for ch, row in self.attribute_channels.items():
                keep = self.rng.random(self.batch_size) >= self.attribute_dropout
                if POINT_CHANNELS[row] not in ATTRIBUTE_CHANNELS:  # always known: no dropout
                    keep[:] = True
                for k, (i, y, x, f) in enumerate(zip(idx, ys, xs, flips, strict=True)):
                    a = _crop(self.pairs.attrs[i, row], y, x, c, f)
                    ex[k, ch] = a / 255.0 if keep[k] else 0.0
            mu_t = torch.cat([mu_t, torch.from_numpy(np.ascontiguousarray(ex))], dim=1)
        out = (mu_t, to(x0))
        return out + tuple(torch.from_numpy(a) for a in (soft, dmap) if a is not None)


def training_precision(bf16: bool | str, device: torch.device) -> tuple[bool, str]:
    """``(bf16 autocast?, why)`` for ``train.bf16`` (``auto``, true or false) on ``device``."""
    if device.type == "cuda":
        native = torch.cuda.is_bf16_supported()
        where = torch.cuda.get_device_name(device)
    else:
        caps = cpu_capabilities()
        native, where = caps.native_bf16, caps.describe()
    if bf16 == "auto":
        return native, f"train.bf16 auto: {'native' if native else 'no native'} bf16 on {where}"
    if bf16 and not native:
        return True, f"train.bf16 true, EMULATED on {where}: expect it to be far slower than fp32"
    return bool(bf16), f"train.bf16 {str(bool(bf16)).lower()} on {where}"


def _dist_info() -> tuple[int, int]:
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def _setup_distributed() -> None:
    if int(os.environ.get("WORLD_SIZE", "1")) > 1 and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend=backend)


def _atomic_save(obj: Any, path: Path) -> None:
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def _load_pairs(roots: tuple[str, ...], cfg: Config, split: str | None) -> BEVPairs:
    return BEVPairs.concat([load_or_build_pairs(r, cfg, cfg.train.cache_dir, split) for r in roots])


def _check_resumable(saved: Config, cfg: Config) -> None:
    """A run may be resumed with more iterations or other logging, never other maths."""
    loose = ("iterations", "log_every", "ckpt_every", "val_every", "num_workers", "threads")
    a = replace(saved.train, **{k: getattr(cfg.train, k) for k in loose})
    if replace(saved, train=a) != cfg:
        raise TrainingError(
            "the checkpoint was trained with a different config; start a new out_dir or "
            "use the same config (only iterations and logging intervals may change)"
        )


def _init_from(
    net: torch.nn.Module, ema: Any, cfg: Config, path: Path, device: Any
) -> dict[str, int]:
    """Start ``net`` and its EMA from the EMA weights of the checkpoint at ``path``; returns,
    for each weight whose input columns grew, the first new column.

    The checkpoint's model must be this one, or this one with fewer ``input_channels`` (a
    prefix of them: the added channels start with zero weights, so the network starts out
    computing what it computed), and/or with attention where this one has none (a smaller,
    faster network that keeps every other weight)."""
    model_file, _, part = str(path).partition("#")
    if model_file.endswith(".ts"):
        return _init_from_model_file(net, ema, cfg, Path(model_file), part)
    if not path.is_file():
        raise TrainingError(f"train.init_from: no checkpoint at {path}")
    state = torch.load(path, map_location=device, weights_only=False)
    if not isinstance(state, dict) or "ema" not in state or "config" not in state:
        raise TrainingError(f"train.init_from: {path} is not a training checkpoint")
    saved = Config.from_dict(state["config"])
    grows = added_channels(saved.model, cfg.model)
    drops = bool(saved.model.attention) and not cfg.model.attention
    names = cfg.model.input_channels
    # The occupancy base has no weights: a checkpoint trained without it starts a run with it.
    rest = replace(
        saved.model,
        input_channels=names,
        attention=cfg.model.attention,
        occupancy_base=cfg.model.occupancy_base,
    )
    if rest != cfg.model or grows is None:
        raise TrainingError(
            f"train.init_from: {path} has another model section ({saved.model}); the network "
            "must be the same (or take extra input channels after its own, drop its "
            "attention, or add an occupancy base) to start from it"
        )
    if not grows and not drops:
        ema.load_state_dict(state["ema"])
        net.load_state_dict(ema.module.state_dict())
        return {}
    prefix = "module."
    weights = {k[len(prefix) :]: v for k, v in state["ema"].items() if k.startswith(prefix)}
    state, grew = adapted_state(weights, net)
    net.load_state_dict(state)
    ema.module.load_state_dict(net.state_dict())
    return grew


def _init_from_model_file(
    net: torch.nn.Module, ema: Any, cfg: Config, path: Path, part: str
) -> dict[str, int]:
    """Start ``net`` and its EMA from one network of an exported model file
    (``MODEL.ts#K``, :meth:`LoadedModel.network`: network K of the file, "" or 0 the outer
    one), rebuilt from its frozen graph (``runtime.eager``); its model section must be this
    one's, so a shipped network is fine-tuned without its training checkpoint."""
    from radar_diffusion_ros.errors import ModelError
    from radar_diffusion_ros.runtime.eager import eager_network_from_script
    from radar_diffusion_ros.runtime.export import load_model

    try:
        loaded = load_model(path)
        loaded = loaded.network(part)
    except ModelError as exc:
        raise TrainingError(f"train.init_from: {exc}") from None
    if loaded.config.model != cfg.model:
        raise TrainingError(
            f"train.init_from: network {part or 'outer'!r} of {path} has another model "
            f"section ({loaded.config.model}); set this config's model to it"
        )
    eager = eager_network_from_script(loaded.module, loaded.config.model)
    net.load_state_dict(eager.state_dict())
    ema.module.load_state_dict(net.state_dict())
    return {}


def scale_column_updates(
    columns: list[tuple[torch.Tensor, int]], before: list[torch.Tensor], scale: float
) -> None:
    """Make the optimiser's last step ``scale`` times larger on the input columns of each
    ``(weight, first column)`` in ``columns``, whose values before it are ``before``: a
    per-weight learning rate, exact for any optimiser whose step is proportional to lr."""
    with torch.no_grad():
        for (p, start), was in zip(columns, before, strict=True):
            p[:, start:] = was + scale * (p[:, start:] - was)


def rollout_states(
    net: Any,
    sde: Any,
    cfg: Config,
    cond: torch.Tensor,
    x_t: torch.Tensor,
    t: torch.Tensor,
    share: float,
    gen: torch.Generator,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(x_t, t)`` with a ``share`` of the samples replaced by the few-step sampler's state
    after its first step: ``x_T = mu + lambda z``, the network's x0 estimate there (the
    expected BEV of its heights clamped to [0, 1], as :func:`core.generate.generate` re-noises
    it, which does not clamp), then the OU-bridge
    posterior ``x_s | x_T, x0_hat`` at a random ``s`` in 1..T-1 (exposure-bias training)."""
    from radar_diffusion_ros.core.generate import expected_bev

    pick = (torch.rand(x_t.shape[0], generator=gen) < share).nonzero().flatten()
    if len(pick) == 0 or sde.T < 2:
        return x_t, t
    c = cond[pick]
    mu = c[:, : x_t.shape[1]]
    T = torch.full((len(pick),), sde.T, dtype=torch.long)
    s = torch.randint(1, sde.T, (len(pick),), generator=gen)
    z = torch.randn(mu.shape, generator=gen).to(mu.device)
    z2 = torch.randn(mu.shape, generator=gen).to(mu.device)
    T, s = T.to(x_t.device), s.to(x_t.device)
    with torch.no_grad():
        x_T = mu + sde.lambda_ * z
        out = net(x_T, c, T).float()
        if cfg.model.occupancy_head:
            heights = sde.x0_from_output(out[:, :-1], x_T, mu, T, cfg.model.prediction)
            x0_hat = expected_bev(heights.clamp(0, 1), torch.sigmoid(out[:, -1:]))
        else:
            x0_hat = sde.x0_from_output(out, x_T, mu, T, cfg.model.prediction).clamp(0, 1)
        mean, std = sde.posterior(x_T, x0_hat, mu, T, s)
    x_t, t = x_t.clone(), t.clone()
    x_t[pick] = mean + std * z2
    t[pick] = s
    return x_t, t


def plot_log(log_path: Path, png_path: Path) -> None:
    """Loss curve and occupancy ratio from the CSV log (so a collapse is visible at a glance)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(log_path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return
    step = [int(r["step"]) for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
    for key in ("loss", "j_target", "j_blank"):
        ax1.plot(step, [float(r[key]) for r in rows], label=key)
    ax1.set_yscale("log")
    ax1.set_xlabel("iteration")
    ax1.legend()
    ax2.plot(step, [float(r["occupancy_ratio"]) for r in rows])
    ax2.axhline(1.0, color="k", lw=0.5)
    ax2.set_xlabel("iteration")
    ax2.set_ylabel("occupied output / occupied LiDAR")
    fig.tight_layout()
    save_figure(fig, png_path)


def train(
    cfg: Config,
    resume: bool = False,
    progress: bool = True,
    stop_after: int | None = None,
) -> TrainResult:
    """Train (or resume) the model of ``cfg`` on its ``train.data`` folders.

    ``stop_after`` ends this call after that many iterations (a time-boxed session) with a
    checkpoint, without changing the run's target ``cfg.train.iterations``.
    """
    if not cfg.train.data:
        raise TrainingError("train.data is empty: give at least one VoD-layout folder")
    parts = [load_or_build_pairs(r, cfg, cfg.train.cache_dir, None) for r in cfg.train.data]
    pairs = BEVPairs.concat(parts)
    val_pairs = _load_pairs(cfg.train.val_data, cfg, split=None) if cfg.train.val_data else None
    teacher = _teacher_rows(cfg, parts, progress) if cfg.train.teacher or cfg.train.anchor else None
    return fit(
        cfg,
        pairs,
        val_pairs,
        resume=resume,
        progress=progress,
        stop_after=stop_after,
        teacher_rows=teacher,
    )


def _teacher_rows(
    cfg: Config, parts: list[BEVPairs], progress: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(row indices, occupancy maps) of ``train.teacher`` for the pairs of every
    ``train.teacher_data`` entry of ``train.data``, and of ``train.anchor`` for those of
    ``train.anchor_data`` (each distinct source computed once)."""
    from radar_diffusion_ros.lab.training.distill import teacher_occupancy

    tc = cfg.train
    teacher_of = {s: str(tc.teacher) for s in tc.teacher_data}
    teacher_of.update({s: str(tc.anchor) for s in tc.anchor_data})
    done: dict[str, np.ndarray] = {}
    rows, maps, start = [], [], 0
    for source, part in zip(tc.data, parts, strict=True):
        if source in teacher_of:
            if source not in done:
                done[source] = teacher_occupancy(
                    teacher_of[source],
                    cfg,
                    part.mu,
                    part.radar_height,
                    part.frames,
                    progress,
                    part.attrs,
                )
            rows.append(np.arange(start, start + len(part)))
            maps.append(done[source])
        start += len(part)
    return np.concatenate(rows), np.concatenate(maps)


def fit(
    cfg: Config,
    pairs: BEVPairs,
    val_pairs: BEVPairs | None = None,
    resume: bool = False,
    progress: bool = True,
    stop_after: int | None = None,
    teacher_rows: tuple[np.ndarray, np.ndarray] | None = None,
) -> TrainResult:
    """Train (or resume) on BEV pairs into ``cfg.train.out_dir``; ``teacher_rows`` (row
    indices, occupancy maps) replace those pairs' occupancy targets (distillation)."""
    from lion_pytorch import Lion
    from torch.nn.parallel import DistributedDataParallel
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn
    from tqdm import tqdm

    from radar_diffusion_ros.core.networks import build_network
    from radar_diffusion_ros.core.sde import MeanRevertingSDE
    from radar_diffusion_ros.lab.training.objectives import training_loss
    from radar_diffusion_ros.lab.training.validate import validate

    tc = cfg.train
    _setup_distributed()
    rank, world = _dist_info()
    if tc.threads:
        torch.set_num_threads(tc.threads)
    device = torch.device(
        f"cuda:{rank % torch.cuda.device_count()}" if torch.cuda.is_available() else "cpu"
    )
    out = Path(tc.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path, log_path = out / "last.pt", out / "log.csv"

    torch.manual_seed(tc.seed + rank)
    soft = distance = None
    if cfg.model.occupancy_head:
        from radar_diffusion_ros.lab.training.objectives import dilated_occupancy, lidar_targets

        # From the full BEVs, so that LiDAR just outside a crop still counts; one distance
        # transform per BEV for the soft target and the precision term's distances (the
        # LiDAR's own on every pair, distilled ones too: the term is CD's).
        loss = cfg.loss
        soft, distance = lidar_targets(
            pairs.x0,
            cfg.bev.resolution,
            loss.occupancy_softness if loss.occupancy_softness > 0 else None,
            loss.occupancy_precision_cap if loss.occupancy_precision_weight > 0 else None,
        )
        if soft is None and (loss.occupancy_dilation_by_mount or teacher_rows is not None):
            soft = dilated_occupancy(pairs.x0, loss.dilation_at(pairs.radar_height))
        if teacher_rows is not None:
            soft = soft.astype(np.float32, copy=False)
            soft[teacher_rows[0]] = teacher_rows[1]
    extra = None
    if cfg.model.input_channels:
        from radar_diffusion_ros.core.bev import extra_channels

        extra = extra_channels(cfg.model.input_channels, cfg.bev)
    names = cfg.model.input_channels
    batcher = PairBatcher(
        pairs,
        tc.batch_size,
        tc.crop,
        tc.flip,
        seed=tc.seed * 1000 + rank,
        target=soft,
        extra=extra,
        mount_channel=names.index("mount") if "mount" in names else None,
        history_channel=names.index("history") if "history" in names else None,
        num_frames=cfg.bev.num_frames,
        attribute_channels={
            k: POINT_CHANNELS.index(n) for k, n in enumerate(names) if n in POINT_CHANNELS
        },
        attribute_dropout=tc.attribute_dropout,
        distance=distance,
    )

    net = build_network(cfg.model).to(device)
    sde = MeanRevertingSDE(cfg.sde).to(device)
    opt = Lion(net.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    ema = AveragedModel(net, multi_avg_fn=get_ema_multi_avg_fn(tc.ema_decay), use_buffers=True)
    step, val = 0, {}
    added: dict[str, int] = {}  # weight -> first input column init_from lacked
    if resume and ckpt_path.is_file():
        state = torch.load(ckpt_path, map_location=device, weights_only=False)
        _check_resumable(Config.from_dict(state["config"]), cfg)
        net.load_state_dict(state["net"])
        ema.load_state_dict(state["ema"])
        opt.load_state_dict(state["opt"])
        batcher.rng.bit_generator.state = state["batcher_rng"][rank % len(state["batcher_rng"])]
        torch.set_rng_state(state["torch_rng"])
        step, val = state["step"], state.get("val", {})
        added = state.get("added_columns", {})
    elif ckpt_path.is_file() and rank == 0:
        raise TrainingError(
            f"{ckpt_path} exists: pass --resume to continue it, or use a new out_dir"
        )
    elif tc.init_from:
        added = _init_from(net, ema, cfg, Path(tc.init_from), device)
    if tc.added_channel_lr_scale != 1 and not added:
        raise TrainingError(
            "train.added_channel_lr_scale is set but the model has no input channels that "
            f"{tc.init_from} lacks (add them to model.input_channels, or drop the setting)"
        )
    params = dict(net.named_parameters())
    scaled = [(params[k], c) for k, c in added.items()] if tc.added_channel_lr_scale != 1 else []
    model = DistributedDataParallel(net) if world > 1 else net
    gen = torch.Generator(device="cpu").manual_seed(tc.seed * 7919 + rank + step)

    def checkpoint() -> None:
        if rank != 0:
            return
        _atomic_save(
            {
                "config": cfg.to_dict(),
                "step": step,
                "net": net.state_dict(),
                "ema": ema.state_dict(),
                "opt": opt.state_dict(),
                "batcher_rng": [batcher.rng.bit_generator.state],
                "torch_rng": torch.get_rng_state(),
                "val": val,
                "added_columns": added,
            },
            ckpt_path,
        )
        plot_log(log_path, out / "loss.png")

    if rank == 0 and not log_path.exists():
        with open(log_path, "w", newline="") as f:
            csv.writer(f).writerow(LOG_FIELDS)
    end = tc.iterations if stop_after is None else min(tc.iterations, step + stop_after)
    bar = tqdm(total=end, initial=step, desc="train", unit="it", disable=not progress or rank != 0)
    use_bf16, why = training_precision(tc.bf16, device)
    if rank == 0:
        tqdm.write(f"training precision: {'bf16 autocast' if use_bf16 else 'fp32'} ({why})")
    amp = torch.autocast(device.type, dtype=torch.bfloat16, enabled=use_bf16)
    acc: dict[str, float] = {}
    t_last = time.perf_counter()
    model.train()
    while step < end:
        cond, x0, *rest = (a.to(device, non_blocking=True) for a in batcher())
        target = rest.pop(0) if soft is not None else None
        lidar_d = rest.pop(0) if distance is not None else None
        mu = cond[:, :1]  # the radar BEV; cond adds the model's extra input channels
        t = sde.sample_t(mu.shape[0], generator=gen).to(device)
        noise = torch.randn(mu.shape, generator=gen).to(device)
        x_t = sde.q_sample(x0, mu, t, noise)
        if tc.rollout > 0 and cfg.model.kind == "diffusion":
            with amp:
                x_t, t = rollout_states(model, sde, cfg, cond, x_t, t, tc.rollout, gen)
        with amp:
            output = model(cond) if cfg.model.kind == "radarhd" else model(x_t, cond, t)
        loss, stats = training_loss(
            cfg, sde, output.float(), x_t, x0, mu, t, noise, target, lidar_d
        )
        if not torch.isfinite(loss):
            raise TrainingError(
                f"loss became {loss.item()} at iteration {step + 1}; the last good checkpoint is "
                f"{ckpt_path} (lower train.lr, or check the data)"
            )
        lr = tc.lr_at(step)
        for group in opt.param_groups:
            group["lr"] = lr
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if tc.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(net.parameters(), tc.grad_clip)
        before = [p.detach()[:, c:].clone() for p, c in scaled]
        opt.step()
        if scaled:
            scale_column_updates(scaled, before, tc.added_channel_lr_scale)
        ema.update_parameters(net)
        step += 1
        bar.update(1)
        for k, v in {"loss": loss.item(), **stats}.items():
            acc[k] = acc.get(k, 0.0) + float(v)
        acc["_n"] = acc.get("_n", 0.0) + 1
        if step % tc.log_every == 0 or step == end:
            n = acc.pop("_n")
            row = {k: acc.get(k, math.nan) / n for k in LOG_FIELDS[1:5]}
            shown = {"loss": f"{row['loss']:.4f}", "occ": f"{row['occupancy_ratio']:.2f}"}
            if "precision_m" in acc:  # the soft Chamfer precision term, metres
                shown["prec_m"] = f"{acc['precision_m'] / n:.3f}"
            now = time.perf_counter()
            row.update(step=step, lr=lr, sec_per_it=(now - t_last) / n)
            t_last, acc = now, {}
            bar.set_postfix(shown)
            if rank == 0:
                with open(log_path, "a", newline="") as f:
                    csv.writer(f).writerow([row[k] for k in LOG_FIELDS])
        if (
            val_pairs is not None
            and rank == 0
            and (step % tc.val_every == 0 or step == tc.iterations)
        ):
            val = validate(ema.module, sde, cfg, val_pairs, tc.val_frames, tc.val_steps, device)
            val["step"] = step
            bar.write(f"val @ {step}: " + ", ".join(f"{k}={v:.3f}" for k, v in val.items()))
            model.train()
        if step % tc.ckpt_every == 0 or step == end:
            checkpoint()
    bar.close()
    if world > 1:
        dist.barrier()
    return TrainResult(step=step, last_checkpoint=ckpt_path, log_path=log_path, val=val)
