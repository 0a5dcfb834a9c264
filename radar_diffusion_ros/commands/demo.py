"""`radar-diffusion demo`: a simulated drive, live, through the ROS 2 node (see ``demo``)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="simulate a drive, run it through the ROS 2 enhancer node, report metrics and "
        "pictures",
        description="Simulates a short urban drive (a seed never used in training), writes it "
        "to a rosbag2, starts the enhancer node as its own process (DDS on loopback), plays "
        "the bag's radar and odometry into it, records the node's /radar/enhanced_points and "
        "scores them against ground-removed LiDAR like `evaluate --bag`. Writes report.md, "
        "per_frame.csv, BEV comparison PNGs, top-down renders and a CDF plot into --out.",
    )
    p.add_argument("--out", default="demo_output", help="output folder")
    p.add_argument("--frames", type=int, default=150, help="frames to simulate (10 Hz)")
    p.add_argument("--sim-seed", type=int, default=7, help="simulator seed, held out of training")
    p.add_argument("--model", default=None, help="exported model (default: the shipped one)")
    p.add_argument("--steps", type=int, default=0, help="sampling steps (0: the model's)")
    p.add_argument("--seed", "--sample-seed", type=int, default=0, help="the node's sampling seed")
    p.add_argument(
        "--rate",
        type=float,
        default=1.0,
        help="playback speed bound; each radar frame also waits for the previous output, so "
        "none is dropped however slow the machine (default 1.0)",
    )
    p.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID of the demo's DDS traffic (default: $ROS_DOMAIN_ID, else 42)",
    )
    p.add_argument(
        "--real",
        action="append",
        default=[],
        metavar="PATH[#A:B]",
        help="a real dataset folder (View-of-Delft or Astyx layout; #A:B picks frames) to score "
        "the same model on offline, beside raw radar and the classical rows (repeatable)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.lab.demo import DemoSettings, run_demo
    from radar_diffusion_ros.lab.evaluation import summary_table

    settings = DemoSettings(
        out=Path(args.out),
        frames=args.frames,
        sim_seed=args.sim_seed,
        model=Path(args.model) if args.model else None,
        steps=args.steps,
        seed=args.seed,
        rate=args.rate,
        domain_id=args.domain_id,
        real=tuple(args.real),
    )
    result = run_demo(settings, log=print)
    print(summary_table(result.rows))
    for source, rows in result.real_rows.items():
        print(f"real frames {source}:")
        print(summary_table(rows))
    print(
        f"{result.recorded} of {result.played} radar frames enhanced by the node; "
        f"{result.timings['total']:.0f} s in all"
    )
    print(f"wrote {settings.out}/report.md")
    return 0
