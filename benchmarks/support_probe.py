"""Two decodes that lean on the radar's own support, against the model's own, as a table.

    python benchmarks/support_probe.py ../shared/data/vod_example_set --history 1
    python benchmarks/support_probe.py data/sim5/val_low --history 5 --every 4

The frames go through ``evaluate_dataset`` (the loop, the reference and the classical rows
of ``radar-diffusion evaluate``); the shipped model (or ``--model``) samples each frame
once (x, y, z only: a model with RCS / Doppler inputs sees them as unknown), and its
height and occupancy are decoded
- as the model does (``own``);
- with the occupancy threshold raised by up to ``f`` times away from the radar's detections
  (``gate f``: 1 within ``--near`` m of an occupied radar pixel, ``f`` from ``--near`` +
  ``--span`` m on, linear in between);
- united with a k x k dilation of the radar's pixels where the occupancy reaches ``--floor``
  (``union k``), the classical row the model should never be worse than, as a base;
- that union with the model's own pixels cut at ``m`` times its threshold (``union k, m``,
  ``--raise m``): the dilation as the base, the model's most confident pixels added.
Probes behind the VoD lines of docs/tuning/steps_max_ranked_2026-12-22.md (not shipped).
"""

from __future__ import annotations

import cv2
import numpy as np
from _probe import load_probe, per_frame, probe_parser

from radar_diffusion_ros.core.bev import decode, rasterise
from radar_diffusion_ros.core.generate import compose_bev
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.lab.evaluation import (
    Sample,
    classical_methods,
    evaluate_dataset,
    summary_table,
)
from radar_diffusion_ros.runtime.pipeline import radar_input_points


def main() -> None:
    p = probe_parser(__doc__)
    p.add_argument("--gates", type=float, nargs="+", default=[2.0, 3.0], help="factors f")
    p.add_argument("--near", type=float, default=0.6, help="m: no raise this close")
    p.add_argument("--span", type=float, default=1.0, help="m: the ramp's length")
    p.add_argument("--unions", type=int, nargs="+", default=[5, 9], help="odd kernels, pixels")
    p.add_argument("--floor", type=float, default=0.03, help="occupancy a grown pixel needs")
    p.add_argument(
        "--raise",
        dest="raises",
        type=float,
        nargs="*",
        default=[],
        help="threshold factors m of the model's own pixels in 'union k, m' (default none)",
    )
    args = p.parse_args()
    enh, cfg = load_probe(args)
    if not enh.config.model.has_occupancy:
        raise SystemExit("the model has no occupancy output")

    @per_frame
    def decodes(s: Sample) -> dict[str, np.ndarray]:
        bev = enh.bev_geometry(s.radar_height)
        mu = rasterise(radar_input_points(s.clouds, s.poses, bev), bev)
        frames = min(len(s.clouds), enh.num_frames)
        height, occ = enh.predict(mu, None, s.radar_height, frames, None)
        thr, floor = enh.operating_point_for(s.radar_height, frames)
        radar = mu.astype(np.float32) / 255.0
        own = compose_bev(height, occ, thr, radar, floor)
        metres = (bev.x_range[1] - bev.x_range[0]) / mu.shape[0]
        d = cv2.distanceTransform((mu == 0).astype(np.uint8), cv2.DIST_L2, 5) * metres
        ramp = np.clip((d - args.near) / args.span, 0.0, 1.0)
        out = {"own": own}
        for f in args.gates:
            gated = compose_bev(height, occ, np.asarray(thr) * (1 + (f - 1) * ramp), radar, floor)
            out[f"gate {f:g}"] = gated
        for k in args.unions:
            grown = cv2.dilate(radar, np.ones((k, k), np.uint8))
            for m in [1.0, *args.raises]:
                mine = (
                    own if m == 1.0 else compose_bev(height, occ, np.asarray(thr) * m, radar, floor)
                )
                extra = np.where((mine == 0) & (grown > 0) & (occ >= args.floor), grown, 0.0)
                name = f"union {k}" if m == 1.0 else f"union {k}, {m:g}"
                out[name] = np.where(mine > 0, mine, extra).astype(np.float32)
        return {k: decode(v, bev, enh.threshold) for k, v in out.items()}

    unions = [
        f"union {k}" if m == 1.0 else f"union {k}, {m:g}"
        for k in args.unions
        for m in [1.0, *args.raises]
    ]
    names = ["own"] + [f"gate {f:g}" for f in args.gates] + unions
    methods = {n: (lambda s, n=n: decodes(s)[n]) for n in names}
    methods.update(classical_methods())
    ds = open_dataset(args.dataset, frames=args.frames)
    rows = evaluate_dataset(ds, cfg, methods, every=args.every)
    print(f"{args.dataset}: {args.history}-frame history")
    print(summary_table(rows, dims=(2,)))


if __name__ == "__main__":
    main()
