"""How well a 5-frame radar pixel's ``hits`` predict that it lies on a surface.

    python benchmarks/buffer_hits_probe.py data/sim5/val_low [--every 8] [--config FILE]

For every radar pixel of a full buffer (the node's input, ``runtime.pipeline.radar_inputs``):
its ``hits`` value (buffer frames with a detection in its 3 x 3 neighbourhood,
``core.attributes``) and how many radar pixels its 5 x 5 neighbourhood holds (what the
5-frame BEV already shows), against its distance to the nearest ground-removed LiDAR point
(2D). One line per (density bin, hits): pixels, share within 0.25 m, median distance. If
the share still climbs with hits inside one density bin, the channel tells the network
something the BEV alone does not.
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np
from scipy.spatial import cKDTree

from radar_diffusion_ros.config_file import load_config
from radar_diffusion_ros.core.attributes import BUFFER_SCALE
from radar_diffusion_ros.core.bev import POINT_CHANNELS, _pixel_centres, fov_image_mask
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.runtime.pipeline import lidar_reference, radar_inputs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("--every", type=int, default=8, help="score every N-th frame")
    ap.add_argument("--config", default="config/train_fast_buffer.yaml")
    args = ap.parse_args()
    cfg = load_config(args.config)  # its BEV geometry and ground removal
    ds = open_dataset(args.dataset)
    within: dict[tuple[int, int], list[float]] = {}
    for i in range(0, len(ds), args.every):
        hist = ds.history(i, cfg.bev.num_frames)
        if len(hist) < cfg.bev.num_frames:
            continue  # full buffers only
        frame = ds[i]
        bev = cfg.bev.in_radar_frame(frame.radar_height)
        mu, images = radar_inputs([ds.radar(j) for j in hist], [ds.pose(j) for j in hist], bev)
        hits = np.rint(images[POINT_CHANNELS.index("hits")] / 255.0 * BUFFER_SCALE).astype(int)
        occupied = (mu > 0) & fov_image_mask(bev)
        density = cv2.filter2D(
            occupied.astype(np.float32),
            -1,
            np.ones((5, 5), np.float32),
            borderType=cv2.BORDER_CONSTANT,
        )
        ref = lidar_reference(frame.lidar, frame.T_radar_lidar, bev, cfg.ground)
        x, y = _pixel_centres(bev)
        r, c = np.nonzero(occupied)
        dist, _ = cKDTree(ref[:, :2]).query(np.column_stack([x[r, c], y[r, c]]))
        bins = np.minimum(density[r, c], 9).astype(int) // 3
        for dens, h, d in zip(bins, hits[r, c], dist, strict=True):
            within.setdefault((int(dens), int(h)), []).append(float(d))
            within.setdefault((4, int(h)), []).append(float(d))  # every density
    print("| radar pixels in 5x5 | hits | pixels | within 0.25 m | median distance (m) |")
    print("|---|---|---|---|---|")
    names = {0: "1-2", 1: "3-5", 2: "6-8", 3: ">= 9", 4: "any"}
    for (dens, h), d in sorted(within.items()):
        d = np.asarray(d)
        print(f"| {names[dens]} | {h} | {len(d)} | {np.mean(d < 0.25):.2f} | {np.median(d):.2f} |")


if __name__ == "__main__":
    main()
