"""The input-bag option every bag-reading command shares: salvage unless ``--strict``."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path


def add_strict_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--strict",
        action="store_true",
        help="refuse a bag that is truncated or has no metadata.yaml (default: read every "
        "complete message of it, as `ros2 bag reindex` / `mcap recover` would, and say what "
        "was lost)",
    )


@contextlib.contextmanager
def input_bag(args: argparse.Namespace, attr: str = "bag") -> Iterator[Path]:
    """The bag to read for ``args.<attr>``: itself, or its salvaged copy (reported on
    stderr, removed afterwards)."""
    from radar_diffusion_ros.bags.salvage import readable_bag

    with readable_bag(getattr(args, attr), strict=args.strict) as (bag, report):
        if report is not None:
            print(f"salvaged: {report.describe()}", file=sys.stderr)
        yield bag
