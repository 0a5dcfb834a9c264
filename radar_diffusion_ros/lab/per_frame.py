"""What an evaluation's frames say beyond the means: paired comparisons and pictures.

A mean over a few frames hides whether one method beats another on most frames or on one.
:func:`paired_table` compares rows frame by frame (:func:`comparison_pairs`: each model
against raw radar and the classical rows): how many frames one wins, and the mean paired
difference with a bootstrap interval over the frames, so a verdict on 3 frames reads as
what it is. :class:`TopDownRecorder` keeps a few frames' clouds while ``evaluate_dataset``
scores them, for a picture of where the errors lie.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FILL_GROUPS",
    "Paired",
    "TopDownRecorder",
    "comparison_pairs",
    "fill_table",
    "paired",
    "paired_table",
]

# Buffer fills reported apart: a frame alone, 2, 3, 4-5, and every frame with a history.
FILL_GROUPS: dict[str, tuple[int, int]] = {
    "1": (1, 1),
    "2": (2, 2),
    "3": (3, 3),
    "4-5": (4, 5),
    "2+": (2, 99),
}


def fill_table(rows: list[dict[str, Any]], metrics: Sequence[str] = ("cd_2d", "ucd_2d")) -> str:
    """Markdown: per method, ``metrics`` means (CD / UCD) over the frames of each buffer fill
    (:data:`FILL_GROUPS`), with the frame count of each group in the header. Rows without a
    ``fill`` (a bag) give an empty string."""
    if not rows or "fill" not in rows[0]:
        return ""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    groups = {g: [r for r in rows if lo <= r["fill"] <= hi] for g, (lo, hi) in FILL_GROUPS.items()}
    n = {g: len({r["frame"] for r in rs}) for g, rs in groups.items()}
    head = ["method"] + [f"{g} frames ({n[g]})" for g in groups if n[g]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in methods:
        cells = [m]
        for g, rs in groups.items():
            if not n[g]:
                continue
            these = [r for r in rs if r["method"] == m]
            means = [np.nanmean([r[k] for r in these]) if these else math.nan for k in metrics]
            cells.append(" / ".join(f"{v:.3f}" for v in means))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


@dataclass(frozen=True)
class Paired:
    """One metric of method A against method B over the frames both scored.

    ``diff`` is the mean of A - B per frame (negative: A is better), ``low``/``high`` its
    95 % percentile-bootstrap interval over frames, ``wins`` the frames where A < B."""

    frames: int
    wins: int
    diff: float
    low: float
    high: float
    base: float  # B's mean over the same frames, for a relative reading

    @property
    def relative(self) -> float:
        """``diff`` as a share of B's mean."""
        return self.diff / self.base if self.base else math.nan


def paired(
    a: Sequence[float], b: Sequence[float], resamples: int = 2000, seed: int = 0
) -> Paired | None:
    """The paired comparison of per-frame values ``a`` and ``b`` (the same frames, in the
    same order); frames where either is not finite are left out. None when none is left."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b)
    d = a[ok] - b[ok]
    if len(d) == 0:
        return None
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, len(d), size=(resamples, len(d)))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return Paired(len(d), int((d < 0).sum()), float(d.mean()), float(low), float(high),
                  float(b[ok].mean()))  # fmt: skip


def _by_frame(rows: list[dict[str, Any]], method: str, key: str) -> dict[str, float]:
    return {r["frame"]: float(r[key]) for r in rows if r["method"] == method}


def paired_table(
    rows: list[dict[str, Any]],
    pairs: Sequence[tuple[str, str]],
    dims: int = 2,
    metrics: Sequence[str] = ("cd", "ucd"),
) -> str:
    """Markdown: for each ``(A, B)`` of ``pairs`` (methods of ``rows``, the per-frame rows of
    ``evaluate_dataset``) and each metric, the frames A won, the mean paired difference
    A - B in metres and as a share of B's mean, and its 95 % bootstrap interval."""
    head = ["A", "B", "frames"]
    head += [f"{k.upper()} {dims}D: A won, A - B [95 % interval]" for k in metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for a, b in pairs:
        cells, frames = [], 0
        for k in metrics:
            va, vb = _by_frame(rows, a, f"{k}_{dims}d"), _by_frame(rows, b, f"{k}_{dims}d")
            common = [f for f in va if f in vb]
            p = paired([va[f] for f in common], [vb[f] for f in common])
            if p is None:
                cells.append("-")
                continue
            frames = max(frames, p.frames)
            cells.append(
                f"{p.wins}/{p.frames}, {p.diff:+.3f} ({100 * p.relative:+.1f} %) "
                f"[{p.low:+.3f}, {p.high:+.3f}]"
            )
        lines.append("| " + " | ".join([a, b, str(frames), *cells]) + " |")
    return "\n".join(lines)


def comparison_pairs(methods: Sequence[str], references: Sequence[str]) -> list[tuple[str, str]]:
    """The pairs an evaluation reports: every learned method (not in ``references``, the
    raw radar and classical rows) against each reference, and each learned method after
    the first against the first (e.g. 2 steps against 1, a swept threshold against the
    model's own)."""
    learned = [m for m in methods if m not in references]
    present = [m for m in methods if m in references]
    pairs = [(a, b) for a in learned for b in present]
    return pairs + [(a, learned[0]) for a in learned[1:]]


class TopDownRecorder:
    """The clouds of ``count`` frames spread evenly over the ``total`` frames an evaluation
    will score (``observe`` of ``evaluate_dataset``): every method's points and their 2D
    distances to the reference, for :meth:`write`. Only those frames' clouds are copied."""

    def __init__(self, count: int, total: int | None = None) -> None:
        if total is None:  # not known ahead (a bag): the first ``count``
            picks = range(count)
        else:
            picks = np.linspace(0, total - 1, count).round() if count > 0 and total > 0 else []
        self._picks = {int(i) for i in picks}
        self._seen: dict[str, int] = {}  # frame id -> its position in the scoring order
        self.frames: dict[str, dict[str, Any]] = {}

    def __call__(
        self, frame_id: str, method: str, points: np.ndarray, ref: np.ndarray, d: np.ndarray
    ) -> None:
        position = self._seen.setdefault(frame_id, len(self._seen))
        if position not in self._picks:
            return
        frame = self.frames.setdefault(frame_id, {"reference": ref[:, :2].copy(), "clouds": []})
        frame["clouds"].append((method, points[:, :2].copy(), np.asarray(d, dtype=np.float32)))

    def write(
        self,
        path: str | Path,
        x_range: tuple[float, float],
        y_range: tuple[float, float],
        max_error: float = 2.0,
    ) -> Path | None:
        """One PNG, a row of tiles per kept frame (:func:`viz.render_error_top_down`), each
        row headed by its frame id; None if no frame was kept."""
        from radar_diffusion_ros.viz import render_error_top_down, write_png

        if not self.frames:
            return None
        rows = []
        for frame_id, frame in self.frames.items():
            heading = (
                f"frame {frame_id}: reference LiDAR grey; points by distance to it, "
                f"blue 0 m to red {max_error:g} m; (points, mean distance)"
            )
            img = render_error_top_down(
                frame["reference"], frame["clouds"], x_range, y_range, max_error=max_error,
                heading=heading,
            )  # fmt: skip
            rows.append(img)
        width = max(r.shape[1] for r in rows)
        rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255)
                for r in rows]  # fmt: skip
        return write_png(path, np.vstack(rows))
