"""One markdown table of a ``card_eval.sh`` run with several models: per row, each model's
2D CD / UCD, the later models' change against the first (the default) and the frames won.

    python benchmarks/card_table.py runs/card_F

Reads ``OUT/<row>/summary.md`` as ``radar-diffusion evaluate`` writes it; the rows of the
steps frontier (``steps_*``) are left to their own summaries.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def model_rows(summary: Path) -> tuple[dict[str, tuple[float, float]], dict[str, str]]:
    """``{method: (CD 2D, UCD 2D)}`` of the model rows, and ``{method: 'CD won; UCD won'}``
    of the paired table's lines against the first model row."""
    lines = summary.read_text().splitlines()
    means: dict[str, tuple[float, float]] = {}
    paired: dict[str, str] = {}
    header: list[str] = []
    for line in lines:
        if not line.startswith("| "):
            continue
        cells = _cells(line)
        if cells[0] in ("method", "A"):
            header = cells
            continue
        if header[:1] == ["method"] and cells[0].startswith("model"):
            means[cells[0]] = (
                float(cells[header.index("CD 2D")]),
                float(cells[header.index("UCD 2D")]),
            )
        elif header[:1] == ["A"] and cells[1] == next(iter(means), None):
            paired[cells[0]] = f"{cells[3].split(',')[0]}; {cells[4].split(',')[0]}"
    return means, paired


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path, help="the OUT folder of benchmarks/card_eval.sh")
    args = p.parse_args()
    print("| row | first model | later model | CD, UCD change | frames won: CD; UCD |")
    print("|---|---|---|---|---|")
    for summary in sorted(args.out.glob("*/summary.md")):
        if summary.parent.name.startswith("steps_"):
            continue
        means, paired = model_rows(summary)
        (_, (cd0, ucd0)), *later = means.items()
        for name, (cd, ucd) in later:
            change = f"{100 * (cd / cd0 - 1):+.1f} %, {100 * (ucd / ucd0 - 1):+.1f} %"
            print(
                f"| {summary.parent.name} | {cd0:.3f} / {ucd0:.3f} | {cd:.3f} / {ucd:.3f} | "
                f"{change} | {paired.get(name, '-')} |"
            )


if __name__ == "__main__":
    main()
