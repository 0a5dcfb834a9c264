"""Where a model's Chamfer distance comes from, by range from the radar.

For every frame of a dataset the model runs as the node would. Its points are split by source:
the pixels that passed the occupancy cut ("model") and the radar's own pixels that
``inference.keep_radar`` added ("radar kept"). Per range band (2D, metres from the radar) the
script then prints, as frame means:
- the LiDAR reference points;
- the points of raw radar and of each source;
- their mean 2D distance to the nearest LiDAR point;
- the share of them more than 1 m from any;
- their part of P, the mean over a frame's published points in CD = (P + UCD) / 2.

    python benchmarks/range_breakdown.py data/sim5/val_high --history 5 --every 4
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np
import torch

from radar_diffusion_ros.core.bev import decode
from radar_diffusion_ros.core.generate import operating_point
from radar_diffusion_ros.core.metrics import nn_distances
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.lab.evaluation import reference_config
from radar_diffusion_ros.lab.training.pairs import with_history
from radar_diffusion_ros.runtime.enhancer import Enhancer
from radar_diffusion_ros.runtime.pipeline import in_bev_box, lidar_reference, radar_input_points


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dataset", help="a VoD-layout or Astyx folder with LiDAR")
    p.add_argument("--model", default=None, help="exported model (default: the shipped one)")
    p.add_argument("--frames", default=None, metavar="A:B", help="frame numbers A..B-1")
    p.add_argument("--history", type=int, default=5, help="radar frames per sample (at most)")
    p.add_argument("--every", type=int, default=1, help="every k-th frame")
    p.add_argument("--bands", type=float, nargs="+", default=[0, 10, 20, 30, 45], help="edges, m")
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    enh = Enhancer.from_file(args.model)
    cfg = with_history(reference_config(args.model), args.history, "--history")
    ds = open_dataset(args.dataset, frames=args.frames)
    edges = np.asarray(args.bands, dtype=float)
    rows = ("LiDAR", "raw radar", "model", "radar kept")
    # per row and band: points, summed distance, points > 1 m, share of P (sums over frames)
    acc = np.zeros((len(rows), len(edges) - 1, 4))
    frames = 0
    for i in range(0, len(ds), args.every):
        frame = ds[i]
        if frame.pose is None or frame.lidar is None:
            continue
        bev = cfg.bev.in_radar_frame(frame.radar_height)
        hist = ds.history(i, cfg.bev.num_frames)
        clouds, poses = [ds.radar(j) for j in hist], [ds.pose(j) for j in hist]
        ref = lidar_reference(frame.lidar, frame.T_radar_lidar, bev, cfg.ground)
        raw = radar_input_points(clouds, poses, bev, attributes=False)
        raw = raw[in_bev_box(raw, bev)]
        res = enh.enhance(clouds, poses, frame.radar_height)
        if len(ref) == 0 or len(res.points) == 0:
            continue
        frames += 1
        mount = enh.config.bev.radar_height if frame.radar_height is None else frame.radar_height
        near = enh.occupancy_threshold_for(frame.radar_height, None, len(clouds))
        thr, _ = operating_point(enh.config.inference, enh.config.bev, near, mount)
        source = np.zeros(res.bev_float.shape, np.float32)
        if res.occupancy is not None:  # 1: a radar pixel kept below the cut
            source = (res.occupancy < thr).astype(np.float32)
        pts = decode(res.bev_float, enh.bev_geometry(frame.radar_height), enh.threshold, source)
        clouds_by_row = {
            "LiDAR": (ref, None),
            "raw radar": (raw, None),
            "model": (pts[pts[:, 4] == 0], len(pts)),
            "radar kept": (pts[pts[:, 4] == 1], len(pts)),
        }
        for r, name in enumerate(rows):
            cloud, published = clouds_by_row[name]
            rng = np.hypot(cloud[:, 0], cloud[:, 1])
            d = nn_distances(cloud[:, :3], ref[:, :3], dims=2) if name != "LiDAR" else None
            for b in range(len(edges) - 1):
                m = (rng >= edges[b]) & (rng < edges[b + 1])
                acc[r, b, 0] += m.sum()
                if d is not None:
                    acc[r, b, 1] += d[m].sum()
                    acc[r, b, 2] += (d[m] > 1.0).sum()
                    total = published if published is not None else len(cloud)
                    acc[r, b, 3] += d[m].sum() / max(total, 1)
    print(f"{args.dataset}: {frames} frames, {args.history}-frame history, frame means")
    print("| source | " + " | ".join(f"{a:g}-{b:g} m" for a, b in itertools.pairwise(edges)) + " |")
    print("|---|" + "---|" * (len(edges) - 1))
    for r, name in enumerate(rows):
        cells = []
        for b in range(len(edges) - 1):
            n, dsum, far, share = acc[r, b]
            if name == "LiDAR":
                cells.append(f"{n / frames:.0f} pts")
            elif n == 0:
                cells.append("0 pts")
            else:
                cells.append(
                    f"{n / frames:.0f} pts, d {dsum / n:.2f} m, {100 * far / n:.0f} % > 1 m, "
                    f"P part {share / frames:.3f}"
                )
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
