"""The paper's training objective (section III-D).

``J = J_target + w * J_blank`` with masks from the LiDAR BEV x0: ``M = [x0 > 0]`` (target
pixels) and ``Mbar = [x0 == 0]`` (blank pixels), each part a masked L1. ``objective =
"original"`` is the unmasked L1 of IR-SDE's matching loss. What the L1 compares
(``LossConfig.space``):

- ``reverse_state`` (the paper): the network's reversed state, one drift-only reverse SDE
  step from x_t with the score derived from its output, against the optimal reverse state
  ``x*_{t-1}(x_t, x0)``;
- ``x0``: the network's x0 estimate against x0.

Normalisation (``LossConfig.normalize``): ``pixels`` divides each masked sum by the number of
pixels in the batch (so w = 1 equals the unmasked L1); ``mask`` divides each by its own mask's
pixel count, pooled over the batch (so a crop with a handful of target pixels does not get the
weight of a dense one), a count of zero giving a zero term.
"""

from __future__ import annotations

from torch import Tensor

from radar_diffusion_ros.config import LossConfig
from radar_diffusion_ros.core.sde import MeanRevertingSDE

__all__ = ["OCCUPANCY_THRESHOLD", "masked_objective", "masks", "occupancy_ratio"]

OCCUPANCY_THRESHOLD = 0.5 / 255.0
"""A predicted pixel counts as occupied above half a grey level (targets are >= 1 grey level)."""


def masks(x0: Tensor) -> tuple[Tensor, Tensor]:
    """``(M, Mbar)`` as float tensors: ``M = [x0 > 0]`` target pixels, ``Mbar = [x0 == 0]``."""
    return (x0 > 0).to(x0.dtype), (x0 == 0).to(x0.dtype)


def occupancy_ratio(x0_hat: Tensor, x0: Tensor, threshold: float = OCCUPANCY_THRESHOLD) -> float:
    """Occupied pixels of x0_hat (``> threshold``) over occupied pixels of x0 (``> 0``).

    ~1 is the right density; -> 0 means collapse to blank images, >> 1 to filled ones. With
    no occupied pixel in x0 the denominator is taken as 1.
    """
    pred = (x0_hat.detach() > threshold).sum()
    ref = (x0 > 0).sum().clamp_min(1)
    return float(pred) / float(ref)


def masked_objective(
    sde: MeanRevertingSDE,
    out: Tensor,
    x_t: Tensor,
    x0: Tensor,
    mu: Tensor,
    t: Tensor,
    prediction: str,
    cfg: LossConfig,
) -> tuple[Tensor, dict[str, float]]:
    """The loss of one batch and its statistics.

    ``out`` is the raw network output for ``x_t = sde.q_sample(x0, mu, t, noise)`` in the
    parameterisation ``prediction``. The loss is computed in float32 (whatever autocast gave
    ``out``). Stats (floats): ``loss``, ``j_target``, ``j_blank`` (as normalised by
    ``cfg.normalize``, also logged for ``original``), ``target_fraction`` (share of target
    pixels) and ``occupancy_ratio`` (see ``occupancy_ratio``).
    """
    out = out.float()
    x_t, x0, mu = x_t.float(), x0.float(), mu.float()
    x0_hat = sde.x0_from_output(out, x_t, mu, t, prediction)
    if cfg.space == "reverse_state":
        score = sde.score_from_output(out, x_t, mu, t, prediction)
        pred = sde.reverse_sde_step(x_t, score, mu, t, noise=None)
        target = sde.optimal_reverse_state(x_t, x0, mu, t)
    else:
        pred, target = x0_hat, x0
    err = (pred - target).abs()
    m, mbar = masks(x0)
    sum_target = (m * err).sum()
    sum_blank = (mbar * err).sum()
    if cfg.normalize == "pixels":
        j_target = sum_target / err.numel()
        j_blank = sum_blank / err.numel()
    else:
        j_target = sum_target / m.sum().clamp_min(1.0)
        j_blank = sum_blank / mbar.sum().clamp_min(1.0)
    loss = err.mean() if cfg.objective == "original" else j_target + cfg.w * j_blank
    stats = {
        "loss": float(loss.detach()),
        "j_target": float(j_target.detach()),
        "j_blank": float(j_blank.detach()),
        "target_fraction": float(m.mean()),
        "occupancy_ratio": occupancy_ratio(x0_hat, x0),
    }
    return loss, stats
