"""Occupancy ridge thinning as a decode, against plain thresholding, as JSON.

    python benchmarks/ridge_probe.py --model runs/cand/s6000.ts --dataset data/sim5/val_low \
        --every 8 --thresholds 0.03 0.06 0.1 0.15

For each frame (its full radar history), the model's occupancy map is decoded at each
threshold as it is, and after keeping only pixels that are a maximum along at least one of 4
directions (a ridge), and both are scored like ``evaluate`` (2D CD / UCD against the
ground-removed LiDAR). The probe behind the "tried and dropped" line of
docs/tuning/fast_2026-12-18.md.
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def ridge(p: np.ndarray) -> np.ndarray:
    """Pixels at least as high as both neighbours along one of the 4 directions."""
    padded = np.pad(p, 1, mode="edge")
    h, w = p.shape
    keep = np.zeros(p.shape, bool)
    for (a, b), (c, d) in (((0, 1), (2, 1)), ((1, 0), (1, 2)), ((0, 0), (2, 2)), ((0, 2), (2, 0))):
        keep |= (p >= padded[a : a + h, b : b + w]) & (p >= padded[c : c + h, d : d + w])
    return keep


def main() -> None:
    import torch

    from radar_diffusion_ros.core.bev import decode
    from radar_diffusion_ros.core.generate import compose_bev
    from radar_diffusion_ros.core.metrics import cloud_metrics
    from radar_diffusion_ros.datasets import open_dataset
    from radar_diffusion_ros.lab.evaluation import lidar_reference
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--dataset", required=True)
    ap.add_argument("--every", type=int, default=8)
    ap.add_argument("--thresholds", type=float, nargs="+", default=[0.03, 0.06, 0.1, 0.15])
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    enh = Enhancer.from_file(args.model)
    cfg = enh.config
    ds = open_dataset(args.dataset)
    scores: dict[str, list[tuple[float, float, int]]] = {}
    for i in range(0, len(ds), args.every):
        frame = ds[i]
        if frame.pose is None or frame.lidar is None:
            continue
        bev = cfg.bev.in_radar_frame(frame.radar_height)
        hist = ds.history(i, cfg.bev.num_frames)
        out = enh.enhance([ds.radar(j) for j in hist], [ds.pose(j) for j in hist],
                          radar_height=frame.radar_height)  # fmt: skip
        if out.occupancy is None:
            raise SystemExit(f"{args.model}: the model has no occupancy output")
        ref = lidar_reference(frame.lidar, frame.T_radar_lidar, bev, cfg.ground)
        thinned = out.occupancy * ridge(out.occupancy)
        for tau in args.thresholds:
            for name, occ in (("threshold", out.occupancy), ("ridge", thinned)):
                pts = decode(compose_bev(out.height, occ, tau), bev, threshold=1.0)
                m = cloud_metrics(pts[:, :3], ref[:, :3], dims=2)
                scores.setdefault(f"{name} p {tau:g}", []).append((m["cd"], m["ucd"], len(pts)))
    rows = {
        k: {"cd": float(np.nanmean(a[:, 0])), "ucd": float(np.nanmean(a[:, 1])),
            "points": float(a[:, 2].mean()), "frames": len(a)}
        for k, a in ((k, np.array(v)) for k, v in scores.items())
    }  # fmt: skip
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
