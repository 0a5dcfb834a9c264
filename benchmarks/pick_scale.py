"""The threshold scale a candidate takes on one row by the base networks' rule: the lowest
CD whose UCD is no higher than the default's on the same frames
(docs/tuning/wide_base_2026-12-24.md).

    python benchmarks/pick_scale.py SWEEP/summary.md REFERENCE/summary.md

SWEEP: ``radar-diffusion evaluate --model CANDIDATE --threshold-scales S ...`` (model rows
labelled ``p xS``). REFERENCE: an ``evaluate`` summary of the same frames whose first model
row is the default. Prints one table row; exit status 1 when no scale keeps the UCD bound.
"""

from __future__ import annotations

import sys

from equal_density import model_means, sweep_and_reference  # one reading of the summaries


def pick(
    sweep: list[tuple[str, float, float, float]], ucd_bound: float
) -> tuple[str, float, float, float] | None:
    """The sweep row with the lowest CD among those with UCD <= ``ucd_bound`` (None: none)."""
    inside = [r for r in sweep if r[2] <= ucd_bound]
    return min(inside, key=lambda r: r[1]) if inside else None


def main() -> int:
    sweep_path, sweep, reference = sweep_and_reference(__doc__)
    if not sweep:
        print(f"{sweep_path}: no threshold-scale rows", file=sys.stderr)
        return 1
    _, cd, ucd, _ = model_means(reference)[0]
    best = pick(sweep, ucd)
    row = f"| {sweep_path.parent.name} | default {cd:.3f} / {ucd:.3f} |"
    if best is None:
        print(f"{row} no scale keeps UCD <= {ucd:.3f} |")
        return 1
    scale = best[0].split(" p x")[-1]
    print(f"{row} x{scale}: {best[1]:.3f} / {best[2]:.3f}, {best[3]:.0f} points |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
