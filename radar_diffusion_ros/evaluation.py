"""Held-out evaluation: raw multi-frame radar and enhanced clouds against ground-removed LiDAR.

The reference of every frame is the LiDAR scan with its ground removed, moved into the radar
frame and cropped to the FOV and the BEV box; raw radar is cropped the same way, so both are
judged on the region a BEV can represent.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.metrics import cloud_metrics
from radar_diffusion_ros.datasets.base import Dataset
from radar_diffusion_ros.io_utils import atomic_path, save_figure
from radar_diffusion_ros.pipeline import in_bev_box, lidar_reference, radar_input_points

__all__ = ["METRICS", "evaluate_dataset", "summary_table", "write_cdf_plot", "write_csv"]

METRICS = ("cd", "mhd", "ucd", "umhd")

# A method maps (frame id, history clouds, poses), oldest first, to points in the radar frame
# (or to (points, seconds) when it reuses an earlier computation and knows its true cost).
Method = Callable[[str, list[np.ndarray], list[np.ndarray]], np.ndarray]


def evaluate_dataset(
    dataset: Dataset,
    cfg: Config,
    methods: dict[str, Method],
    limit: int | None = None,
    every: int = 1,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Per-frame rows: for every method and dims 2/3, the four metrics and the latency."""
    from tqdm import tqdm

    rows: list[dict[str, Any]] = []
    idx = [i for i in range(0, len(dataset), every)][:limit]
    for i in tqdm(idx, desc="evaluate", unit="frame", disable=not progress):
        frame = dataset[i]
        if frame.pose is None or frame.lidar is None:
            continue
        hist = dataset.history(i, cfg.bev.num_frames)
        clouds, poses = [dataset.radar(j) for j in hist], [dataset.pose(j) for j in hist]
        ref = lidar_reference(frame.lidar, frame.T_radar_lidar, cfg.bev, cfg.ground)
        raw = radar_input_points(clouds, poses, cfg.bev)
        outputs = {"radar": (raw[in_bev_box(raw, cfg.bev)], 0.0)}
        for name, method in methods.items():
            t0 = time.perf_counter()
            pts = method(frame.frame_id, clouds, poses)
            seconds = time.perf_counter() - t0
            if isinstance(pts, tuple):  # (points, seconds): a method that reuses a result
                pts, seconds = pts
            outputs[name] = (pts, seconds)
        for name, (pts, seconds) in outputs.items():
            row: dict[str, Any] = {"frame": frame.frame_id, "method": name, "points": len(pts)}
            row["latency_ms"] = seconds * 1000.0
            row["ref_points"] = len(ref)
            for dims in (2, 3):
                m = cloud_metrics(pts[:, :3], ref[:, :3], dims=dims)
                row.update({f"{k}_{dims}d": m[k] for k in METRICS})
            rows.append(row)
    return rows


def _mean(values: Sequence[float]) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else math.nan


def summary_table(rows: list[dict[str, Any]], dims: Sequence[int] = (2, 3)) -> str:
    """Markdown table: per method, mean metrics over the scored frames, points, latency."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    head = ["method"] + [f"{k.upper()} {d}D" for d in dims for k in METRICS]
    head += ["points", "latency ms (median)", "frames", "unscored"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in methods:
        rs = [r for r in rows if r["method"] == m]
        cells = [m] + [f"{_mean([r[f'{k}_{d}d'] for r in rs]):.3f}" for d in dims for k in METRICS]
        cells.append(f"{_mean([r['points'] for r in rs]):.0f}")
        lat = np.median([r["latency_ms"] for r in rs]) if rs else math.nan
        # Frames with an empty cloud have NaN metrics (core.metrics policy): counted, not averaged.
        unscored = sum(not math.isfinite(r["cd_2d"]) for r in rs)
        cells += [f"{lat:.1f}" if m != "radar" else "-", str(len(rs)), str(unscored)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(rows: list[dict[str, Any]], path: str | Path) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["frame"])
        writer.writeheader()
        writer.writerows(rows)
    return path


def write_cdf_plot(rows: list[dict[str, Any]], path: str | Path, dims: int = 2) -> Path:
    """Per-frame CDFs of CD and UCD for every method (lower and further left is better)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key in zip(axes, ("cd", "ucd"), strict=True):
        for m in dict.fromkeys(r["method"] for r in rows):
            v = np.sort([r[f"{key}_{dims}d"] for r in rows if r["method"] == m])
            v = v[np.isfinite(v)]
            ax.plot(v, np.arange(1, len(v) + 1) / max(len(v), 1), label=m)
        ax.set_xlabel(f"{key.upper()} {dims}D per frame (m)")
        ax.set_ylabel("fraction of frames")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    return path
