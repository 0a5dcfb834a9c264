"""Offline enhancement of datasets on disk (the file-format layer above the Enhancer)."""

from __future__ import annotations

import importlib.util
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.datasets.base import Dataset
from radar_diffusion_ros.io_utils import atomic_write_bytes
from radar_diffusion_ros.runtime.enhancer import Enhancer
from radar_diffusion_ros.runtime.pipeline import lidar_bev
from radar_diffusion_ros.viz import bev_panel, write_png

__all__ = ["enhance_dataset", "write_cloud_bin"]

log = logging.getLogger("radar_diffusion_ros.runtime.offline")


def write_cloud_bin(path: Path, points: np.ndarray) -> None:
    """float32 N x 4 .bin (x, y, z, value: the View-of-Delft layout, no confidence column),
    written under a temporary name and renamed."""
    atomic_write_bytes(path, np.ascontiguousarray(points, dtype=np.float32).tobytes())


def enhance_dataset(
    enhancer: Enhancer,
    dataset: Dataset,
    out_dir: str | Path,
    pngs: int = 4,
    limit: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Enhance every frame with a valid pose; write ``NNNNN.bin`` and a few PNGs."""
    from tqdm import tqdm

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = len(dataset) if limit is None else min(limit, len(dataset))
    png_at = set(np.linspace(0, n - 1, min(pngs, n)).round().astype(int).tolist()) if n else set()
    done = skipped = 0
    try:  # the LiDAR panel's ground removal is in the lab extra
        with_lidar = importlib.util.find_spec("pypatchworkpp") is not None
    except ImportError:
        with_lidar = False
    if not with_lidar:
        log.info("preview PNGs without the LiDAR panel: its ground removal is in the lab extra")
    t0 = time.perf_counter()
    bar = tqdm(range(n), desc="enhance", unit="frame", disable=not progress)
    for i in bar:
        frame = dataset[i]
        if frame.pose is None:
            log.warning("frame %s has no valid pose: skipped", frame.frame_id)
            skipped += 1
            continue
        hist = dataset.history(i, enhancer.num_frames)
        clouds, poses = [dataset.radar(j) for j in hist], [dataset.pose(j) for j in hist]
        res = enhancer.enhance(clouds, poses, frame.radar_height)
        write_cloud_bin(out / f"{frame.frame_id}.bin", res.points)
        done += 1
        if i in png_at:
            panels = [("radar", res.radar_bev), (f"enhanced ({enhancer.steps} steps)", res.bev)]
            if frame.lidar is not None and with_lidar:
                bev = enhancer.bev_geometry(frame.radar_height)
                ground = enhancer.config.ground
                panels.append(("LiDAR", lidar_bev(frame.lidar, frame.T_radar_lidar, bev, ground)))
            write_png(out / f"bev_{frame.frame_id}.png", bev_panel(panels))
        bar.set_postfix(fps=f"{done / max(time.perf_counter() - t0, 1e-9):.2f}")
    elapsed = time.perf_counter() - t0
    return {
        "frames": done,
        "skipped": skipped,
        "seconds": elapsed,
        "fps": done / max(elapsed, 1e-9),
    }
