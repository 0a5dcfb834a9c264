"""Hysteresis on the occupancy cut: does dropping the weak connected blobs help?

Canny-style: of the pixels that pass the model's own occupancy cut (its operating point,
far-range ramp included), keep only the 8-connected components whose peak occupancy
reaches ``--highs``; the radar pixels ``inference.keep_radar`` adds stay. If the false
points were whole blobs the network is unsure of, this would lower CD at little UCD cost.
``high 0`` is the model as shipped. Every frame through ``evaluate_dataset``:

    python benchmarks/hysteresis_probe.py data/sim5/val_low --history 1 --every 4
"""

from __future__ import annotations

import numpy as np
from _probe import load_probe, per_frame, probe_parser
from scipy import ndimage

from radar_diffusion_ros.core.bev import decode
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.lab.evaluation import Sample, evaluate_dataset, summary_table


def main() -> None:
    p = probe_parser(__doc__)
    p.add_argument("--highs", type=float, nargs="+", default=[0.2, 0.3, 0.4, 0.5, 0.6])
    args = p.parse_args()
    enh, cfg = load_probe(args)

    @per_frame
    def shipped(s: Sample) -> tuple:
        res = enh.enhance(s.clouds, s.poses, s.radar_height)
        thr, _ = enh.operating_point_for(s.radar_height, len(s.clouds))
        return res, res.occupancy >= thr

    def row(high: float):
        def run(s: Sample) -> np.ndarray:
            res, cut = shipped(s)
            out = res.bev_float.copy()
            labels, n = ndimage.label(cut, structure=np.ones((3, 3)))
            if high > 0 and n:
                peak = ndimage.maximum(res.occupancy, labels, index=np.arange(1, n + 1))
                weak = np.concatenate([[np.inf], np.asarray(peak)])[labels] < high
                out[cut & weak] = 0
            return decode(out, enh.bev_geometry(s.radar_height), enh.threshold)

        return run

    methods = {f"high {h:g}": row(h) for h in [0.0, *args.highs]}
    ds = open_dataset(args.dataset, frames=args.frames)
    rows = evaluate_dataset(ds, cfg, methods, every=args.every)
    print(summary_table(rows, dims=(2,)))


if __name__ == "__main__":
    main()
