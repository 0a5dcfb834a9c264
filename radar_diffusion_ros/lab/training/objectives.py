"""The training loss of each model kind, behind one call."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.sde import MeanRevertingSDE

__all__ = [
    "lidar_distance",
    "lidar_targets",
    "occupancy_loss",
    "occupancy_target",
    "precision_loss",
    "radarhd_loss",
    "soft_occupancy",
    "training_loss",
]


def _lidar_distances(x0: np.ndarray, resolution: float):
    """``(i, d)`` for each BEV i of ``x0`` (N, H, W) with LiDAR: d (H, W) the distance (m)
    from each pixel centre to its nearest occupied LiDAR pixel."""
    from scipy.ndimage import distance_transform_edt

    for i, bev in enumerate(x0):
        if bev.any():
            yield i, distance_transform_edt(bev == 0) * resolution


def lidar_targets(
    x0: np.ndarray, resolution: float, softness: float | None, cap: float | None
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(soft, distance)`` from one distance transform per BEV, each None where its
    argument is: :func:`soft_occupancy` at ``softness`` and :func:`lidar_distance` at
    ``cap`` (a run with both the soft target and the precision term needs both)."""
    soft = None if softness is None else np.zeros(x0.shape, dtype=np.float32)
    dist = None if cap is None else np.full(x0.shape, cap, dtype=np.float16)
    if soft is None and dist is None:
        return None, None
    for i, d in _lidar_distances(x0, resolution):
        if soft is not None:
            soft[i] = np.exp(-d / softness)
        if dist is not None:
            dist[i] = np.minimum(d, cap)
    return soft, dist


def soft_occupancy(x0: np.ndarray, resolution: float, softness: float) -> np.ndarray:
    """(N, H, W) float32 ``exp(-d / softness)``, d the distance (m) from each pixel centre to
    the nearest occupied LiDAR pixel of its BEV (1 on LiDAR, 0 where a BEV has none).

    A distance-aware target: CD and UCD charge a point by its distance to the LiDAR, so a
    pixel next to a LiDAR return is nearly as good as one on it; the BCE's calibrated output
    then ranks pixels by how close they are expected to be.
    """
    return lidar_targets(x0, resolution, softness, None)[0]


def lidar_distance(x0: np.ndarray, resolution: float, cap: float) -> np.ndarray:
    """(N, H, W) float16 distance (m) from each pixel centre to the nearest occupied LiDAR
    pixel of its BEV, capped at ``cap`` (``cap`` everywhere in a BEV without LiDAR)."""
    return lidar_targets(x0, resolution, None, cap)[1]


def precision_loss(logits: Tensor, distance: Tensor) -> Tensor:
    """Soft Chamfer precision: per image, the occupancy-weighted mean distance to the LiDAR,
    ``sum(p * d) / sum(p)`` (CD's prediction-to-reference half with soft membership),
    averaged over the batch. Its gradient on a pixel is ``(d - mean) / sum(p)``: pixels
    farther than the image's mean are pushed down, nearer ones up; the BCE sets the count."""
    p = torch.sigmoid(logits).flatten(1)
    d = distance.to(p).flatten(1)
    return ((p * d).sum(1) / p.sum(1).clamp_min(1.0)).mean()


def dilated_occupancy(x0: np.ndarray, dilations: np.ndarray) -> np.ndarray:
    """(N, H, W) uint8: :func:`occupancy_target` of BEV i at ``dilations[i]``; from the full
    BEVs, so LiDAR just outside a crop counts."""
    out = np.empty(x0.shape, np.uint8)
    for i, d in enumerate(dilations):
        bev = torch.from_numpy(np.ascontiguousarray(x0[i]))[None, None]
        out[i] = occupancy_target(bev, int(d))[0, 0].numpy()
    return out


def occupancy_target(x0: Tensor, dilation: int) -> Tensor:
    """1 where LiDAR occupies a pixel within ``dilation`` pixels (Chebyshev), else 0."""
    occ = (x0 > 0).float()
    if dilation <= 0:
        return occ
    k = 2 * dilation + 1
    return F.max_pool2d(occ, kernel_size=k, stride=1, padding=dilation)


def occupancy_loss(
    logits: Tensor, x0: Tensor, cfg: Config, soft: Tensor | None = None
) -> tuple[Tensor, float]:
    """BCE of the occupancy logits against the tolerant target (``soft`` when given, else the
    dilated LiDAR occupancy; calibrated probabilities: decoding picks the threshold on
    validation), and the predicted/target occupancy ratio."""
    target = occupancy_target(x0, cfg.loss.occupancy_dilation) if soft is None else soft
    pos_weight = torch.tensor(cfg.loss.occupancy_pos_weight, device=logits.device)
    bce = F.binary_cross_entropy_with_logits(logits, target, pos_weight=pos_weight)
    predicted = (logits.detach() > 0).float().sum()
    return bce, float(predicted / target.sum().clamp_min(1.0))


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
    soft_target: Tensor | None = None,
    distance: Tensor | None = None,
) -> tuple[Tensor, dict[str, float]]:
    """Loss and logged statistics (j_target, j_blank, occupancy_ratio) of one batch;
    ``soft_target`` is the occupancy head's distance-aware target when the config uses one,
    ``distance`` the (B, 1, H, W) :func:`lidar_distance` of the batch for
    ``loss.occupancy_precision_weight``."""
    if cfg.model.kind == "radarhd":
        return radarhd_loss(output, x0)
    from radar_diffusion_ros.core.losses import masked_objective, occupancy_ratio

    logits = None
    if cfg.model.occupancy_head:
        output, logits = output[:, :-1], output[:, -1:]
    loss, stats = masked_objective(sde, output, x_t, x0, mu, t, cfg.model.prediction, cfg.loss)
    # Count occupancy at the threshold inference decodes with, so the logged ratio is the
    # density the user will get (the loss module's default counts any non-zero grey level).
    x0_hat = sde.x0_from_output(output.detach(), x_t, mu, t, cfg.model.prediction)
    stats["occupancy_ratio"] = occupancy_ratio(x0_hat, x0, cfg.inference.threshold / 255.0)
    if logits is not None:
        bce, ratio = occupancy_loss(logits, x0, cfg, soft_target)
        loss = loss + cfg.loss.occupancy_weight * bce
        if cfg.loss.occupancy_precision_weight > 0:
            if distance is None:
                raise ValueError("loss.occupancy_precision_weight needs the batch's distance")
            precision = precision_loss(logits, distance)
            loss = loss + cfg.loss.occupancy_precision_weight * precision
            stats["precision_m"] = float(precision.detach())
        stats["loss"] = float(loss.detach())
        stats["j_blank"] = float(bce.detach())  # logged in the blank column: BCE decides blank
        stats["occupancy_ratio"] = ratio
    return loss, stats
