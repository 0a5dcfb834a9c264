"""`radar-diffusion <command>`: the one command-line entry point.

Each command lives in ``radar_diffusion_ros/commands/<name>.py`` and exposes
``register(subparsers)``, which adds its parser and sets ``func``. Command modules import
their heavy dependencies inside ``run`` so that ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from radar_diffusion_ros.errors import RadarDiffusionError

COMMANDS = (
    "simulate",
    "train",
    "export",
    "route",
    "enhance",
    "evaluate",
    "drives",
    "demo",
    "vod2bag",
    "astyx2bag",
    "benchmark",
    "play",
    "record",
    "enhance_bag",
    "realism",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="radar-diffusion",
        description="Radar point-cloud super-resolution with a mean-reverting SDE diffusion model.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="<command>")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"radar_diffusion_ros.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith("radar_diffusion_ros.commands"):
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv  # for reports that name the command that made them
    try:
        return int(args.func(args) or 0)
    except RadarDiffusionError as exc:
        print(f"radar-diffusion {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"radar-diffusion {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
