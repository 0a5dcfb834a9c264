"""How hard is a radar/LiDAR pair? Single-frame raw-radar-vs-LiDAR statistics (pure numpy).

Per frame, from the radar points in the BEV box and the LiDAR reference (ground removed,
same box), all in the radar frame and in 2D (x, y) like the paper's 2D tables:

- ``cd``, ``mhd``, ``ucd``: :func:`~radar_diffusion_ros.core.metrics.cloud_metrics`, dims 2;
- ``radar_in_0.5``, ``radar_in_2``: share of radar points within 0.5 m / 2 m of a LiDAR point;
- ``lidar_in_1``: share of LiDAR points within 1 m of a radar point;
- ``n_radar``, ``n_lidar``: points in the box;
- ``range_median``: median horizontal range sqrt(x^2 + y^2) of the radar points (m);
- ``height_median``: median height of the radar points above the ground (z + radar height);
- ``moving_share``: share of radar points moving over the ground (compensated ``|v_r|`` >
  0.5 m/s), NaN without Doppler;
- ``rcs_rank_gap``: mean RCS rank (within the frame, 0..1) of the radar points more than 2 m
  from any LiDAR point (ghosts, clutter) minus that of the points within 0.5 m: negative when
  ghosts are weaker than real surfaces, unit-free so dBsm and magnitudes compare; NaN without
  RCS.

:func:`aggregate_stats` averages the per-frame scalars over the frames (distances and shares
over the frames where both clouds are non-empty, counts over all) and pools the radar ranges
and heights into histograms. :func:`compare` gives the relative deviation of one set of
statistics from references, and the 20 % band test against each and against their bracket.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from radar_diffusion_ros.core.attributes import rcs_rank
from radar_diffusion_ros.core.metrics import cloud_metrics, nn_distances

__all__ = [
    "HEIGHT_BINS",
    "RANGE_BINS",
    "STAT_KEYS",
    "STAT_LABELS",
    "Comparison",
    "RealismStats",
    "aggregate_stats",
    "compare",
    "frame_stats",
]

STAT_KEYS: tuple[str, ...] = (
    "cd",
    "mhd",
    "ucd",
    "radar_in_0.5",
    "radar_in_2",
    "lidar_in_1",
    "n_radar",
    "n_lidar",
    "range_median",
    "height_median",
    "moving_share",
    "rcs_rank_gap",
)
STAT_LABELS: dict[str, str] = {
    "cd": "CD 2D (m)",
    "mhd": "MHD 2D (m)",
    "ucd": "UCD 2D (m)",
    "radar_in_0.5": "radar within 0.5 m of LiDAR",
    "radar_in_2": "radar within 2 m of LiDAR",
    "lidar_in_1": "LiDAR within 1 m of radar",
    "n_radar": "radar points / frame in box",
    "n_lidar": "LiDAR ref. points / frame in box",
    "range_median": "radar range, median (m)",
    "height_median": "radar height above ground, median (m)",
    "moving_share": "radar points moving (|v_r comp.| > 0.5 m/s)",
    "rcs_rank_gap": "RCS rank, far-from-LiDAR minus near points",
}
# Scalars that need both clouds; the counts are defined for every frame.
_PAIR_KEYS = ("cd", "mhd", "ucd", "radar_in_0.5", "radar_in_2", "lidar_in_1")
_SHARE_KEYS = ("radar_in_0.5", "radar_in_2", "lidar_in_1")
RANGE_BINS = np.arange(0.0, 34.0 + 1e-9, 1.0)
HEIGHT_BINS = np.arange(-0.5, 2.5 + 1e-9, 0.1)  # the ground window is -0.3..2.2 m


def _xyz(points: np.ndarray) -> np.ndarray:
    a = np.asarray(points, dtype=np.float64)
    return a[:, :3] if a.ndim == 2 and len(a) else np.zeros((0, 3))


def frame_stats(
    radar: np.ndarray,
    lidar: np.ndarray,
    radar_height: float = 0.0,
    attributes: np.ndarray | None = None,
) -> dict[str, float | np.ndarray]:
    """Statistics of one frame: ``radar`` and ``lidar`` (N, >=3) in the radar frame, both
    already cropped to the box; ``radar_height`` (m above ground) turns z into a height;
    ``attributes`` (N, 2) RCS and compensated v_r of the radar points (NaN: unknown).

    Scalars as in :data:`STAT_KEYS` (NaN where a cloud is empty), plus the arrays
    ``ranges`` and ``heights`` of the radar points (for the histograms).
    """
    r, li = _xyz(radar), _xyz(lidar)
    m = cloud_metrics(r, li, dims=2)
    out: dict[str, float | np.ndarray] = {k: float(m[k]) for k in ("cd", "mhd", "ucd")}
    if len(r) and len(li):
        d_r = nn_distances(r, li, dims=2)
        d_l = nn_distances(li, r, dims=2)
        out["radar_in_0.5"] = float(np.mean(d_r <= 0.5))
        out["radar_in_2"] = float(np.mean(d_r <= 2.0))
        out["lidar_in_1"] = float(np.mean(d_l <= 1.0))
    else:
        out.update({k: math.nan for k in ("radar_in_0.5", "radar_in_2", "lidar_in_1")})
    out["n_radar"] = float(len(r))
    out["n_lidar"] = float(len(li))
    ranges = np.hypot(r[:, 0], r[:, 1]) if len(r) else np.zeros(0)
    heights = r[:, 2] + float(radar_height) if len(r) else np.zeros(0)
    out["range_median"] = float(np.median(ranges)) if len(r) else math.nan
    out["height_median"] = float(np.median(heights)) if len(r) else math.nan
    out["ranges"] = ranges
    out["heights"] = heights
    out["moving_share"] = out["rcs_rank_gap"] = math.nan
    if attributes is not None and len(r):
        rcs, v = np.asarray(attributes, np.float64)[:, 0], np.asarray(attributes)[:, 1]
        if np.isfinite(v).any():
            out["moving_share"] = float(np.mean(np.abs(v[np.isfinite(v)]) > 0.5))
        if np.isfinite(rcs).all() and len(li):
            rank = rcs_rank(rcs)
            far, near = d_r > 2.0, d_r <= 0.5
            if far.any() and near.any():
                out["rcs_rank_gap"] = float(rank[far].mean() - rank[near].mean())
    return out


@dataclass
class RealismStats:
    """Aggregated statistics of one data source (real or simulated)."""

    name: str
    values: dict[str, float]
    n_frames: int
    n_scored: int  # frames where both clouds were non-empty
    range_hist: np.ndarray = field(default_factory=lambda: np.zeros(len(RANGE_BINS) - 1))
    height_hist: np.ndarray = field(default_factory=lambda: np.zeros(len(HEIGHT_BINS) - 1))
    n_points: int = 0  # radar points pooled into the histograms
    radar_height: float = math.nan  # mean radar mount height of the frames (m)
    mount_below: bool | None = None  # a mount subset: radar below (True) / above the split


def aggregate_stats(
    name: str,
    per_frame: Iterable[Mapping[str, float | np.ndarray]],
    radar_height: float = math.nan,
) -> RealismStats:
    """Means over frames of the per-frame scalars; pooled medians and histograms of the
    radar ranges and heights (densities: each histogram sums to 1 over its bins).
    ``radar_height``: the source's mean mount height, kept for mount-matched comparisons."""
    rows = list(per_frame)
    values: dict[str, float] = {}
    scored = [r for r in rows if all(math.isfinite(float(r[k])) for k in _PAIR_KEYS)]
    for k in _PAIR_KEYS:
        values[k] = float(np.mean([r[k] for r in scored])) if scored else math.nan
    for k in ("n_radar", "n_lidar"):
        values[k] = float(np.mean([r[k] for r in rows])) if rows else math.nan
    for k in ("moving_share", "rcs_rank_gap"):  # over the frames that have the attribute
        known = [float(r[k]) for r in rows if math.isfinite(float(r.get(k, math.nan)))]
        values[k] = float(np.mean(known)) if known else math.nan
    ranges = np.concatenate([np.asarray(r["ranges"]) for r in rows]) if rows else np.zeros(0)
    heights = np.concatenate([np.asarray(r["heights"]) for r in rows]) if rows else np.zeros(0)
    values["range_median"] = float(np.median(ranges)) if len(ranges) else math.nan
    values["height_median"] = float(np.median(heights)) if len(heights) else math.nan

    def density(x: np.ndarray, bins: np.ndarray) -> np.ndarray:
        h, _ = np.histogram(np.clip(x, bins[0], bins[-1] - 1e-9), bins=bins)
        return h / max(h.sum(), 1)

    return RealismStats(
        name=name,
        values=values,
        n_frames=len(rows),
        n_scored=len(scored),
        range_hist=density(ranges, RANGE_BINS),
        height_hist=density(heights, HEIGHT_BINS),
        n_points=len(ranges),
        radar_height=float(radar_height),
    )


@dataclass(frozen=True)
class Comparison:
    """One statistic of a candidate against references (relative deviations, band tests)."""

    key: str
    value: float
    refs: dict[str, float]
    deviation: dict[str, float]  # (value - ref) / |ref| per reference
    passed: dict[str, bool]  # |deviation| <= tol per reference
    bracket: tuple[float, float]  # [min ref - tol |min ref|, max ref + tol |max ref|]
    in_bracket: bool


def _rel(value: float, ref: float) -> float:
    if not (math.isfinite(value) and math.isfinite(ref)):
        return math.nan
    if ref == 0:
        return 0.0 if value == 0 else math.inf
    return (value - ref) / abs(ref)


def compare(
    candidate: RealismStats, refs: Sequence[RealismStats], tol: float = 0.2
) -> list[Comparison]:
    """Per statistic: the deviation from each reference and the 20 % (``tol``) band tests.

    The bracket band is ``[lo - tol |lo|, hi + tol |hi|]`` with lo/hi the smallest and
    largest reference value: where the references disagree, a candidate between them (or
    within ``tol`` of the nearer one) passes it. With one reference it is that one's band.
    """
    out = []
    for k in STAT_KEYS:
        v = candidate.values[k]
        rv = {r.name: r.values[k] for r in refs}
        dev = {n: _rel(v, x) for n, x in rv.items()}
        ok = {n: bool(math.isfinite(d) and abs(d) <= tol + 1e-12) for n, d in dev.items()}
        finite = [x for x in rv.values() if math.isfinite(x)]
        if finite and math.isfinite(v):
            lo, hi = min(finite), max(finite)
            band = (lo - tol * abs(lo), hi + tol * abs(hi))
            if k in _SHARE_KEYS:  # a share cannot leave [0, 1]
                band = (max(band[0], 0.0), min(band[1], 1.0))
            inside = band[0] - 1e-12 <= v <= band[1] + 1e-12
        else:
            band, inside = (math.nan, math.nan), False
        out.append(Comparison(k, v, rv, dev, ok, band, inside))
    return out
