"""Several ``evaluate`` runs pooled, with the uncertainty counted over drives, not frames.

    python benchmarks/clip_pooled.py runs/card/val_low_5 runs/card/check_low_5 \
        runs/card/check3_low_5 --against "dilation 5x5"

Frames of one simulated clip share a street, so they are not independent samples: a
bootstrap over frames (``evaluate``'s paired table) understates how much a set's mean
depends on which drives were drawn. A clip is a ``sequence`` of the dataset, the column
``evaluate`` writes into ``per_frame.csv`` (a VoD-layout folder: the frames between pose
jumps, one simulated clip each). An older ``per_frame.csv`` without that column is cut into
clips of ``--clip-frames`` consecutive frames instead (the simulator writes ``--frames /
--clips`` per clip); with the column, ``--clip-frames`` is not needed.
For every method the table gives the pooled frame means. For every model row it also gives
its change against ``--against`` on the pooled means, the clips it won on CD, and a 95 %
bootstrap interval of that change with whole clips resampled.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path

import numpy as np


def clip_sums(folders: list[Path], clip_frames: int | None = None) -> dict[str, np.ndarray]:
    """``{method: array (clips, 3)}`` of per-clip [sum CD, sum UCD, frames], clips in the
    order of the folders and their frames; only frames every method scored count. A clip is
    a frame's ``sequence`` where the CSV has that column, else ``clip_frames`` consecutive
    frames (a ValueError if neither is there)."""
    per_method: dict[str, list[np.ndarray]] = defaultdict(list)
    for folder in folders:
        rows: dict[str, dict[str, tuple[float, float]]] = defaultdict(dict)
        sequence: dict[str, str] = {}
        with open(folder / "per_frame.csv", newline="") as f:
            reader = csv.DictReader(f)
            by_sequence = "sequence" in (reader.fieldnames or ())
            if not by_sequence and clip_frames is None:
                raise ValueError(
                    f"{folder / 'per_frame.csv'} has no sequence column (an evaluate run "
                    "older than it): give --clip-frames"
                )
            for row in reader:
                if by_sequence:
                    sequence[row["frame"]] = row["sequence"]
                try:
                    cd, ucd = float(row["cd_2d"]), float(row["ucd_2d"])
                except ValueError:  # an unscored frame
                    continue
                if np.isfinite(cd) and np.isfinite(ucd):
                    rows[row["method"]][row["frame"]] = (cd, ucd)
        if not rows:
            raise ValueError(f"{folder / 'per_frame.csv'}: no scored frames")
        frames = sorted(set.intersection(*(set(v) for v in rows.values())))
        order = sorted({f for v in rows.values() for f in v})
        if by_sequence:  # clips numbered in the order their first frames come
            number = {seq: i for i, seq in enumerate(dict.fromkeys(sequence[f] for f in order))}
            clip_of = {f: number[sequence[f]] for f in order}
        else:  # the clip is where the frame sits
            clip_of = {f: i // clip_frames for i, f in enumerate(order)}
        n_clips = max(clip_of.values(), default=-1) + 1
        for method, values in rows.items():
            sums = np.zeros((n_clips, 3))
            for frame in frames:
                sums[clip_of[frame]] += (*values[frame], 1.0)
            per_method[method].append(sums[sums[:, 2] > 0])
    return {m: np.concatenate(v) for m, v in per_method.items()}


def pooled_change(
    model: np.ndarray, reference: np.ndarray, *, resamples: int = 2000, seed: int = 0
) -> tuple[tuple[float, float], tuple[float, float, float, float]]:
    """CD and UCD change (fractions) of ``model`` against ``reference`` on the pooled means,
    and their 95 % intervals over clips resampled with replacement."""

    def change(idx: np.ndarray) -> np.ndarray:
        m, r = model[idx].sum(0), reference[idx].sum(0)
        return (m[:2] / m[2]) / (r[:2] / r[2]) - 1.0

    clips = len(model)
    point = change(np.arange(clips))
    rng = np.random.default_rng(seed)
    draws = np.array([change(rng.integers(0, clips, clips)) for _ in range(resamples)])
    lo, hi = np.percentile(draws, [2.5, 97.5], axis=0)
    return (float(point[0]), float(point[1])), (
        float(lo[0]),
        float(hi[0]),
        float(lo[1]),
        float(hi[1]),
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("folders", type=Path, nargs="+", help="evaluate --out folders")
    p.add_argument(
        "--clip-frames",
        type=int,
        help="frames per clip, for a per_frame.csv without evaluate's sequence column",
    )
    p.add_argument("--against", default="dilation 5x5", help="the method to compare with")
    args = p.parse_args()
    if args.clip_frames is not None and args.clip_frames < 1:
        p.error("--clip-frames must be at least 1")
    try:
        sums = clip_sums(args.folders, args.clip_frames)
    except (OSError, KeyError, ValueError) as e:
        p.exit(2, f"clip_pooled: {e}\n")
    if args.against not in sums:
        p.exit(2, f"clip_pooled: no method {args.against!r}; there are {sorted(sums)}\n")
    ref = sums[args.against]
    clips = len(ref)
    frames = int(ref[:, 2].sum())
    print(f"{len(args.folders)} runs, {clips} clips, {frames} frames")
    print()
    print(
        f"| method | CD / UCD (pooled) | against {args.against}: CD, UCD [95 % over clips] "
        "| clips won on CD |"
    )
    print("|---|---|---|---|")
    for method, s in sums.items():
        if len(s) != clips:
            p.exit(2, f"clip_pooled: {method} has {len(s)} clips, {args.against} {clips}\n")
        cd, ucd = s[:, :2].sum(0) / s[:, 2].sum()
        cells = ["-", "-"]
        if method.startswith("model"):
            (dc, du), (c0, c1, u0, u1) = pooled_change(s, ref)
            won = int(np.sum(s[:, 0] / s[:, 2] < ref[:, 0] / ref[:, 2]))
            cells = [
                f"{100 * dc:+.1f} % [{100 * c0:+.1f}, {100 * c1:+.1f}], "
                f"{100 * du:+.1f} % [{100 * u0:+.1f}, {100 * u1:+.1f}]",
                f"{won}/{clips}",
            ]
        print(f"| {method} | {cd:.3f} / {ucd:.3f} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
