"""`radar-diffusion realism`: single-frame raw-radar-vs-LiDAR statistics, sim next to real."""

from __future__ import annotations

import argparse
import shlex


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "realism",
        help="compare single-frame radar-vs-LiDAR statistics of simulated and real datasets",
        description=(
            "For every source: 2D CD, MHD and UCD of the raw single-frame radar against the "
            "ground-removed LiDAR, the share of radar points within 0.5 m and 2 m of LiDAR "
            "and of LiDAR points within 1 m of radar, points per frame in the box, and the "
            "radar range and height histograms (with their medians), in the ground-referenced "
            "BEV window. Prints a markdown table of each --sim against the --real references "
            "with the relative deviation and the +-20 %% band tests."
        ),
    )
    p.add_argument(
        "--real",
        action="append",
        default=[],
        metavar="[NAME=]PATH[#A:B]",
        help="real reference dataset (repeatable); #A:B selects frames A..B-1, NAME= "
        "names its column",
    )
    p.add_argument(
        "--sim",
        action="append",
        default=[],
        metavar="[NAME=]PATH[#A:B]",
        help="simulated dataset (repeatable)",
    )
    p.add_argument("--out", help="write the table to this markdown file (and a .png beside it)")
    p.add_argument("--tol", type=float, default=0.2, help="relative band (default 0.2)")
    p.add_argument("--every", type=int, default=1, help="use every k-th frame of each --sim")
    p.add_argument("--limit", type=int, help="at most this many frames per --sim")
    p.add_argument(
        "--split-mount",
        type=float,
        metavar="H",
        help="also report each --sim's frames with the radar below / at or above H m, "
        "each against the --real references on the same side of H",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.lab.realism_report import dataset_stats, report_markdown, write_report

    if not args.real or not args.sim:
        raise InputError("realism: give at least one --real and one --sim dataset")
    progress = not args.quiet
    real = [dataset_stats(s, progress=progress)[0] for s in args.real]
    sims = [
        st
        for s in args.sim
        for st in dataset_stats(
            s, every=args.every, limit=args.limit, progress=progress, split_mount=args.split_mount
        )
    ]
    command = "radar-diffusion " + shlex.join(getattr(args, "argv", []) or ["realism"])
    print(report_markdown(real, sims, args.tol, command, args.split_mount))
    if args.out:
        md, png = write_report(real, sims, args.out, args.tol, command, args.split_mount)
        print(f"wrote {md} and {png}")
    return 0
