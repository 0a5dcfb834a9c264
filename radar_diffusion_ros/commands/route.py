"""`radar-diffusion route BASE.ts FULL.ts OUT.ts [--from-frames N]`: one model file that runs
FULL's network for full buffers and BASE's for the rest."""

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
        "kind (inference.route_from_frames).",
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
        "buffer); 2 .. bev.num_frames",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.runtime.export import load_model, route_models

    path = route_models(args.base, args.full, args.output, args.from_frames)
    routed = load_model(path)  # what a reader sees: checked as the node will load it
    frames = routed.config.inference.route_from_frames
    inner = routed.full_buffer
    channels = ", ".join(inner.config.model.input_channels) if inner else "-"
    print(
        f"wrote {path}: {routed.config.bev.num_frames}-frame buffer; 1-{frames - 1} frames "
        f"run {args.base}, {frames}+ run {args.full} (inputs: {channels})"
    )
    return 0
