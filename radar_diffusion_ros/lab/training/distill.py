"""Distillation targets: a trained model's occupancy probability on training pairs.

A small network trained on few real frames with sparse LiDAR learns less than a larger one
that saw more; where ``train.teacher`` is set, the pairs of ``train.teacher_data`` take the
teacher's occupancy (``Enhancer.predict``: one reverse step, seed 0, blank outside the FOV)
as their occupancy target instead of the LiDAR's, computed once per source before training.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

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
    attrs: np.ndarray | None = None,
) -> np.ndarray:
    """(N, H, W) float32: the teacher's occupancy probability for each uint8 radar BEV of
    ``mu`` at its mount and frame count (and ``attrs``, its RCS/Doppler images, for a teacher
    that reads them). The teacher must rasterise the same BEV window."""
    from tqdm import tqdm

    from radar_diffusion_ros.runtime.enhancer import Enhancer

    # The Enhancer's own path: its FOV mask, seed 0 and fp32 TorchScript, one step.
    teacher = Enhancer.from_file(teacher_path, backend="torchscript", self_check=False, steps=1)
    tb, sb = teacher.config.bev, cfg.bev
    if replace(tb, num_frames=sb.num_frames) != sb:
        raise ConfigError(f"train.teacher {teacher_path}: its BEV window {tb} is not this run's")
    if not teacher.config.model.has_occupancy:
        raise ConfigError(f"train.teacher {teacher_path}: the model has no occupancy output")
    out = np.empty(mu.shape, np.float32)
    for i in tqdm(range(len(mu)), desc="teacher", unit="pair", disable=not progress):
        n = int(min(frames[i], teacher.num_frames))
        a = None if attrs is None else attrs[i]
        _, occ = teacher.predict(mu[i], radar_height=float(radar_height[i]), frames=n, attributes=a)
        assert occ is not None
        out[i] = occ
    return out
