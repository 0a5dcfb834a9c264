"""Small synthetic BEV pairs and configs shared by the training/export/enhancer tests."""

from __future__ import annotations

import numpy as np

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.lab.training.pairs import BEVPairs

TINY_NET = {"preset": "custom", "nf": 8, "ch_mult": [1, 2], "num_res_blocks": 1, "attention": False}
SMALL_BEV = {"x_range": [0, 7.5], "y_range": [-3.75, 3.75]}  # 64 x 64 pixels


def synthetic_pairs(n: int, seed: int = 0, size: int = 64) -> BEVPairs:
    """LiDAR-like boxes (x0) and a sparse, partly missing radar view of them (mu)."""
    rng = np.random.default_rng(seed)
    mus, x0s = [], []
    for _ in range(n):
        x0 = np.zeros((size, size), np.uint8)
        for _ in range(4):
            r, c = rng.integers(4, size - 10, 2)
            x0[r : r + 6, c : c + 3] = rng.integers(60, 200)
        mu = np.where(rng.random((size, size)) < 0.25, x0, 0).astype(np.uint8)
        mus.append(mu)
        x0s.append(x0)
    return BEVPairs(np.stack(mus), np.stack(x0s), [f"{i:05d}" for i in range(n)])


def small_config(out_dir: str, **train) -> Config:
    base = {
        "out_dir": out_dir,
        "crop": 32,
        "batch_size": 4,
        "lr": 1e-3,
        "iterations": 40,
        "log_every": 10,
        "ckpt_every": 20,
        "val_every": 1000,
        "val_frames": 2,
        "bf16": False,
    }
    base.update(train)
    return Config.from_dict(
        {
            "bev": SMALL_BEV,
            "model": TINY_NET,
            "loss": {"space": "x0"},
            "train": base,
            "inference": {"steps": 2},
        }
    )
