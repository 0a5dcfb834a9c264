"""The training sections of the one typed config (``loss``, ``train``): what a run optimises
and how. ``radar_diffusion_ros.config.Config`` holds them beside the runtime sections, so a
checkpoint and an exported model describe how they were made."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from radar_diffusion_ros.strict import check as _check

__all__ = ["LossConfig", "TrainConfig", "by_mount"]


def by_mount(
    rows: tuple[tuple[float, ...], ...], radar_height: float | np.ndarray, column: int = 1
):
    """The one lookup rule of every per-mount table (``[[height m, value, ...], ...]``: the
    inference thresholds, the training target's dilation): column ``column`` linear in the
    mount height between rows, held beyond the first and last."""
    ordered = sorted(rows)
    heights = [r[0] for r in ordered]
    return np.interp(radar_height, heights, [r[column] for r in ordered])


@dataclass(frozen=True)
class LossConfig:
    """The paper's masked objective J = J_target + w * J_blank (or the unmasked original).

    ``normalize``: ``pixels`` averages each masked part over all pixels (the plain reading of
    the paper); ``mask`` averages each part over its own mask's pixel count.
    ``space``: ``reverse_state`` is the paper's matching loss (L1 between the network's
    one-step reversed state and the optimal x*_{t-1}); ``x0`` puts the same masked L1 on the
    network's estimate of x0 directly (better conditioned for few-step sampling).
    """

    objective: Literal["masked", "original"] = "masked"
    w: float = 2.0
    normalize: Literal["pixels", "mask"] = "mask"
    space: Literal["reverse_state", "x0"] = "reverse_state"
    # Occupancy head (model.occupancy_head): BCE weight, and the target's tolerance: a pixel
    # counts as occupied when LiDAR occupies a pixel within occupancy_dilation pixels of it
    # (a metric-aligned target: the distances CD/UCD forgive a near miss, exact pixels do not).
    occupancy_weight: float = 1.0
    occupancy_dilation: int = 1
    occupancy_pos_weight: float = 1.0
    # > 0: a distance-aware soft target instead, exp(-d / occupancy_softness) with d (m) the
    # distance to the nearest LiDAR pixel (occupancy_dilation is then unused).
    occupancy_softness: float = 0.0
    # [[mount height m, dilation], ...]: each training pair takes the dilation at its radar
    # mount (:func:`by_mount`, rounded to whole pixels) instead of occupancy_dilation. The
    # tolerance belongs to the reference LiDAR: a 16-beam scan (the high Astyx rig) hits a
    # wall in rings with gaps between them, so "near a LiDAR pixel" is the fair target there,
    # while a 64-beam scan (the low rigs) draws the wall itself, and a target three pixels
    # wide teaches the head to paint every thin structure thick. Empty: occupancy_dilation
    # for every pair.
    occupancy_dilation_by_mount: tuple[tuple[float, ...], ...] = ()
    # > 0: plus this weight times a soft Chamfer precision term, the occupancy-weighted mean
    # distance (m) of each crop's pixels to their nearest LiDAR pixel (capped at
    # occupancy_precision_cap): sum(p * d) / sum(p), CD's prediction-to-LiDAR half. The BCE
    # charges a false blob the same wherever it lies; CD charges it by its distance, and
    # this term does too, so far ghosts are pruned first.
    occupancy_precision_weight: float = 0.0
    occupancy_precision_cap: float = 2.0

    def dilation_at(self, radar_height: np.ndarray) -> np.ndarray:
        """The occupancy-target dilation of pairs from radars ``radar_height`` m high (N,)."""
        heights = np.asarray(radar_height, dtype=float)
        rows = self.occupancy_dilation_by_mount
        if not rows:
            return np.full(heights.shape, self.occupancy_dilation, dtype=int)
        return np.rint(by_mount(rows, heights)).astype(int)

    def validate(self, path: str = "loss") -> None:
        rows = self.occupancy_dilation_by_mount
        _check(
            all(len(r) == 2 and r[0] >= 0 and r[1] >= 0 and float(r[1]).is_integer() for r in rows),
            f"{path}.occupancy_dilation_by_mount entries are [mount height >= 0 m, dilation "
            "(a whole number of pixels >= 0)]",
        )
        _check(self.w >= 0, f"{path}.w must be >= 0, got {self.w}")
        _check(self.occupancy_weight >= 0, f"{path}.occupancy_weight must be >= 0")
        _check(self.occupancy_dilation >= 0, f"{path}.occupancy_dilation must be >= 0")
        _check(self.occupancy_pos_weight > 0, f"{path}.occupancy_pos_weight must be positive")
        _check(self.occupancy_softness >= 0, f"{path}.occupancy_softness must be >= 0 (m)")
        _check(
            self.occupancy_precision_weight >= 0,
            f"{path}.occupancy_precision_weight must be >= 0",
        )
        _check(
            self.occupancy_precision_cap > 0,
            f"{path}.occupancy_precision_cap must be > 0 (m)",
        )


@dataclass(frozen=True)
class TrainConfig:
    """Training run settings (data, optimiser, schedule, logging)."""

    data: tuple[str, ...] = ()
    val_data: tuple[str, ...] = ()
    out_dir: str = "runs/default"
    cache_dir: str = "cache"
    flip: bool = True
    val_frames: int = 16
    val_steps: int = 5
    crop: int | None = 128
    batch_size: int = 8
    lr: float = 4e-5
    # Both schedules first rise linearly over ``warmup`` steps (0: none). ``constant``: then lr
    # at every step. ``cosine``: then half a cosine from lr down to 0 at ``iterations`` (a
    # fine-tune then ends on small steps instead of Lion's full-size sign steps from fresh
    # moments, which drift a converged model).
    lr_schedule: Literal["constant", "cosine"] = "constant"
    warmup: int = 0
    weight_decay: float = 0.0
    iterations: int = 20000
    ema_decay: float = 0.999
    # bf16 autocast: ``auto`` where the device has it natively (a CPU with AMX or
    # AVX512-BF16, a CUDA GPU with bf16), else fp32; emulated bf16 on an AVX2 CPU is ~20x
    # slower than fp32. ``true`` forces it (with a warning where emulated).
    bf16: bool | Literal["auto"] = "auto"
    seed: int = 0
    num_workers: int = 0
    log_every: int = 50
    ckpt_every: int = 500
    val_every: int = 2000
    grad_clip: float = 1.0
    # Share of each batch whose x_t is the sampler's own state after its first step (the
    # network's x0 estimate at t = T re-noised to a random s < T) instead of a forward-process
    # draw: what the network sees at the second and later reverse steps, which plain training
    # never shows it (so extra steps drift). 0: plain training.
    rollout: float = 0.0
    # Models with ``rcs``/``doppler`` input channels: the chance that a sample's RCS (and,
    # independently, its Doppler) image is blanked, so the model also works for a radar
    # driver that publishes neither field.
    attribute_dropout: float = 0.0
    threads: int | None = None
    # A checkpoint whose EMA weights start this run (fine-tuning with another loss weight or
    # number of input frames); its model section must equal this config's. Optimiser and step
    # start fresh.
    init_from: str | None = None
    # How many times faster than ``lr`` the first-layer weights of the input channels that
    # ``init_from``'s model lacks move (they start at zero). Lion moves every weight by at
    # most lr per step, so at a fine-tune's small lr new inputs stay unused; a larger lr for
    # all weights drifts the rest of the converged network. 1: one lr for all.
    added_channel_lr_scale: float = 1.0
    # Distillation: an exported model (.ts) whose occupancy probability, not the LiDAR's,
    # is the occupancy target of the pairs of the ``teacher_data`` sources (entries of
    # ``data``, written the same way). A smaller network then learns what a larger one does
    # where the LiDAR is too sparse to teach it directly (single real frames).
    teacher: str | None = None
    teacher_data: tuple[str, ...] = ()
    # A second teacher the same way, for other sources: usually the model a fine-tune starts
    # from, so that the pairs of ``anchor_data`` keep its occupancy while the rest is retaught.
    anchor: str | None = None
    anchor_data: tuple[str, ...] = ()

    def validate(self, path: str = "train") -> None:
        _check(self.batch_size >= 1, f"{path}.batch_size must be >= 1")
        _check(self.lr > 0, f"{path}.lr must be positive")
        _check(self.iterations >= 1, f"{path}.iterations must be >= 1")
        _check(
            0 <= self.warmup < self.iterations,
            f"{path}.warmup must be in [0, {path}.iterations), got {self.warmup}",
        )
        _check(0 <= self.ema_decay < 1, f"{path}.ema_decay must be in [0, 1)")
        _check(0 <= self.rollout <= 1, f"{path}.rollout must be in [0, 1]")
        _check(self.added_channel_lr_scale > 0, f"{path}.added_channel_lr_scale must be positive")
        _check(
            self.added_channel_lr_scale == 1 or bool(self.init_from),
            f"{path}.added_channel_lr_scale needs {path}.init_from (the model whose channels "
            "are the old ones)",
        )
        _check(0 <= self.attribute_dropout < 1, f"{path}.attribute_dropout must be in [0, 1)")
        for model, does in (("teacher", "teaches"), ("anchor", "keeps")):
            key = f"{model}_data"
            _check(
                bool(getattr(self, model)) == bool(getattr(self, key)),
                f"{path}.{model} and {path}.{key} go together (a model and the sources it {does})",
            )
            unknown = [d for d in getattr(self, key) if d not in self.data]
            _check(not unknown, f"{path}.{key} names sources not in {path}.data: {unknown}")
        both = sorted(set(self.teacher_data) & set(self.anchor_data))
        _check(not both, f"{path}.teacher_data and {path}.anchor_data share sources: {both}")
        _check(self.crop is None or self.crop >= 16, f"{path}.crop must be >= 16 or null")
        for name in ("log_every", "ckpt_every", "val_every"):
            _check(getattr(self, name) >= 1, f"{path}.{name} must be >= 1")

    def lr_at(self, step: int) -> float:
        """The learning rate of iteration ``step`` + 1 (``step`` iterations done)."""
        if step < self.warmup:
            return self.lr * (step + 1) / (self.warmup + 1)
        if self.lr_schedule == "constant":
            return self.lr
        share = (step - self.warmup) / max(1, self.iterations - self.warmup)
        return self.lr * 0.5 * (1.0 + math.cos(math.pi * min(share, 1.0)))
