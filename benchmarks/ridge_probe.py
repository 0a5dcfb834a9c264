"""Occupancy ridge thinning as a decode, against plain thresholding, as a table.

    python benchmarks/ridge_probe.py --model runs/cand/s6000.ts --dataset data/sim5/val_low \
        --every 8 --thresholds 0.03 0.06 0.1 0.15

The frames go through ``evaluate_dataset`` (the loop, the reference and the scoring of
``radar-diffusion evaluate``; each frame with its full radar history). The model samples
each frame once; its occupancy map is decoded at each threshold as it is, and after keeping
only pixels that are a maximum along at least one of 4 directions (a ridge). The probe
behind the "tried and dropped" line of docs/tuning/fast_2026-12-18.md.
"""

from __future__ import annotations

import argparse

import numpy as np
from _probe import per_frame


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
    from radar_diffusion_ros.datasets import open_dataset
    from radar_diffusion_ros.lab.evaluation import (
        Sample,
        evaluate_dataset,
        reference_config,
        summary_table,
    )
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
    if not enh.config.model.has_occupancy:
        raise SystemExit(f"{args.model}: the model has no occupancy output")
    enhanced = per_frame(lambda s: enh.enhance(s.clouds, s.poses, s.radar_height))

    def method(tau: float, thin: bool):
        def decode_at(s: Sample) -> np.ndarray:
            out = enhanced(s)
            occ = out.occupancy * ridge(out.occupancy) if thin else out.occupancy
            return decode(compose_bev(out.height, occ, tau), s.bev, threshold=1.0)

        return decode_at

    methods = {
        f"{name} p {tau:g}": method(tau, name == "ridge")
        for tau in args.thresholds
        for name in ("threshold", "ridge")
    }
    rows = evaluate_dataset(
        open_dataset(args.dataset), reference_config(args.model), methods, every=args.every
    )
    print(summary_table(rows, dims=(2,)))


if __name__ == "__main__":
    main()
