"""Distillation targets: a trained model's occupancy probability on training pairs.

A small network trained on few real frames with sparse LiDAR learns less than a larger one
that saw more; where ``train.teacher`` is set, the pairs of ``train.teacher_data`` take the
teacher's occupancy (one reverse step, a fixed seed, blank outside the FOV) as their
occupancy target instead of the LiDAR's, computed once per source before training.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.errors import ConfigError

__all__ = ["teacher_occupancy"]


def teacher_occupancy(
    teacher_path: str,
    cfg: Config,
    mu: np.ndarray,
    radar_height: np.ndarray,
    frames: np.ndarray,
    progress: bool = True,
) -> np.ndarray:
    """(N, H, W) float32: the teacher's occupancy probability for each uint8 radar BEV of
    ``mu`` at its mount and frame count. The teacher must rasterise the same BEV window."""
    from tqdm import tqdm

    from radar_diffusion_ros.core.bev import fov_image_mask
    from radar_diffusion_ros.core.generate import generate
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    teacher = Enhancer.from_file(teacher_path, backend="torchscript", self_check=False)
    tb, sb = teacher.config.bev, cfg.bev
    if replace(tb, num_frames=sb.num_frames) != sb:
        raise ConfigError(f"train.teacher {teacher_path}: its BEV window {tb} is not this run's")
    if not teacher.config.model.has_occupancy:
        raise ConfigError(f"train.teacher {teacher_path}: the model has no occupancy output")
    out = np.empty(mu.shape, np.float32)
    for i in tqdm(range(len(mu)), desc="teacher", unit="pair", disable=not progress):
        bev = sb.in_radar_frame(float(radar_height[i]))
        fov = torch.from_numpy(fov_image_mask(bev).astype(np.float32))[None, None]
        x = torch.from_numpy(np.ascontiguousarray(mu[i])).float().div_(255.0)[None, None]
        gen = torch.Generator().manual_seed(0)
        n = int(min(frames[i], teacher.config.bev.num_frames))
        _, occ = generate(
            teacher.net, teacher.sde, teacher.config, x, 1, gen, fov=fov,
            radar_height=float(radar_height[i]), frames=n,
        )  # fmt: skip
        assert occ is not None
        out[i] = occ[0, 0].numpy()
    return out
