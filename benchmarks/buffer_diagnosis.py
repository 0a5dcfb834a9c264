"""Why the buffer hurts on real drives: the default model fed one drive frame's history in
ways that each isolate one cause, scored against the ground-removed LiDAR per buffer fill.

    .venv/bin/python benchmarks/buffer_diagnosis.py data/astyx/dataset_astyx_hires2019 \
        --frames 300:400 [--model M] [--out runs/buffer_diagnosis]

Variants (every one at the model's own operating point unless it says otherwise):
- ``buffer``: what the node does (the aggregate, the network and threshold of its fill);
- ``newest alone``: the newest frame only (network and threshold of one frame);
- ``buffer, 1-frame threshold``: the aggregate through the fill's network, decoded at the
  one-frame threshold (is it the threshold?);
- ``buffer as one frame``: the aggregate with every point's age set to 0 through the
  one-frame network and threshold (is it the buffer channels / the fill's network?);
- ``static buffer``: older frames' points moving over the ground (``|v_r compensated| >
  0.5 m/s``) dropped (is it dynamic objects?);
- ``static buffer as one frame``: both;
- ``unaligned buffer``: identity poses (how much does alignment matter?).
Writes OUT/diagnosis.md and OUT/per_frame.csv; prints the table.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from tqdm import tqdm

from radar_diffusion_ros.core.bev import rasterise
from radar_diffusion_ros.core.metrics import cloud_metrics
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.lab.per_frame import fill_table
from radar_diffusion_ros.runtime.enhancer import Enhancer
from radar_diffusion_ros.runtime.pipeline import in_bev_box, lidar_reference, radar_input_points

MOVING = 0.5  # m/s over the ground


def run_points(enh: Enhancer, pts: np.ndarray, height: float, frames: int, thr_frames: int):
    """The enhancer's path on given aggregated points, declared as ``frames`` frames, decoded
    at the threshold of ``thr_frames`` frames."""
    net = enh.select(frames, height)
    bev = net.bev_geometry(height)
    mu = rasterise(pts, bev)
    attrs = net._point_images(pts, bev) if net.uses_point_images else None
    s = net.settings
    h, occ = net.predict(mu, s, height, frames, attrs)
    thr = net.occupancy_threshold_for(height, s, thr_frames)
    out = net.compose(h, occ, thr, mu, height, net.inference_for(s), frames)
    points, _ = net.decode_with_confidence(out, occ, bev, s.threshold)
    return points


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset")
    ap.add_argument("--frames", default=None)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--model", default=None)
    ap.add_argument("--out", default="runs/buffer_diagnosis")
    args = ap.parse_args()
    enh = Enhancer.from_file(args.model, backend="torchscript")
    from radar_diffusion_ros.datasets import dataset_kind

    astyx = dataset_kind(args.dataset) == "astyx"
    ds = open_dataset(args.dataset, frames=args.frames, drives=astyx, num_frames=enh.num_frames)
    # View-of-Delft layouts (the simulator's too) record at 10 Hz
    stamp = ds.stamp if astyx else (lambda j: 0.1 * j)
    cfg = enh.config
    rows = []
    for i in tqdm(range(0, len(ds), args.every), desc="diagnosis", unit="frame"):
        frame = ds[i]
        hist = ds.history(i, enh.num_frames)
        n = len(hist)
        clouds, poses = [ds.radar(j) for j in hist], [ds.pose(j) for j in hist]
        h = frame.radar_height
        bev = cfg.bev.in_radar_frame(h)
        ref = lidar_reference(frame.lidar, frame.T_radar_lidar, bev, cfg.ground)
        agg = radar_input_points(clouds, poses, bev)  # with Doppler, for the static cut
        static = agg[(agg[:, 5] == 0) | ~(np.abs(agg[:, 4]) > MOVING)]
        flat = agg.copy()
        flat[:, 5] = 0
        flat_static = static.copy()
        flat_static[:, 5] = 0
        unaligned = radar_input_points(clouds, [np.eye(4)] * n, bev, attributes=enh.uses_attributes)
        newest = radar_input_points(clouds[-1:], poses[-1:], bev, attributes=enh.uses_attributes)
        age = np.array([frame_age for frame_age in (stamp(hist[-1]) - stamp(j) for j in hist)])
        ages_of = age[::-1][agg[:, 5].astype(int)] if n > 1 else np.zeros(len(agg))
        recent = flat_static[ages_of[(agg[:, 5] == 0) | ~(np.abs(agg[:, 4]) > MOVING)] <= 0.5]
        variants = {
            "buffer": run_points(enh, agg, h, n, n),
            "newest alone": run_points(enh, newest, h, 1, 1),
            "buffer, 1-frame threshold": run_points(enh, agg, h, n, 1),
            "buffer as one frame": run_points(enh, flat, h, 1, 1),
            "static buffer": run_points(enh, static, h, n, n),
            "static buffer as one frame": run_points(enh, flat_static, h, 1, 1),
            "static buffer as one frame, 0.5 s": run_points(enh, recent, h, 1, 1),
            "unaligned buffer": run_points(enh, unaligned, h, n, n),
            "raw radar (buffer)": agg[in_bev_box(agg, bev)],
            "raw radar (newest)": newest[in_bev_box(newest, bev)],
        }
        for name, pts in variants.items():
            m = cloud_metrics(pts[:, :3], ref[:, :3], dims=2)
            rows.append(
                {
                    "frame": frame.frame_id,
                    "fill": n,
                    "step_s": float(age[0] / (n - 1)) if n > 1 else 0.0,  # mean step
                    "method": name,
                    "points": len(pts),
                    "cd_2d": m["cd"],
                    "ucd_2d": m["ucd"],
                }
            )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with (out / "per_frame.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    table = fill_table(rows)
    steps = ""
    for lo, hi in ((0.0, 0.15), (0.15, 0.25), (0.25, 0.35), (0.35, 9.0)):
        group = [r for r in rows if r["fill"] > 1 and lo <= r["step_s"] < hi]
        if group:
            cells = [
                f"{m} {np.nanmean([r['cd_2d'] for r in group if r['method'] == m]):.3f} / "
                f"{np.nanmean([r['ucd_2d'] for r in group if r['method'] == m]):.3f}"
                for m in ("buffer", "newest alone")
            ]
            n_frames = len({r["frame"] for r in group})
            steps += f"- mean step {lo:g}-{hi:g} s ({n_frames} frames): " + "; ".join(cells) + "\n"
    pts = {m: np.mean([r["points"] for r in rows if r["method"] == m and r["fill"] > 1])
           for m in dict.fromkeys(r["method"] for r in rows)}  # fmt: skip
    text = (
        f"# Buffer diagnosis: {args.dataset} frames {args.frames} as drives\n\n"
        f"Model {args.model or 'default'}; 2D CD / UCD (m) per buffer fill.\n\n{table}\n\n"
        "Mean points on frames with 2+ in the buffer: "
        + ", ".join(f"{m} {v:.0f}" for m, v in pts.items())
        + "\n\nBy the buffer's mean step between frames (2+ in the buffer), CD / UCD:\n\n"
        + steps
    )
    (out / "diagnosis.md").write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
