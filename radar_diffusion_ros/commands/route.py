"""`radar-diffusion route BASE.ts FULL.ts OUT.ts [--from-frames N] [--from-mount M]`: one
model file that runs FULL's network for full buffers (and high mounts) and BASE's for the
rest."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "route",
        help="combine two exported models into one that picks a network by buffer fill",
        description="Writes BASE (its network, weights and config unchanged) carrying FULL "
        "whole: every input that aggregates at least --from-frames radar frames runs FULL's "
        "network at FULL's own operating point, every other one BASE's, so each frame still "
        "costs one network. Both must share the BEV window, SDE, ground handling and model "
        "kind (inference.route_from_frames). With --from-mount, FULL also runs every input "
        "from a radar at least that high, and may itself be a file routed by frames "
        "(inference.route_from_mount).",
    )
    p.add_argument("base", help="model file for buffers that are not yet full (e.g. 1-4 frames)")
    p.add_argument("full", help="model file for full buffers (e.g. one with hits/recency inputs)")
    p.add_argument("output", help="routed model file to write (.ts)")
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.runtime.enhancer import Enhancer
    from radar_diffusion_ros.runtime.export import route_models

    path = route_models(args.base, args.full, args.output, args.from_frames, args.from_mount)
    routed = Enhancer.from_file(path)  # what a reader sees: checked as the node will load it
    inputs = "; ".join(
        f"network {i + 1}: {', '.join(e.config.model.input_channels)}"
        for i, e in enumerate(routed.networks)
    )
    print(
        f"wrote {path}: {routed.num_frames}-frame buffer; {routed.route_text()} "
        f"(base {args.base}, full-buffer {args.full}; inputs: {inputs})"
    )
    return 0
