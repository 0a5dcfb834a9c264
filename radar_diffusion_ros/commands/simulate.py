"""`radar-diffusion simulate`: write a VoD-layout dataset of simulated urban drives."""

from __future__ import annotations

import argparse
import math
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="write a simulated paired radar/LiDAR dataset (View-of-Delft layout)",
        description=(
            "Procedural urban drives, each clip with its own randomised sensors: a "
            "View-of-Delft-like setup (radar 0.30-0.55 m up, FRGen21-like, HDL-64-like "
            "LiDAR) or an Astyx-like one (radar 1.30-1.65 m up, dense 4D radar, VLP-16-like "
            "LiDAR); the radar's mount height is written into its calib as radar_height. "
            "Written as DIR/{radar,lidar}/training/{velodyne,calib,pose} plus ImageSets. "
            "Deterministic per seed; the folder appears only once complete."
        ),
    )
    p.add_argument("--out", required=True, help="output dataset folder (must be empty or absent)")
    p.add_argument("--frames", type=int, default=100, help="total number of frames (default 100)")
    p.add_argument(
        "--sim-seed",
        "--seed",
        dest="sim_seed",
        type=int,
        default=0,
        help="simulator seed (default 0; --seed is the older name)",
    )
    p.add_argument(
        "--clips",
        type=int,
        default=1,
        help="split the frames into this many clips, each a new scene (default 1)",
    )
    p.add_argument(
        "--terrain",
        choices=("random", "flat", "hilly"),
        default="random",
        help="ground shape per clip (default: random mix)",
    )
    p.add_argument(
        "--profile",
        choices=("mixed", "vod", "astyx"),
        default="mixed",
        help="per-clip sensor profiles: a random mix (default), only View-of-Delft-like (low "
        "radar, 64-beam LiDAR) or only Astyx-like (high radar, 16-beam LiDAR)",
    )
    p.add_argument(
        "--open-sides",
        type=_share,
        default=0.0,
        metavar="P",
        help="share of straight road pieces whose side has no buildings: squares, parks and "
        "canal quays with bicycles, bollards, hedges and trees (default 0: street canyons)",
    )
    p.add_argument(
        "--parked-bicycles",
        type=_share,
        default=0.0,
        metavar="P",
        help="share of straight sidewalk pieces with rows of parked bicycles, along the "
        "building line or the curb (default 0)",
    )
    p.add_argument(
        "--cars",
        type=_factor,
        default=1.0,
        metavar="F",
        help="multiplies the parked and oncoming cars (default 1)",
    )
    p.add_argument(
        "--cyclists",
        type=_factor,
        default=1.0,
        metavar="F",
        help="multiplies the cyclists riding at the lane edges (default 1)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing non-empty folder")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def _number(top: float):
    """An argparse type: a finite number in [0, ``top``]."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(value) and 0.0 <= value <= top):
            bound = f"in [0, {top:g}]" if math.isfinite(top) else "a finite number >= 0"
            raise argparse.ArgumentTypeError(f"{text} is not {bound}")
        return value

    return parse


_share, _factor = _number(1.0), _number(math.inf)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from radar_diffusion_ros.lab.simulator import (
        SceneConfig,
        SensorRandomisation,
        SimConfig,
        simulate,
    )

    sensors = SensorRandomisation()
    if args.profile != "mixed":
        sensors = dataclasses.replace(sensors, astyx_share=1.0 if args.profile == "astyx" else 0.0)
    cfg = SimConfig(
        scene=SceneConfig(
            terrain=args.terrain,
            open_sides=args.open_sides,
            parked_bicycles=args.parked_bicycles,
            cars=args.cars,
            cyclists=args.cyclists,
        ),
        sensors=sensors,
    )

    def progress(done: int, total: int) -> None:
        if not args.quiet and (done == total or done % 25 == 0):
            print(f"\rsimulated {done}/{total} frames", end="", file=sys.stderr, flush=True)

    summary = simulate(
        args.out,
        frames=args.frames,
        seed=args.sim_seed,
        clips=args.clips,
        config=cfg,
        overwrite=args.overwrite,
        progress=progress,
    )
    if not args.quiet:
        print(file=sys.stderr)
    rate = summary.frames / max(summary.seconds, 1e-9)
    print(
        f"wrote {summary.frames} frames in {summary.clips} clip(s) to {summary.out_dir} "
        f"({summary.seconds:.1f} s, {rate:.1f} frames/s)"
    )
    return 0
