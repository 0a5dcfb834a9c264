"""`radar-diffusion realism`: single-frame raw-radar-vs-LiDAR statistics, sim next to real;
`--buffer`: what a 5-frame radar buffer sees, sim next to real View-of-Delft clips."""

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
    p.add_argument(
        "--buffer",
        action="store_true",
        help="instead: the 5-frame buffer statistics (points, range, lateral spread, "
        "frame-to-frame persistence, isolated points) of each --sim (poses; cut to its camera "
        "image and in the full box) against the real --raflow VoD clips",
    )
    p.add_argument(
        "--raflow",
        metavar="[NAME=]PATH",
        help="with --buffer: RaFlow results folder (delft_N/K.json clips, Toytiny/CMFlow)",
    )
    p.add_argument(
        "--raflow-motion",
        choices=("gicp", "pred_t"),
        default="gicp",
        help="with --buffer: the real clips' ego-motion, small_gicp refined from RaFlow's "
        "pred_t (default) or pred_t as it is",
    )
    p.add_argument(
        "--raflow-stride",
        type=int,
        action="append",
        default=[],
        metavar="K",
        help="with --buffer: also show the real clips at every K-th frame (a K times faster "
        "car; the simulator drives faster than these clips); repeatable",
    )
    p.set_defaults(func=run)


def run_buffer(args: argparse.Namespace, command: str) -> int:
    """``--buffer``: the multi-frame table (radar only: no LiDAR is read)."""
    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.io_utils import atomic_write_text
    from radar_diffusion_ros.lab.buffer_report import (
        buffer_markdown,
        raflow_buffer_stats,
        sim_buffer_stats,
    )
    from radar_diffusion_ros.lab.realism_report import parse_source

    if not args.raflow or not args.sim:
        raise InputError("realism --buffer: give --raflow and at least one --sim")
    name, path = parse_source(args.raflow)
    real = raflow_buffer_stats(path, args.raflow_motion, name=name)
    other = "pred_t" if args.raflow_motion == "gicp" else "gicp"
    extra = [raflow_buffer_stats(path, other, name=f"{name} ({other})" if name else None)]
    extra += [
        raflow_buffer_stats(
            path, args.raflow_motion, name=f"{name} stride {k}" if name else None, stride=k
        )
        for k in args.raflow_stride
    ]
    sims = [
        sim_buffer_stats(s, camera_crop=crop, name=f"{n} {tag}" if n else None)
        for s in args.sim
        for n in [parse_source(s)[0]]
        for crop, tag in ((True, "camera-cropped"), (False, "full box"))
    ]
    text = buffer_markdown(real, sims, extra, args.tol, command)
    print(text)
    if args.out:
        print(f"wrote {atomic_write_text(args.out, text)}")
    return 0


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.lab.realism_report import dataset_stats, report_markdown, write_report

    command = "radar-diffusion " + shlex.join(getattr(args, "argv", []) or ["realism"])
    if args.buffer:
        return run_buffer(args, command)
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
    print(report_markdown(real, sims, args.tol, command, args.split_mount))
    if args.out:
        md, png = write_report(real, sims, args.out, args.tol, command, args.split_mount)
        print(f"wrote {md} and {png}")
    return 0
