"""Where the simulator's RCS rank gap comes from: the mean RCS rank of each kind of radar
point, near (<= 0.5 m, 2D) and far (> 2 m) from the ground-removed LiDAR reference.

In-memory frames of one sensor profile (``iter_frames``), each cropped to the product's
ground-referenced window at its own mount, as ``radar-diffusion realism`` crops them; the
rank is within the frame (0..1), as in ``core.realism``'s ``rcs_rank_gap``. Far direct
returns are split by the class of their scatterer.

    python benchmarks/rcs_by_kind.py --profile vod --frames 40 --clips 20 --seed 19
"""

from __future__ import annotations

import argparse
import dataclasses
from collections import defaultdict

import numpy as np

from radar_diffusion_ros.config import BEVConfig, GroundConfig
from radar_diffusion_ros.core.attributes import rcs_rank
from radar_diffusion_ros.core.metrics import nn_distances
from radar_diffusion_ros.lab.simulator import SimConfig, iter_frames
from radar_diffusion_ros.lab.simulator.labels import CLASS_NAMES, DIRECT, RADAR_KIND_NAMES
from radar_diffusion_ros.runtime.pipeline import in_bev_box, lidar_reference


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--profile", choices=("vod", "astyx"), default="vod")
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--clips", type=int, default=20)
    p.add_argument("--seed", type=int, default=19)
    args = p.parse_args()
    cfg = SimConfig()
    share = 1.0 if args.profile == "astyx" else 0.0
    cfg = dataclasses.replace(cfg, sensors=dataclasses.replace(cfg.sensors, astyx_share=share))
    window = BEVConfig(z_reference="ground", z_range=(-0.3, 2.2), gamma=-0.3)
    ranks: dict[tuple[str, str], list[float]] = defaultdict(list)
    for f in iter_frames(args.frames, seed=args.seed, clips=args.clips, config=cfg):
        bev = window.in_radar_frame(f.radar_height)
        ref = lidar_reference(f.lidar, f.T_radar_lidar, bev, GroundConfig())
        box = in_bev_box(f.radar, bev)
        pts, kind, label = f.radar[box], f.radar_kind[box], f.radar_label[box]
        if len(pts) == 0 or len(ref) == 0:
            continue
        d = nn_distances(pts[:, :3], ref[:, :3], dims=2)
        rank = rcs_rank(pts[:, 3].astype(np.float64))
        for where, sel in (("near", d <= 0.5), ("far", d > 2.0)):
            for i in np.nonzero(sel)[0]:
                ranks[(where, RADAR_KIND_NAMES[kind[i]])].append(rank[i])
                if where == "far" and kind[i] == DIRECT:
                    ranks[("far direct", CLASS_NAMES[label[i]])].append(rank[i])
    print(f"{args.profile} profile, {args.frames} frames, {args.clips} clips, seed {args.seed}")
    print("| where | kind or class | points | mean RCS rank |")
    print("|---|---|---|---|")
    for (where, what), r in sorted(ranks.items()):
        print(f"| {where} | {what} | {len(r)} | {np.mean(r):.3f} |")


if __name__ == "__main__":
    main()
