"""`radar-diffusion route`: one model file of several networks and the table that picks one.

radar-diffusion route BASE.ts FULL.ts OUT.ts [--from-frames N] [--from-mount M]
radar-diffusion route OUT.ts --network FILE[#K]:FRAMES[:MOUNT[:NAME[:newest]]] ...
"""

from __future__ import annotations

import argparse
import math


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "route",
        help="combine exported models into one file whose table picks a network per frame",
        description="Writes one model file holding several networks (weights and configs "
        "unchanged) and the table of which runs for which buffer fill and mount, so each frame "
        "still costs one network. Every network must share the BEV window, SDE, ground "
        "handling and model kind. Two forms: BASE FULL OUT, where FULL runs from --from-frames "
        "radar frames on (and, with --from-mount, for every radar at least that high, where "
        "FULL's own table applies); or OUT with one --network row per table row, the first "
        "matching row winning.",
    )
    p.add_argument(
        "files",
        nargs="+",
        metavar="FILE",
        help="BASE FULL OUT (the first form) or OUT (with --network)",
    )
    p.add_argument(
        "--from-frames",
        type=int,
        default=None,
        metavar="N",
        help="the frame count from which FULL runs (default: BASE's bev.num_frames, a full "
        "buffer); 2 .. bev.num_frames, or 0 with --from-mount: never by frames",
    )
    p.add_argument(
        "--from-mount",
        type=float,
        default=0.0,
        metavar="M",
        help="the radar height (m above the ground) from which FULL runs at every fill "
        "(default 0: no mount route)",
    )
    p.add_argument(
        "--network",
        action="append",
        default=[],
        metavar="FILE[#K]:FRAMES[:MOUNT[:NAME[:newest]]]",
        help="a table row: network K (default 0) of FILE runs for FRAMES (e.g. 2-5, or 5) "
        "radar frames from a radar MOUNT m up (e.g. 1-, 0-1; default any), NAME saying what "
        "it is; 'newest': fed the buffer's newest frame alone; repeat per row",
    )
    p.set_defaults(func=run)


def parse_row(text: str) -> tuple[str, str, tuple[int, int], tuple[float, float], str, bool]:
    """``FILE[#K]:FRAMES[:MOUNT[:NAME[:newest]]]`` -> (file, K, frames, mount, name, newest)."""
    from radar_diffusion_ros.errors import InputError

    parts = text.split(":")
    feed = parts[4] if len(parts) > 4 else ""
    if len(parts) < 2 or len(parts) > 5 or feed not in ("", "buffer", "newest"):
        raise InputError(f"--network {text!r}: expected FILE[#K]:FRAMES[:MOUNT[:NAME[:newest]]]")
    path, _, part = parts[0].partition("#")
    try:
        lo, _, hi = parts[1].partition("-")
        frames = (int(lo), int(hi or lo))
        m0, _, m1 = (parts[2] if len(parts) > 2 and parts[2] else "0-").partition("-")
        mount = (float(m0 or 0), float(m1) if m1 else math.inf)
    except ValueError:
        raise InputError(f"--network {text!r}: FRAMES as 2-5 or 5, MOUNT as 1- or 0-1") from None
    return path, part, frames, mount, parts[3] if len(parts) > 3 else "", feed == "newest"


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.runtime.enhancer import Enhancer
    from radar_diffusion_ros.runtime.export import load_model, route_models, write_networks
    from radar_diffusion_ros.runtime.network_table import NetworkRoute

    if args.network:
        if len(args.files) != 1:
            raise InputError("with --network give only the output file")
        out = args.files[0]
        networks, index, rows = [], {}, []
        for text in args.network:
            path, part, frames, mount, name, newest = parse_row(text)
            if (path, part) not in index:
                index[path, part] = len(networks)
                networks.append(load_model(path).network(part))
            rows.append(NetworkRoute(index[path, part], frames, mount, name, newest))
        path = write_networks(networks, tuple(rows), out)
    else:
        if len(args.files) != 3:
            raise InputError("give BASE FULL OUT, or OUT with --network rows")
        base, full, out = args.files
        path = route_models(base, full, out, args.from_frames, args.from_mount)
    routed = Enhancer.from_file(path)  # what a reader sees: checked as the node will load it
    inputs = "; ".join(
        f"network {i}: {', '.join(e.config.model.input_channels)}"
        for i, e in enumerate(routed.networks)
    )
    print(
        f"wrote {path}: {routed.num_frames}-frame buffer; {routed.route_text()} (inputs: {inputs})"
    )
    return 0
