"""One call from a radar BEV to an enhanced BEV, for every model kind.

Shared by the Enhancer (inference) and by validation during training, so that both see the
same sampling, clamping and FOV masking.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import Tensor

from radar_diffusion_ros.config import BEVConfig, Config, InferenceConfig
from radar_diffusion_ros.core.bev import POINT_CHANNELS, extra_channels, far_ramp
from radar_diffusion_ros.core.samplers import get_sampler, make_denoiser
from radar_diffusion_ros.core.sde import MeanRevertingSDE
from radar_diffusion_ros.machine import bf16_inference

__all__ = [
    "compose_bev",
    "evidence_mask",
    "expected_bev",
    "generate",
    "generate_bev",
    "keep_mask",
    "near_radar",
    "operating_point",
    "rank_matched",
    "with_extra_channels",
]


def with_extra_channels(
    mu: Tensor,
    cfg: Config,
    radar_height: float | None = None,
    frames: int | None = None,
    attributes: Tensor | None = None,
) -> Tensor:
    """``mu`` (B, 1, H, W) of the whole BEV with the model's extra input channels appended
    (``radar_height``: the mount of every BEV in the batch; None: the model's default;
    ``frames``: the radar frames each aggregates; None: a full ``bev.num_frames`` buffer;
    ``attributes``: (B, 4, H, W) images in [0, 1] of the points in ``mu``, rows as
    ``core.bev.POINT_CHANNELS`` (``runtime.pipeline.radar_inputs`` / 255), for those
    channels; None: unknown, zeros)."""
    names = cfg.model.input_channels
    if not names:
        return mu
    extra = extra_channels(names, cfg.bev, radar_height, frames)
    extra = torch.from_numpy(extra).to(mu.device, mu.dtype)[None].expand(mu.shape[0], -1, -1, -1)
    if attributes is not None and any(n in POINT_CHANNELS for n in names):
        extra = extra.clone()
        for k, name in enumerate(names):
            if name in POINT_CHANNELS:
                extra[:, k] = attributes[:, POINT_CHANNELS.index(name)].to(extra)
    return torch.cat([mu, extra], dim=1)


def expected_bev(height: Tensor, occupancy: Tensor) -> Tensor:
    """The BEV a height and an occupancy probability expect: ``height * occupancy``."""
    return height * occupancy


def generate(
    net: Callable[..., Tensor],
    sde: MeanRevertingSDE | None,
    cfg: Config,
    mu: Tensor,
    steps: int,
    generator: torch.Generator | None = None,
    sampler: str | None = None,
    fov: Tensor | None = None,
    bf16: bool | None = None,
    radar_height: float | None = None,
    frames: int | None = None,
    attributes: Tensor | None = None,
) -> tuple[Tensor, Tensor | None]:
    """``(height, occupancy)``: the generated BEV in [0, 1] (B, 1, H, W), and for models with
    an occupancy output its probability (same shape), else None; both blank outside ``fov``.

    Diffusion models run the reverse SDE from ``x_T = mu + lambda z`` with ``steps`` network
    evaluations (the occupancy is the last evaluation's, or with ``inference.occupancy_steps``
    mean the mean of all of theirs, mean_ranked / quantile_ranked the ranking by that mean /
    by each pixel's quantile over the steps with the first evaluation's values,
    :func:`step_quantile`, :func:`rank_matched`); the RadarHD baseline is one pass.
    ``radar_height``: the radar's mount, for models with a ``mount`` input channel;
    ``frames``: the radar frames in ``mu``, for models with a ``history`` channel;
    ``attributes``: the RCS/Doppler images of ``mu``'s points (:func:`with_extra_channels`).
    With ``inference.flip_average`` the same again on the left-right mirror of the input
    (y -> -y, a valid scene: training mirrors too) and both answers averaged, for twice the
    compute (the BEV window and the FOV are symmetric about the x axis, so the mirror of a
    pixel is a pixel).
    """
    rest = (steps, generator, sampler, fov, bf16, radar_height, frames)
    height, occupancy = _generate_once(net, sde, cfg, mu, *rest, attributes)
    if not cfg.inference.flip_average:
        return height, occupancy
    attrs_m = None if attributes is None else attributes.flip(-1)
    height_m, occupancy_m = _generate_once(net, sde, cfg, mu.flip(-1), *rest, attrs_m)
    height = 0.5 * (height + height_m.flip(-1))
    if occupancy is not None and occupancy_m is not None:
        occupancy = 0.5 * (occupancy + occupancy_m.flip(-1))
    return height, occupancy


def _generate_once(
    net: Callable[..., Tensor],
    sde: MeanRevertingSDE | None,
    cfg: Config,
    mu: Tensor,
    steps: int,
    generator: torch.Generator | None,
    sampler: str | None,
    fov: Tensor | None,
    bf16: bool | None,
    radar_height: float | None,
    frames: int | None,
    attributes: Tensor | None,
) -> tuple[Tensor, Tensor | None]:
    """One :func:`generate` pass (no mirror)."""
    if bf16 is None:  # the model's wish, where the product runs bf16 (machine.bf16_inference)
        bf16 = bool(cfg.inference.bf16) and bf16_inference(mu.device)
    cond = with_extra_channels(mu, cfg, radar_height, frames, attributes)
    amp = torch.autocast(mu.device.type, dtype=torch.bfloat16, enabled=bf16)
    occupancy: Tensor | None = None
    with torch.inference_mode(), amp:
        if cfg.model.kind == "radarhd":
            out = net(cond).float()
            occupancy = torch.sigmoid(out[:, :1])
            x0 = out[:, 1:2]
        else:
            assert sde is not None, "a diffusion model needs its SDE"
            last: list[Tensor] = []
            probs: list[Tensor] = []  # every evaluation's occupancy (occupancy_steps mean)

            def fp32_net(x_t: Tensor, m: Tensor, t: Tensor) -> Tensor:
                out = net(x_t, cond, t).float()  # m is mu: the sampler passes it back
                if not cfg.model.occupancy_head:
                    return out
                last[:] = [out[:, -1:]]  # the newest evaluation's occupancy logit
                if cfg.inference.occupancy_steps != "last":
                    probs.append(torch.sigmoid(last[0]))
                return out[:, :-1]

            height_of = make_denoiser(fp32_net, sde, cfg.model.prediction)
            heights: list[Tensor] = []

            def denoiser(x_t: Tensor, m: Tensor, t: Tensor) -> Tensor:
                x0_hat = height_of(x_t, m, t)
                if not last:
                    return x0_hat
                # The height head predicts a height everywhere and the occupancy head says
                # where it holds; the sampler re-noises its x0 estimate for the next step, so
                # it gets the expected BEV (blank where the head is sure of blank), the kind
                # of image the network saw x_t made from in training. Heights alone would
                # read as occupied everywhere at the next step.
                heights[:] = [x0_hat]
                return expected_bev(x0_hat, torch.sigmoid(last[0]))

            run = get_sampler(sampler or cfg.inference.sampler)
            x0 = run(denoiser, sde, mu, steps, generator=generator)
            if last:  # the newest evaluation's height and occupancy, to compose at any p
                x0, occupancy = heights[0], torch.sigmoid(last[0])
                if probs:
                    mode, stacked = cfg.inference.occupancy_steps, torch.stack(probs)
                    if mode == "quantile_ranked":
                        q = cfg.inference.occupancy_steps_quantile
                        occupancy = step_quantile(stacked, q)
                    else:
                        occupancy = stacked.mean(0)
                    if mode in ("mean_ranked", "quantile_ranked") and len(probs) > 1:
                        # within the FOV: the pixels outside are blank in both (zeros rank
                        # lowest and take the reference's zeros)
                        inside = 1.0 if fov is None else fov
                        occupancy = rank_matched(occupancy * inside, probs[0] * inside)
        x0 = x0.float().clamp(0.0, 1.0)
        if fov is not None:
            x0 = x0 * fov
            occupancy = None if occupancy is None else occupancy * fov
    return x0, occupancy


def step_quantile(stacked: Tensor, q: float) -> Tensor:
    """The ``q`` quantile over dim 0 of ``stacked`` (n, ...) by nearest rank: the
    ceil(q n)-th smallest of each element's n values (q 1: the highest; q 0.8 is the highest
    of up to 4 and the second highest of 8)."""
    n = stacked.shape[0]
    rank = min(max(math.ceil(q * n - 1e-9), 1), n)  # 1-based; the epsilon absorbs q n = k
    return stacked.sort(dim=0).values[rank - 1]


def rank_matched(values: Tensor, reference: Tensor) -> Tensor:
    """``values`` (B, C, H, W) with each image's values replaced by ``reference``'s of the
    same rank: the ordering of ``values`` with the distribution of ``reference`` (histogram
    matching by ranks), so any threshold keeps as many pixels as it keeps of ``reference``."""
    flat, ref = values.flatten(1), reference.flatten(1)
    out = torch.empty_like(ref)
    out.scatter_(1, flat.argsort(dim=1, stable=True), ref.sort(dim=1).values)
    return out.view_as(values)


def operating_point(
    inference: InferenceConfig, bev: BEVConfig, threshold: float, radar_height: float
) -> tuple[float | np.ndarray, float | np.ndarray]:
    """``(threshold, radar floor)`` for :func:`compose_bev`: the near ``threshold`` raised
    with range by the mount's far factor, and the occupancy a kept radar pixel needs
    (``inference.occupancy_far_*``, ``keep_radar_far_min``); plain scalars where neither
    applies. (H, W) float32 images otherwise, of the ``bev`` window's pixels."""
    factor = inference.far_factor_at(radar_height)
    floor = inference.keep_radar_far_min
    if factor == 1.0 and floor == 0.0:
        return threshold, 0.0
    ramp = far_ramp(bev, *inference.occupancy_far_range)
    thr = threshold * (1.0 + (factor - 1.0) * ramp) if factor != 1.0 else threshold
    return thr, (floor * ramp if floor else 0.0)


def near_radar(radar: Any, radius_px: float) -> Any:
    """Which pixels lie within ``radius_px`` pixels (Euclidean, pixel centres) of an occupied
    (> 0) pixel of the radar BEV ``radar``: a bool array (or tensor) of its shape, the last
    two axes the image: the dilation by a disc of that radius (``inference.evidence_radius``
    over the BEV resolution), computed with the exact Euclidean distance transform, whose
    cost does not grow with the radius as a disc dilation's does
    (``git show b5ffed3:benchmarks/near_radar_timing.py``)."""
    import cv2

    arr = radar.detach().cpu().numpy() if isinstance(radar, Tensor) else np.asarray(radar)
    empty = (arr <= 0).astype(np.uint8)
    images = empty.reshape(-1, *empty.shape[-2:])
    dist = [cv2.distanceTransform(im, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) for im in images]
    near = (np.stack(dist) <= radius_px).reshape(empty.shape)
    return torch.from_numpy(near).to(radar.device) if isinstance(radar, Tensor) else near


def compose_bev(
    height: Any,
    occupancy: Any | None,
    threshold: Any,
    radar: Any | None = None,
    radar_floor: Any = 0.0,
    evidence: Any | None = None,
    radar_near: Any | None = None,
) -> Any:
    """The output BEV, the one decode of every caller (torch tensors or numpy arrays):
    ``height`` where the occupancy reaches ``threshold`` (a scalar or a per-pixel image, at
    least one grey level, so the pixel decodes), blank elsewhere; ``height`` as it is
    without occupancy. ``evidence`` (a bool image, :func:`near_radar` for
    ``inference.evidence_radius``): the model's pixels outside it are blanked. ``radar``
    (the radar BEV in [0, 1], for ``inference.keep_radar``): its occupied pixels that the
    cut left blank are published too, at the radar's own height, where their occupancy
    reaches ``radar_floor`` (scalar or image; 0: all of them): a measured detection is
    dropped only where the model doubts it that much. ``radar_near`` (a bool image,
    :func:`near_radar` for ``inference.keep_radar_radius``): its pixels are published at the
    model's height where their occupancy reaches ``radar_floor``, whatever the cut says."""
    if occupancy is None:
        return height
    if isinstance(height, Tensor):
        thr = torch.as_tensor(threshold, dtype=occupancy.dtype, device=occupancy.device)
        kept = height.clamp(1 / 255, 1.0)
        floor = torch.as_tensor(radar_floor, dtype=occupancy.dtype, device=occupancy.device)
        passed = occupancy >= thr
        if radar_near is not None:
            passed = passed | (radar_near & (occupancy >= floor))
        passed = passed if evidence is None else passed & evidence
        out = torch.where(passed, kept, torch.zeros_like(height))
        if radar is None:
            return out
        radar = torch.where(occupancy >= floor, radar.to(out), torch.zeros_like(out))
        return torch.where(out > 0, out, radar)
    kept = np.clip(height, 1 / 255, 1.0)
    passed = occupancy >= threshold
    if radar_near is not None:
        passed = passed | (radar_near & (occupancy >= radar_floor))
    passed = passed if evidence is None else passed & evidence
    out = np.where(passed, kept, 0.0).astype(np.float32)
    if radar is None:
        return out
    radar = np.where(occupancy >= radar_floor, radar, 0.0)
    return np.where(out > 0, out, radar).astype(np.float32)


def generate_bev(
    net: Callable[..., Tensor],
    sde: MeanRevertingSDE | None,
    cfg: Config,
    mu: Tensor,
    steps: int,
    *args: Any,
    **kwargs: Any,
) -> Tensor:
    """Enhanced BEV in [0, 1], shape of ``mu`` (B, 1, H, W), blank (0) outside ``fov``: the
    :func:`generate` output (same arguments) composed at the model's own occupancy threshold
    for the mount and history given (``inference.occupancy_threshold_at``, as the Enhancer
    decodes, with the radar's own pixels under ``inference.keep_radar``), so validation
    scores the operating point that ships."""
    height, occupancy = generate(net, sde, cfg, mu, steps, *args, **kwargs)
    mount = cfg.bev.mount(kwargs.get("radar_height"))
    p = cfg.inference.occupancy_threshold_at(mount, kwargs.get("frames"), cfg.bev.num_frames)
    p, floor = operating_point(cfg.inference, cfg.bev, p, mount)
    near = evidence_mask(cfg.inference, cfg.bev, mu)
    radar = mu if cfg.inference.keep_radar else None
    return compose_bev(
        height, occupancy, p, radar, floor, near, keep_mask(cfg.inference, cfg.bev, mu)
    )


def evidence_mask(inference: InferenceConfig, bev: BEVConfig, radar: Any) -> Any | None:
    """The pixels a model pixel may be published at under ``inference.evidence_radius``
    (:func:`near_radar` of the radar BEV ``radar``), None where it is off."""
    if not inference.evidence_radius:
        return None
    return near_radar(radar, inference.evidence_radius / bev.resolution)


def keep_mask(inference: InferenceConfig, bev: BEVConfig, radar: Any) -> Any | None:
    """The pixels published beside the cut under ``inference.keep_radar_radius``
    (:func:`near_radar` of the radar BEV ``radar``), None where it is off."""
    if not (inference.keep_radar and inference.keep_radar_radius):
        return None
    return near_radar(radar, inference.keep_radar_radius / bev.resolution)
