"""Point-cloud quality metrics of the paper (IV-C): CD, MHD, UCD, UMHD.

All distances are Euclidean nearest-neighbour distances in metres (scipy cKDTree). With
``dims=2`` only (x, y) are used, as in the paper's 2D tables; ``dims=3`` uses (x, y, z).
Columns beyond the used ones (intensity, ...) are ignored.

- CD   = 0.5 * mean_{a in A} d(a, B) + 0.5 * mean_{b in B} d(b, A)
- MHD  = max(median_{a in A} d(a, B), median_{b in B} d(b, A))
- UCD  = mean over reference (LiDAR) points of the distance to the predicted cloud
- UMHD = median of the same distances

UCD/UMHD are deliberately one-way: predicted points with no LiDAR counterpart (radar sees
through occlusions) are not penalised, missing LiDAR structure is.

Empty-cloud policy. A frame where the prediction or the reference has no point has no
meaningful value for any of the four metrics (a mean over no distances, or distances to
nothing), so every metric of that frame is NaN, never 0 or inf. ``cloud_metrics`` also
returns the point counts, and ``aggregate_metrics`` averages over the frames where both
clouds are non-empty and reports how many frames were left out and why (``n_empty_pred``:
the model produced nothing although LiDAR saw something, a failure a report must show;
``n_empty_ref``: no LiDAR, the frame cannot be scored). The frame means are therefore never
silently corrupted by NaN, and the left-out frames stay visible.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np
from scipy.spatial import cKDTree

from radar_diffusion_ros.errors import InputError

__all__ = [
    "METRIC_KEYS",
    "aggregate_metrics",
    "chamfer_distance",
    "cloud_metrics",
    "metrics_from_distances",
    "modified_hausdorff_distance",
    "nn_distances",
    "unidirectional_chamfer_distance",
    "unidirectional_mhd",
]

METRIC_KEYS: tuple[str, ...] = ("cd", "mhd", "ucd", "umhd")


def _coords(points: np.ndarray, dims: int, name: str) -> np.ndarray:
    """The first ``dims`` columns as float64, validated (shape, finiteness)."""
    if dims not in (2, 3):
        raise InputError(f"metrics: dims must be 2 or 3, got {dims!r}")
    arr = np.asarray(points)
    if (arr.ndim == 2 and arr.shape[0] == 0) or (arr.ndim == 1 and arr.size == 0):
        return np.zeros((0, dims), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < dims:
        raise InputError(
            f"metrics: {name} must be an (N, >={dims}) array for dims={dims}, got shape {arr.shape}"
        )
    xyz = arr[:, :dims].astype(np.float64)
    if not np.all(np.isfinite(xyz)):
        raise InputError(f"metrics: {name} contains non-finite coordinates")
    return xyz


def _nn(src: np.ndarray, dst: np.ndarray, workers: int) -> np.ndarray:
    """Distances of each src row to its nearest dst row (validated float64 inputs)."""
    if len(src) == 0:
        return np.zeros(0, dtype=np.float64)
    if len(dst) == 0:
        return np.full(len(src), np.inf)
    dist, _ = cKDTree(dst).query(src, k=1, workers=workers)
    return np.asarray(dist, dtype=np.float64)


def nn_distances(src: np.ndarray, dst: np.ndarray, dims: int = 3, workers: int = 1) -> np.ndarray:
    """d(s, dst) for every point s of src, in metres.

    An empty src gives an empty array; a non-empty src against an empty dst gives inf
    (the distance to the empty set), which the metric functions below turn into NaN.
    """
    return _nn(_coords(src, dims, "src"), _coords(dst, dims, "dst"), workers)


def _cd(d_ab: np.ndarray, d_ba: np.ndarray) -> float:
    if len(d_ab) == 0 or len(d_ba) == 0:
        return math.nan
    return float(0.5 * d_ab.mean() + 0.5 * d_ba.mean())


def _mhd(d_ab: np.ndarray, d_ba: np.ndarray) -> float:
    if len(d_ab) == 0 or len(d_ba) == 0:
        return math.nan
    return float(max(np.median(d_ab), np.median(d_ba)))


def _one_way(d_ref_pred: np.ndarray, n_pred: int, reducer) -> float:
    if len(d_ref_pred) == 0 or n_pred == 0:
        return math.nan
    return float(reducer(d_ref_pred))


def chamfer_distance(a: np.ndarray, b: np.ndarray, dims: int = 3, workers: int = 1) -> float:
    """Symmetric Chamfer distance (mean of the two directional means); NaN if a cloud is empty."""
    A, B = _coords(a, dims, "a"), _coords(b, dims, "b")
    return _cd(_nn(A, B, workers), _nn(B, A, workers))


def modified_hausdorff_distance(
    a: np.ndarray, b: np.ndarray, dims: int = 3, workers: int = 1
) -> float:
    """Max of the two directional median distances; NaN if a cloud is empty."""
    A, B = _coords(a, dims, "a"), _coords(b, dims, "b")
    return _mhd(_nn(A, B, workers), _nn(B, A, workers))


def unidirectional_chamfer_distance(
    pred: np.ndarray, ref: np.ndarray, dims: int = 3, workers: int = 1
) -> float:
    """Mean distance from reference (LiDAR) points to the prediction; NaN if a cloud is empty."""
    P, R = _coords(pred, dims, "pred"), _coords(ref, dims, "ref")
    return _one_way(_nn(R, P, workers), len(P), np.mean)


def unidirectional_mhd(pred: np.ndarray, ref: np.ndarray, dims: int = 3, workers: int = 1) -> float:
    """Median distance from reference (LiDAR) points to the prediction; NaN if a cloud is empty."""
    P, R = _coords(pred, dims, "pred"), _coords(ref, dims, "ref")
    return _one_way(_nn(R, P, workers), len(P), np.median)


def cloud_metrics(
    pred: np.ndarray, ref: np.ndarray, dims: int = 2, workers: int = 1
) -> dict[str, float | int]:
    """CD, MHD, UCD, UMHD of one frame, with both nearest-neighbour queries done once.

    ``pred`` is the enhanced (or raw radar) cloud, ``ref`` the LiDAR cloud. Returns
    ``{"cd", "mhd", "ucd", "umhd"}`` (floats, metres; all NaN if a cloud is empty) plus
    ``"n_pred"`` and ``"n_ref"`` (point counts), which ``aggregate_metrics`` uses.
    """
    P, R = _coords(pred, dims, "pred"), _coords(ref, dims, "ref")
    return metrics_from_distances(_nn(P, R, workers), _nn(R, P, workers))


def metrics_from_distances(
    d_pred_ref: np.ndarray, d_ref_pred: np.ndarray
) -> dict[str, float | int]:
    """:func:`cloud_metrics` from the two nearest-neighbour distance arrays
    (:func:`nn_distances` pred -> ref and ref -> pred), for callers that use them again."""
    d_pr, d_rp = np.asarray(d_pred_ref, np.float64), np.asarray(d_ref_pred, np.float64)
    return {
        "cd": _cd(d_pr, d_rp),
        "mhd": _mhd(d_pr, d_rp),
        "ucd": _one_way(d_rp, len(d_pr), np.mean),
        "umhd": _one_way(d_rp, len(d_pr), np.median),
        "n_pred": len(d_pr),
        "n_ref": len(d_rp),
    }


def aggregate_metrics(per_frame: Iterable[Mapping[str, float | int]]) -> dict[str, float | int]:
    """Mean of each metric over the frames that could be scored, and the left-out counts.

    A frame is scored when all four metrics are finite. Left-out frames are counted in
    ``n_empty_ref`` (no reference points), ``n_empty_pred`` (reference but no prediction)
    or ``n_invalid`` (non-finite for another reason, e.g. a dict without counts). With no
    scored frame the means are NaN. Keys: cd, mhd, ucd, umhd, n_frames, n_valid,
    n_empty_pred, n_empty_ref, n_invalid.
    """
    rows: list[list[float]] = []
    n_frames = n_empty_pred = n_empty_ref = n_invalid = 0
    for i, frame in enumerate(per_frame):
        n_frames += 1
        missing = [k for k in METRIC_KEYS if k not in frame]
        if missing:
            raise InputError(f"aggregate_metrics: frame {i} lacks keys {missing}")
        values = [float(frame[k]) for k in METRIC_KEYS]
        if all(math.isfinite(v) for v in values):
            rows.append(values)
        elif frame.get("n_ref", -1) == 0:
            n_empty_ref += 1
        elif frame.get("n_pred", -1) == 0:
            n_empty_pred += 1
        else:
            n_invalid += 1
    means = np.mean(np.asarray(rows), axis=0) if rows else [math.nan] * len(METRIC_KEYS)
    out: dict[str, float | int] = {k: float(v) for k, v in zip(METRIC_KEYS, means, strict=True)}
    out.update(
        n_frames=n_frames,
        n_valid=len(rows),
        n_empty_pred=n_empty_pred,
        n_empty_ref=n_empty_ref,
        n_invalid=n_invalid,
    )
    return out
