"""`radar-diffusion enhance-bag IN OUT`: the node's output added to a rosbag2, offline."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from radar_diffusion_ros.commands._bag_args import add_strict_argument, input_bag
from radar_diffusion_ros.commands._model_args import add_model_arguments, enhancer_from_args
from radar_diffusion_ros.topics import (
    DOPPLER_FIELD_NAMES,
    ODOM_TOPIC,
    RADAR_TOPIC,
    RCS_FIELD_NAMES,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "enhance-bag",
        help="copy a rosbag2 and add /radar/enhanced_points, as the node would publish it",
        description=(
            "Offline, without DDS: every message of IN is copied to OUT unchanged, and each "
            "radar frame with a pose gets a sensor_msgs/PointCloud2 (float32 x, y, z, value, "
            "confidence; header of the radar frame) on /radar/enhanced_points. Frames are "
            "aggregated exactly as the node does (its frame buffer, odometry interpolated to the "
            "radar stamps, the default node parameters); the sampler is re-seeded with --seed "
            "for every frame. OUT appears only once the bag is complete."
        ),
    )
    p.add_argument("bag", metavar="IN", help="input rosbag2 folder")
    p.add_argument("out", metavar="OUT", help="output bag folder (must not exist)")
    add_model_arguments(p, seed_help="sampling seed (same seed, same bag)")
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch threads; give the node's torch_threads for bit-identical output (bf16 "
        "convolutions split their sums by thread, so other counts change a few pixels)",
    )
    p.add_argument("--radar-topic", default=RADAR_TOPIC, help="input radar PointCloud2")
    p.add_argument(
        "--odom-topic", default=ODOM_TOPIC, help="nav_msgs/Odometry of the radar; '' for none"
    )
    p.add_argument(
        "--radar-height",
        type=float,
        default=0.0,
        help="radar height above the ground in m, as the node's radar_height (0: the model's)",
    )
    p.add_argument(
        "--rcs-fields",
        nargs="*",
        default=list(RCS_FIELD_NAMES),
        help="radar fields read as RCS, the first present, as the node's rcs_fields "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--doppler-fields",
        nargs="*",
        default=list(DOPPLER_FIELD_NAMES),
        help="radar fields read as radial velocity, as the node's doppler_fields "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--doppler-ambiguity",
        type=float,
        default=0.0,
        help="unambiguous radial-velocity interval in m/s of a radar whose Doppler wraps (0: none)",
    )
    p.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="default mcap")
    add_strict_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    enh = enhancer_from_args(args)
    with input_bag(args) as bag:
        s = _enhance(enh, bag, args)
    print(
        f"enhanced {s.enhanced} of {s.radar_messages} radar frames ({enh.steps} steps, seed "
        f"{args.seed}) at {s.fps:.2f} frames/s; copied {s.copied} messages -> {s.out}"
    )
    notes = [
        (s.without_pose, "had no odometry within the tolerance (not enhanced)"),
        (s.superseded, "were replaced by a newer frame before their odometry came"),
        (s.rejected, "were rejected by the enhancer"),
        (sum(s.skipped.values()), f"radar messages were unusable ({_fmt(s.skipped)})"),
        (sum(s.odom_skipped.values()), f"odometry messages were unusable ({_fmt(s.odom_skipped)})"),
    ]
    for n, text in notes:
        if n:
            print(f"{n} {text}", file=sys.stderr)
    return 0


def _enhance(enh: Any, bag: Any, args: argparse.Namespace) -> Any:
    from radar_diffusion_ros.bags.enhance_bag import enhance_bag
    from radar_diffusion_ros.runtime.ingest import NodeConfig

    return enhance_bag(
        enh,
        bag,
        args.out,
        radar_topic=args.radar_topic,
        odom_topic=args.odom_topic or None,
        options=NodeConfig(
            num_frames=enh.num_frames,
            use_odometry=bool(args.odom_topic),
            radar_height=args.radar_height,
            rcs_fields=tuple(args.rcs_fields),
            doppler_fields=tuple(args.doppler_fields),
            doppler_ambiguity=args.doppler_ambiguity,
        ),
        storage=args.storage,
        progress=not args.quiet,
    )


def _fmt(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
