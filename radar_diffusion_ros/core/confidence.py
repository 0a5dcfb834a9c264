"""Calibrated per-point confidence: what the occupancy probability of a point is worth.

The occupancy head is trained with a tolerant target on the training data's LiDAR, so its
raw probability is a ranking, not a frequency: a point at raw 0.6 is not right 60 % of the
time on another rig. The confidence a user gets is the raw probability mapped through a
monotone table fitted on held-out frames (``radar-diffusion evaluate`` fits it,
``radar-diffusion export --confidence-calibration`` embeds it in the model file), so that it
reads as "the probability that a LiDAR return lies within ``inference.confidence_radius``
metres (2D) of this point".

Pure numpy; no files, no ROS.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Calibration",
    "ReliabilityBin",
    "Table",
    "calibrate",
    "calibration_error",
    "fit_calibration",
    "reliability",
]

# Rows [raw p, calibrated p], raw strictly ascending, calibrated non-decreasing.
Table = tuple[tuple[float, float], ...]


def calibrate(p: np.ndarray | float, table: Sequence[Sequence[float]]) -> np.ndarray:
    """Raw head probabilities ``p`` through ``table`` (float32, the shape of ``p``).

    Piecewise linear between the rows and held at the end rows beyond them (``np.interp``),
    so a monotone table keeps the ranking of the points. An empty table is the identity:
    a model without a fitted calibration publishes its raw probability.
    """
    p = np.asarray(p, dtype=np.float32)
    if len(table) == 0:
        return p.copy()
    t = np.asarray(table, dtype=np.float64)
    return np.interp(p, t[:, 0], t[:, 1]).astype(np.float32)


@dataclass(frozen=True)
class ReliabilityBin:
    """One bin of a reliability diagram: confidences in [low, high), their mean, the share
    of them that were hits, and how many there were."""

    low: float
    high: float
    mean_confidence: float
    hit_rate: float
    count: int


@dataclass(frozen=True)
class Calibration:
    """A fitted ``table`` (for :func:`calibrate`) and the reliability of the raw
    probabilities it was fitted on (before the table)."""

    table: Table
    reliability: tuple[ReliabilityBin, ...]


def _checked(p: np.ndarray, hit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(p, dtype=np.float64).reshape(-1)
    hit = np.asarray(hit, dtype=bool).reshape(-1)
    if p.shape != hit.shape:
        raise ValueError(f"{p.size} probabilities but {hit.size} hit flags")
    ok = np.isfinite(p)
    return np.clip(p[ok], 0.0, 1.0), hit[ok]


def reliability(
    confidence: np.ndarray, hit: np.ndarray, bins: int = 10
) -> tuple[ReliabilityBin, ...]:
    """Reliability table of ``confidence`` against the booleans ``hit``: ``bins`` equal-width
    bins over [0, 1] (the last one closed), empty bins left out. A calibrated confidence has
    ``hit_rate`` close to ``mean_confidence`` in every bin."""
    p, h = _checked(confidence, hit)
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.clip(np.searchsorted(edges, p, side="right") - 1, 0, bins - 1)
    out = []
    for b in range(bins):
        sel = idx == b
        n = int(sel.sum())
        if n:
            lo, hi = float(edges[b]), float(edges[b + 1])
            out.append(ReliabilityBin(lo, hi, float(p[sel].mean()), float(h[sel].mean()), n))
    return tuple(out)


def calibration_error(bins: Sequence[ReliabilityBin]) -> float:
    """Expected calibration error: the count-weighted mean of |mean confidence - hit rate|
    over the bins (0 for a perfectly calibrated confidence; NaN without data)."""
    n = sum(b.count for b in bins)
    if n == 0:
        return float("nan")
    return sum(b.count * abs(b.mean_confidence - b.hit_rate) for b in bins) / n


def _pool_adjacent_violators(
    x: np.ndarray, y: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted isotonic regression of ``y`` on ascending ``x``: adjacent blocks whose means
    decrease are pooled until none do. Returns each block's weighted mean x and y."""
    blocks: list[list[float]] = []  # [sum w*x, sum w*y, sum w]
    for xi, yi, wi in zip(x, y, w, strict=True):
        blocks.append([wi * xi, wi * yi, wi])
        while len(blocks) > 1 and blocks[-2][1] / blocks[-2][2] > blocks[-1][1] / blocks[-1][2]:
            last = blocks.pop()
            for k in range(3):
                blocks[-1][k] += last[k]
    bx = np.array([b[0] / b[2] for b in blocks])
    by = np.array([b[1] / b[2] for b in blocks])
    return bx, by


def fit_calibration(
    raw_p: np.ndarray, hit: np.ndarray, bins: int = 20, reliability_bins: int = 10
) -> Calibration:
    """The monotone table that maps raw probabilities to observed hit rates.

    ``raw_p``: the raw occupancy probability of each predicted point; ``hit``: whether a
    reference LiDAR point lies within the calibration radius (2D) of it. The points are cut
    into ``bins`` bins of equal count (the probabilities of decoded points crowd above the
    occupancy threshold, so equal-width bins would leave most of them empty), each bin is
    its mean raw p and its hit rate, and adjacent bins that break monotonicity are pooled
    (isotonic regression), so the table never reorders two points. No data gives the empty
    table (the identity).
    """
    p, h = _checked(raw_p, hit)
    rel = reliability(p, h, reliability_bins)
    if p.size == 0:
        return Calibration((), rel)
    order = np.argsort(p, kind="stable")
    p, h = p[order], h[order]
    # Equal-count cuts, moved to value boundaries so that equal probabilities share a bin
    # (then the bins' mean probabilities are strictly ascending).
    cuts = np.unique(np.searchsorted(p, p[np.linspace(0, p.size, bins + 1)[1:-1].astype(int)]))
    groups = [g for g in np.split(np.arange(p.size), cuts) if g.size]
    x = np.array([p[g].mean() for g in groups])
    y = np.array([h[g].mean() for g in groups])
    w = np.array([float(g.size) for g in groups])
    bx, by = _pool_adjacent_violators(x, y, w)
    table = tuple((float(a), float(b)) for a, b in zip(bx, np.clip(by, 0.0, 1.0), strict=True))
    return Calibration(table, rel)
