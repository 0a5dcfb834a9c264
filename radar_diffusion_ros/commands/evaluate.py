"""`radar-diffusion evaluate`: raw radar vs enhanced clouds against ground-removed LiDAR."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="CD/MHD/UCD/UMHD (2D, 3D) of raw radar and enhanced clouds on a VoD-layout folder",
        description="Reference: LiDAR with ground removed, in the radar frame, cropped to the "
        "FOV and BEV box. Compares raw num_frames radar with a model run here at one or more "
        "step counts (--model/--steps) and/or with an `enhance` output folder (--enhanced). "
        "Writes per_frame.csv, summary.md and cdf_2d.png into --out.",
    )
    p.add_argument("--dataset", required=True, help="VoD-layout folder with LiDAR")
    p.add_argument("--model", default=None, help="exported model (default: the shipped one)")
    p.add_argument("--steps", type=int, nargs="*", default=None, help="step counts to evaluate")
    p.add_argument(
        "--thresholds",
        type=float,
        nargs="*",
        default=None,
        help="output grey thresholds to evaluate (default: the model's); tune on validation data",
    )
    p.add_argument("--enhanced", default=None, help="folder of NNNNN.bin from `enhance`")
    p.add_argument("--no-model", action="store_true", help="only raw radar (and --enhanced)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split", default=None)
    p.add_argument("--limit", type=int, default=None, help="at most N frames")
    p.add_argument("--every", type=int, default=1, help="use every k-th frame")
    p.add_argument("--threads", type=int, default=None, help="torch threads")
    p.add_argument("--out", default="eval_output", help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    import numpy as np
    import torch

    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.datasets.vod import VoDDataset, load_lidar_bin
    from radar_diffusion_ros.enhancer import Enhancer
    from radar_diffusion_ros.evaluation import (
        evaluate_dataset,
        summary_table,
        write_cdf_plot,
        write_csv,
    )

    if args.threads:
        torch.set_num_threads(args.threads)
    methods = {}
    cfg = Config()
    if not args.no_model:
        enh = Enhancer.from_file(args.model, seed=args.seed)
        cfg = enh.config
        thresholds = args.thresholds or [enh.threshold]
        for steps in args.steps or [enh.steps]:
            for thr in thresholds:

                def run_model(_fid, clouds, poses, steps=steps, thr=thr):
                    enh.steps, enh.threshold = steps, thr
                    return enh.enhance(clouds, poses).points

                label = "model" if cfg.model.kind == "radarhd" else f"model {steps} steps"
                if len(thresholds) > 1:
                    label += f" thr {thr:g}"
                methods[label] = run_model
    if args.enhanced:
        folder = Path(args.enhanced)

        def read_enhanced(fid, _clouds, _poses):
            path = folder / f"{fid}.bin"
            return load_lidar_bin(path) if path.is_file() else np.zeros((0, 4), np.float32)

        methods["enhanced (folder)"] = read_enhanced
    ds = VoDDataset(args.dataset, split=args.split)
    rows = evaluate_dataset(ds, cfg, methods, limit=args.limit, every=args.every)
    out = Path(args.out)
    write_csv(rows, out / "per_frame.csv")
    table = summary_table(rows)
    (out / "summary.md").write_text(
        f"# Evaluation of {args.dataset}\n\nMeans over frames; distances in metres.\n\n{table}\n"
    )
    write_cdf_plot(rows, out / "cdf_2d.png")
    print(table)
    print(f"wrote {out}/per_frame.csv, summary.md, cdf_2d.png")
    return 0
