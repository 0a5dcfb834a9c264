"""LiDAR ground removal with Patchwork++ (paper III-A), plus an object-contact guard.

Patchwork++ fits ground planes in concentric zones around the sensor, so the points it
calls ground include the bottom ~th_dist of everything standing on the ground (wall
bases, wheels, feet). The guard gives those back: a ground point is re-labelled as an
object when a non-ground point lies a little above it in the same small (x, y) cell.
Ground next to an object, which the guard may also keep, is hidden under that object in
a bird's-eye view anyway.

Each call builds a fresh estimator: Patchwork++ adapts its thresholds to the frames it
has seen, which makes results depend on unrelated earlier frames (another sequence, the
previous test); a fresh one is deterministic and costs ~0.1 ms. Its near-ring elevation
thresholds, which would otherwise start at "anything below the sensor", are set from the
sensor height (``GroundConfig.elevation_margins``) so that a car right beside the ego is
not taken for ground; the temporal ground revert, which undoes exactly that for flat car
roofs, is off unless ``temporal_revert``.
"""

from __future__ import annotations

import os
import sys
import threading

import numpy as np

from radar_diffusion_ros.config import GroundConfig
from radar_diffusion_ros.errors import InputError

__all__ = ["ground_mask", "remove_ground"]

_QUIET = threading.Lock()


def _estimator(cfg: GroundConfig):
    """A fresh Patchwork++ estimator for ``cfg`` (its constructor's stdout banner muted)."""
    import pypatchworkpp

    params = pypatchworkpp.Parameters()
    params.sensor_height = float(cfg.sensor_height)
    params.max_range = float(cfg.max_range)
    params.min_range = float(cfg.min_range)
    params.th_dist = float(cfg.th_dist)
    params.num_iter = int(cfg.num_iter)
    params.uprightness_thr = float(cfg.uprightness_thr)
    params.elevation_thr = [m - float(cfg.sensor_height) for m in cfg.elevation_margins]
    params.enable_TGR = bool(cfg.temporal_revert)
    params.verbose = False
    with _QUIET:
        sys.stdout.flush()
        try:
            fd = sys.stdout.fileno()
        except (AttributeError, OSError, ValueError):
            fd = None  # stdout replaced (pytest capture): nothing to mute at fd level
        if fd is None:
            return pypatchworkpp.patchworkpp(params)
        saved = os.dup(fd)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), fd)
                return pypatchworkpp.patchworkpp(params)
        finally:
            os.dup2(saved, fd)
            os.close(saved)


def _contact_guard(
    xyz: np.ndarray, ground: np.ndarray, cell: float, lo: float, hi: float
) -> np.ndarray:
    """Ground mask minus ground points with a non-ground point lo..hi m above, same cell."""
    gi = np.nonzero(ground)[0]
    ng = np.nonzero(~ground)[0]
    if len(gi) == 0 or len(ng) == 0:
        return ground
    ij = np.floor(xyz[:, :2] / cell).astype(np.int64)
    _, cell_id = np.unique(ij[:, 0] * 4_000_037 + ij[:, 1], return_inverse=True)
    # One sortable key per point: cell id, then height (heights offset to be positive).
    z = xyz[:, 2].astype(np.float64)
    z = z - z.min() + 1.0
    span = float(z.max()) + hi + 1.0
    key = cell_id.astype(np.float64) * span + z
    above = np.sort(key[ng])
    n = np.searchsorted(above, key[gi] + hi, side="right") - np.searchsorted(
        above, key[gi] + lo, side="left"
    )
    out = ground.copy()
    out[gi[n > 0]] = False
    return out


def ground_mask(points: np.ndarray, cfg: GroundConfig) -> np.ndarray:
    """(N,) bool: True for ground points of an (N, >=3) LiDAR-frame cloud (x, y, z[, i]).

    Points with a non-finite coordinate are never ground (and :func:`remove_ground` drops them).
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise InputError(f"remove_ground: expected an (N, >=3) array, got shape {pts.shape}")
    n = len(pts)
    if n == 0 or not cfg.enabled:
        return np.zeros(n, dtype=bool)
    finite = np.all(np.isfinite(pts[:, :3]), axis=1)
    idx = np.nonzero(finite)[0]
    ground = np.zeros(n, dtype=bool)
    if len(idx) == 0:
        return ground
    xyzi = np.zeros((len(idx), 4), dtype=np.float32)
    xyzi[:, : min(pts.shape[1], 4)] = pts[idx, :4]
    xyzi[:, 3] = np.nan_to_num(xyzi[:, 3], nan=0.0, posinf=0.0, neginf=0.0)
    est = _estimator(cfg)
    est.estimateGround(xyzi)
    g = np.zeros(len(idx), dtype=bool)
    g_idx = np.asarray(est.getGroundIndices(), dtype=np.int64)
    g[g_idx[(g_idx >= 0) & (g_idx < len(idx))]] = True
    if cfg.contact_guard:
        lo, hi = cfg.guard_band
        g = _contact_guard(xyzi[:, :3], g, cfg.guard_cell, lo, hi)
    ground[idx] = g
    return ground


def remove_ground(points: np.ndarray, cfg: GroundConfig) -> np.ndarray:
    """(N,) bool mask of the points to keep: not ground, and finite.

    ``points`` is an (N, >=3) array in the LiDAR frame (x, y, z, optional intensity);
    with ``cfg.enabled`` False every finite point is kept; empty input gives an empty mask.
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise InputError(f"remove_ground: expected an (N, >=3) array, got shape {pts.shape}")
    if len(pts) == 0:
        return np.zeros(0, dtype=bool)
    finite = np.all(np.isfinite(pts[:, :3]), axis=1)
    if not cfg.enabled:
        return finite
    return finite & ~ground_mask(pts, cfg)
