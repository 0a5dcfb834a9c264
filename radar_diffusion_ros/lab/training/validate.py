"""Validation during training: sample a few held-out BEVs, compare the decoded clouds."""

from __future__ import annotations

import numpy as np
import torch

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.bev import decode, fov_image_mask
from radar_diffusion_ros.core.generate import generate_bev
from radar_diffusion_ros.core.metrics import cloud_metrics
from radar_diffusion_ros.core.sde import MeanRevertingSDE
from radar_diffusion_ros.lab.training.pairs import BEVPairs

__all__ = ["validate"]


def validate(
    net: torch.nn.Module,
    sde: MeanRevertingSDE,
    cfg: Config,
    pairs: BEVPairs,
    frames: int,
    steps: int,
    device: torch.device,
) -> dict[str, float]:
    """Mean 2D CD/UCD of the model and of raw radar against the LiDAR BEV's points.

    Uses the first ``frames`` pairs (evenly spread) and a fixed seed, so successive
    validations of one run are comparable. ``occupancy_ratio`` > 1 means over-filling.
    """
    net.eval()
    idx = np.linspace(0, len(pairs) - 1, min(frames, len(pairs))).round().astype(int)
    fov = torch.from_numpy(fov_image_mask(cfg.bev)).float().to(device)[None, None]
    # BEV pixels -> points; the mount only shifts z, which the 2D metrics ignore.
    bev = cfg.bev.in_radar_frame()
    gen = torch.Generator(device=device).manual_seed(0)
    sums: dict[str, list[float]] = {}
    for i in idx:
        mu = torch.from_numpy(pairs.mu[i]).float().div(255.0).to(device)[None, None]
        mount, n = float(pairs.radar_height[i]), int(pairs.frames[i])
        attrs = torch.from_numpy(pairs.attrs[i]).float().div(255.0).to(device)[None]
        out = generate_bev(
            net, sde, cfg, mu, steps, gen, fov=fov, radar_height=mount, frames=n, attributes=attrs
        )
        out = out[0, 0].cpu().numpy()
        ref = decode(pairs.x0[i], bev)
        pred = decode(out, bev, threshold=cfg.inference.threshold)
        raw = decode(pairs.mu[i], bev)
        for name, cloud in (("model", pred), ("radar", raw)):
            m = cloud_metrics(cloud[:, :3], ref[:, :3], dims=2)
            sums.setdefault(f"{name}_cd", []).append(m["cd"])
            sums.setdefault(f"{name}_ucd", []).append(m["ucd"])
        sums.setdefault("occupancy_ratio", []).append(len(pred) / max(len(ref), 1))
    return {k: float(np.nanmean(v)) for k, v in sums.items()}
