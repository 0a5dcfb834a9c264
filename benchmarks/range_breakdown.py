"""Where a model's Chamfer distance comes from, by range from the radar.

The frames go through ``evaluate_dataset`` (the loop, the reference and the raw radar row
of ``radar-diffusion evaluate``), with the model run as the node would. Its points are split
by source: the pixels that passed the occupancy cut ("model") and the radar's own pixels
that ``inference.keep_radar`` added ("radar kept"). Per range band (2D, metres from the
radar) the script prints, as frame means:
- the LiDAR reference points;
- the points of raw radar and of each source;
- their mean 2D distance to the nearest LiDAR point;
- the share of them more than 1 m from any;
- their part of P, the mean over a frame's published points in CD = (P + UCD) / 2.

    python benchmarks/range_breakdown.py data/sim5/val_high --history 5 --every 4
"""

from __future__ import annotations

import itertools

import numpy as np
from _probe import load_probe, probe_parser

from radar_diffusion_ros.core.bev import decode
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.lab.evaluation import Sample, evaluate_dataset

ROWS = ("LiDAR", "raw radar", "model", "radar kept")


def main() -> None:
    p = probe_parser(__doc__)
    p.add_argument("--bands", type=float, nargs="+", default=[0, 10, 20, 30, 45], help="edges, m")
    args = p.parse_args()
    enh, cfg = load_probe(args)
    edges = np.asarray(args.bands, dtype=float)

    def model(s: Sample) -> np.ndarray:
        """The node's cloud, with a fifth column: 1 for a radar pixel kept below the cut."""
        res = enh.enhance(s.clouds, s.poses, s.radar_height)
        source = np.zeros(res.bev_float.shape, np.float32)
        if res.occupancy is not None:
            thr, _ = enh.operating_point_for(s.radar_height, len(s.clouds))
            source = (res.occupancy < thr).astype(np.float32)
        return decode(res.bev_float, enh.bev_geometry(s.radar_height), enh.threshold, source)

    # per row and band: points, summed distance, points > 1 m, share of P (sums over frames)
    acc = np.zeros((len(ROWS), len(edges) - 1, 4))
    scored: set[str] = set()

    def observe(frame_id: str, method: str, pts: np.ndarray, ref: np.ndarray, d: np.ndarray):
        if len(ref) == 0 or len(pts) == 0:
            return
        if method == "radar":
            scored.add(frame_id)
            parts = {"LiDAR": (ref, None), "raw radar": (pts, d)}
        else:
            kept = pts[:, 4] == 1
            parts = {"model": (pts[~kept], d[~kept]), "radar kept": (pts[kept], d[kept])}
        for name, (cloud, dist) in parts.items():
            r = ROWS.index(name)
            rng = np.hypot(cloud[:, 0], cloud[:, 1])
            for b in range(len(edges) - 1):
                m = (rng >= edges[b]) & (rng < edges[b + 1])
                acc[r, b, 0] += m.sum()
                if dist is not None:
                    acc[r, b, 1] += dist[m].sum()
                    acc[r, b, 2] += (dist[m] > 1.0).sum()
                    acc[r, b, 3] += dist[m].sum() / len(pts)

    ds = open_dataset(args.dataset, frames=args.frames)
    evaluate_dataset(ds, cfg, {"model": model}, every=args.every, observe=observe)
    frames = len(scored)
    print(f"{args.dataset}: {frames} frames, {args.history}-frame history, frame means")
    bands = " | ".join(f"{a:g}-{b:g} m" for a, b in itertools.pairwise(edges))
    print(f"| source | {bands} |")
    print("|---|" + "---|" * (len(edges) - 1))
    for r, name in enumerate(ROWS):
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
