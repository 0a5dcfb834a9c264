"""`radar-diffusion astyx2bag`: the real drives of Astyx HiRes2019 as a rosbag2."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "astyx2bag",
        help="convert the drive runs of an Astyx HiRes2019 folder to a rosbag2 (mcap or sqlite3)",
        description=(
            "Writes the runs of 2+ frames of the selection (`radar-diffusion drives` reports "
            "them: LiDAR odometry checked by the Doppler, cut where a step is over 1 s, too "
            "fast or refuted) at their VLP-16 stamps: /radar/points (x, y, z, RCS = the "
            "6455's magnitude, v_r = its raw radial velocity), /lidar/points, /odom (the "
            "radar's pose, each run in its own world, before each cloud) and /tf_static "
            "(radar -> lidar). A run that would begin within 1 s of the previous one is "
            "moved later with the runs after it (the node must not join them). Replay with "
            "the node's doppler_ambiguity:=10.3936 (the 6455 folds v_r at 128 x 0.0812 m/s) "
            "and radar_height:=1.55 (the Astyx mount). OUT appears only once complete."
        ),
    )
    p.add_argument("astyx_root", metavar="ASTYX_ROOT", help="Astyx HiRes2019 folder")
    p.add_argument("out", metavar="OUT", help="output bag folder (must not exist)")
    p.add_argument(
        "--frames", default=None, metavar="A:B", help="frame numbers A..B-1 (default: all)"
    )
    p.add_argument(
        "--run", type=int, default=None, metavar="N", help="only the run starting at frame N"
    )
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="default mcap")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.bags.astyx2bag import convert_astyx_to_bag
    from radar_diffusion_ros.bags.writing import AtomicBag
    from radar_diffusion_ros.datasets import dataset_kind, parse_frames
    from radar_diffusion_ros.datasets.astyx import ASTYX_DOPPLER_AMBIGUITY, ASTYX_RADAR_HEIGHT
    from radar_diffusion_ros.datasets.astyx_drives import AstyxDrives
    from radar_diffusion_ros.errors import InputError

    AtomicBag(args.out, args.storage)  # an existing OUT is refused before any registration
    if dataset_kind(args.astyx_root) != "astyx":
        raise InputError(f"{args.astyx_root}: not an Astyx HiRes2019 folder")
    ds = AstyxDrives(args.astyx_root, frames=parse_frames(args.frames), progress=not args.quiet)
    summary = convert_astyx_to_bag(
        ds, args.out, storage=args.storage, run=args.run, progress=not args.quiet
    )
    counts = ", ".join(f"{t} {n}" for t, n in summary.messages.items())
    print(
        f"wrote {summary.frames} frames in {len(summary.runs)} run(s) (first frames "
        f"{', '.join(map(str, summary.runs))}) to {summary.out} ({args.storage}): {counts}"
    )
    moved = [
        f"from run {first} on by {now:.3f} s"
        for first, before, now in zip(
            summary.runs, [0.0, *summary.offsets], summary.offsets, strict=False
        )
        if now != before
    ]
    if moved:
        print(
            f"stamps shifted {', '.join(moved)}, so that no run begins within "
            f"{ds.settings.max_frame_age:g} s of the previous one"
        )
    print(
        f"replay with the node's doppler_ambiguity:={ASTYX_DOPPLER_AMBIGUITY:g} "
        f"radar_height:={ASTYX_RADAR_HEIGHT:g}"
    )
    return 0
