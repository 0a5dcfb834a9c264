"""The training loss of each model kind, behind one call."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.sde import MeanRevertingSDE

__all__ = ["radarhd_loss", "training_loss"]


def radarhd_loss(output: Tensor, x0: Tensor) -> tuple[Tensor, dict[str, float]]:
    """RadarHD's 0.9 BCE + 0.1 Dice on occupancy, plus L1 on height where LiDAR has points.

    ``output`` is (B, 2, H, W): occupancy logits and height in [0, 1].
    """
    occ = (x0 > 0).float()
    logits, height = output[:, :1], output[:, 1:2]
    bce = F.binary_cross_entropy_with_logits(logits, occ)
    prob = torch.sigmoid(logits)
    dice = 1 - (2 * (prob * occ).sum() + 1) / (prob.sum() + occ.sum() + 1)
    l1 = (occ * (height - x0).abs()).sum() / occ.sum().clamp_min(1)
    loss = 0.9 * bce + 0.1 * dice + l1
    ratio = ((prob > 0.5).float().sum() / occ.sum().clamp_min(1)).item()
    return loss, {"j_target": l1.item(), "j_blank": bce.item(), "occupancy_ratio": ratio}


def training_loss(
    cfg: Config,
    sde: MeanRevertingSDE,
    output: Tensor,
    x_t: Tensor,
    x0: Tensor,
    mu: Tensor,
    t: Tensor,
    noise: Tensor,
) -> tuple[Tensor, dict[str, float]]:
    """Loss and logged statistics (j_target, j_blank, occupancy_ratio) of one batch."""
    if cfg.model.kind == "radarhd":
        return radarhd_loss(output, x0)
    from radar_diffusion_ros.core.losses import masked_objective, occupancy_ratio

    loss, stats = masked_objective(sde, output, x_t, x0, mu, t, cfg.model.prediction, cfg.loss)
    # Count occupancy at the threshold inference decodes with, so the logged ratio is the
    # density the user will get (the loss module's default counts any non-zero grey level).
    x0_hat = sde.x0_from_output(output.detach(), x_t, mu, t, cfg.model.prediction)
    stats["occupancy_ratio"] = occupancy_ratio(x0_hat, x0, cfg.inference.threshold / 255.0)
    return loss, stats
