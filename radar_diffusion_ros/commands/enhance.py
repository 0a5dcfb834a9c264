"""`radar-diffusion enhance DATASET_DIR OUT_DIR`: enhance every frame of a dataset folder."""

from __future__ import annotations

import argparse

from radar_diffusion_ros.commands._model_args import add_model_arguments, enhancer_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "enhance",
        help="enhance a View-of-Delft or Astyx folder's radar into dense clouds (OUT/<id>.bin)",
        description="For each frame: aggregate the last num_frames radar scans of its "
        "sequence, sample the model, and write OUT_DIR/<frame id>.bin (float32 N x 4: x, y, z, "
        "value, radar frame), plus BEV comparison PNGs (radar | enhanced | LiDAR).",
    )
    p.add_argument(
        "dataset",
        help="View-of-Delft-layout folder (radar/training/...) or Astyx HiRes2019 folder "
        "(dataset.json, radar_6455/...), detected",
    )
    p.add_argument("out", help="output folder")
    add_model_arguments(p, seed_help="sampling seed (same seed, same output)")
    p.add_argument("--split", default=None, help="ImageSets split to use (default: all)")
    p.add_argument("--frames", default=None, metavar="A:B", help="frame numbers A..B-1 only")
    p.add_argument(
        "--radar-height",
        type=float,
        default=None,
        help="radar height above the ground in m (default: the dataset's calibration or mount)",
    )
    p.add_argument("--pngs", type=int, default=4, help="number of BEV comparison PNGs")
    p.add_argument("--limit", type=int, default=None, help="only the first N frames")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.datasets import open_dataset
    from radar_diffusion_ros.runtime.offline import enhance_dataset

    enh = enhancer_from_args(args)
    ds = open_dataset(
        args.dataset,
        frames=args.frames,
        split=args.split,
        radar_height=args.radar_height,
    )
    summary = enhance_dataset(enh, ds, args.out, pngs=args.pngs, limit=args.limit)
    print(
        f"enhanced {summary['frames']} frames ({summary['skipped']} skipped) with "
        f"{enh.steps} steps at {summary['fps']:.2f} frames/s -> {args.out}"
    )
    return 0
