"""`radar-diffusion vod2bag`: convert a View-of-Delft-layout dataset to a rosbag2."""

from __future__ import annotations

import argparse
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "vod2bag",
        help="convert a View-of-Delft-layout dataset to a rosbag2 (mcap or sqlite3)",
        description=(
            "Writes /radar/points and /lidar/points (sensor_msgs/PointCloud2, float32 fields), "
            "/odom (nav_msgs/Odometry, odom -> radar, from odomToCamera) and /tf_static "
            "(radar -> lidar). Frames are stamped at 10 Hz from their index, with a 5 s gap at "
            "each sequence break. OUT appears only once the bag is complete."
        ),
    )
    p.add_argument("vod_root", metavar="VOD_ROOT", help="dataset folder (VoD layout)")
    p.add_argument("out", metavar="OUT", help="output bag folder (must not exist)")
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="default mcap")
    p.add_argument("--split", default=None, help="ImageSets split name or file (default: all)")
    p.add_argument("--frames", default=None, metavar="A:B", help="index range, slice semantics")
    p.add_argument("--skip-bad", action="store_true", help="skip unreadable frames, report them")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag, parse_frames
    from radar_diffusion_ros.datasets.vod import VoDDataset

    dataset = VoDDataset(args.vod_root, split=args.split)
    summary = convert_vod_to_bag(
        dataset,
        args.out,
        storage=args.storage,
        frames=parse_frames(args.frames, len(dataset)),
        skip_bad=args.skip_bad,
        progress=not args.quiet,
    )
    counts = ", ".join(f"{t} {n}" for t, n in summary.messages.items())
    print(
        f"wrote {summary.frames} frames in {summary.sequences} sequence(s) to {summary.out} "
        f"({args.storage}): {counts}"
    )
    if summary.missing_pose:
        print(f"{summary.missing_pose} frame(s) without a pose have no /odom message")
    if summary.skipped:
        print(f"skipped {len(summary.skipped)} bad frame(s):", file=sys.stderr)
        for reason in summary.skipped:
            print(f"  {reason}", file=sys.stderr)
    return 0
