"""Point-cloud registration (small_gicp) and the paper's registration metrics (IV-D).

``register`` estimates T_target_source, the transform that maps source points into the
target frame (the same convention as ``geometry.relative(T_world_src, T_world_tgt)``), so
its result compares directly with the ground-truth relative pose of a scan pair.

Metrics, as in the paper: RTE = |t_est - t_gt| (m); RRE = geodesic angle of
R_est^T R_gt (deg); a pair is a success when RRE < 5 deg and RTE < 0.5 m; recall RR is the
fraction of successful pairs; RTE/RRE are reported as means over the successful pairs and
over all pairs. A pair whose registration could not run at all (``register`` raised) should
be recorded as (nan, nan): it counts as a failure for the recall and is left out of the
"all" means (which cannot include it), and ``registration_summary`` reports how many.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import small_gicp

from radar_diffusion_ros.errors import InputError

__all__ = [
    "REGISTRATION_TYPES",
    "register",
    "registration_summary",
    "relative_errors",
]

REGISTRATION_TYPES: tuple[str, ...] = ("ICP", "PLANE_ICP", "GICP", "VGICP")


def _as_xyz(points: np.ndarray, name: str) -> np.ndarray:
    """(N, 3) float64 from (N, >=3), or from (N, 2) with z = 0 (2D clouds)."""
    arr = np.asarray(points)
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise InputError(f"register: {name} must be an (N, >=2) array, got shape {arr.shape}")
    xyz = np.zeros((arr.shape[0], 3), dtype=np.float64)
    k = min(arr.shape[1], 3)
    xyz[:, :k] = arr[:, :k]
    if not np.all(np.isfinite(xyz)):
        raise InputError(f"register: {name} contains non-finite coordinates")
    return xyz


def _as_pose(T: np.ndarray | None, name: str) -> np.ndarray:
    if T is None:
        return np.eye(4)
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"registration: {name} must be a finite 4x4 matrix, got shape {T.shape}")
    return T


def register(
    source_pts: np.ndarray,
    target_pts: np.ndarray,
    init: np.ndarray | None = None,
    *,
    registration_type: str = "GICP",
    downsampling_resolution: float = 0.25,
    max_correspondence_distance: float = 1.0,
    voxel_resolution: float = 1.0,
    num_neighbors: int = 10,
    max_iterations: int = 30,
    num_threads: int = 1,
    min_points: int = 10,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Align source to target; returns (T_target_source 4x4, info).

    ``init`` is the initial guess of T_target_source (identity if None). Both clouds are
    voxel-downsampled at ``downsampling_resolution`` (m) and get covariances from
    ``num_neighbors`` neighbours; ``voxel_resolution`` is used by VGICP only. Columns past
    xyz are ignored; (N, 2) clouds are treated as z = 0. Raises InputError when a cloud has
    fewer than ``min_points`` points after downsampling, where a 6-DoF fit is meaningless.

    info: converged, iterations, num_inliers, error (final cost), n_source / n_target
    (input points), n_source_down / n_target_down (after downsampling), inlier_ratio
    (inliers / downsampled source points).
    """
    if registration_type not in REGISTRATION_TYPES:
        raise InputError(
            f"register: registration_type must be one of {REGISTRATION_TYPES}, "
            f"got {registration_type!r}"
        )
    if downsampling_resolution <= 0 or max_correspondence_distance <= 0 or voxel_resolution <= 0:
        raise InputError("register: resolutions and max_correspondence_distance must be > 0")
    src, tgt = _as_xyz(source_pts, "source_pts"), _as_xyz(target_pts, "target_pts")
    T0 = _as_pose(init, "init")
    if min(len(src), len(tgt)) < min_points:
        raise InputError(
            f"register: need >= {min_points} points per cloud, got source {len(src)}, "
            f"target {len(tgt)}"
        )
    tgt_pc, tgt_tree = small_gicp.preprocess_points(
        tgt, downsampling_resolution, num_neighbors=num_neighbors, num_threads=num_threads
    )
    src_pc, _ = small_gicp.preprocess_points(
        src, downsampling_resolution, num_neighbors=num_neighbors, num_threads=num_threads
    )
    n_src_down, n_tgt_down = src_pc.size(), tgt_pc.size()
    if min(n_src_down, n_tgt_down) < min_points:
        raise InputError(
            f"register: after downsampling at {downsampling_resolution} m only "
            f"{n_src_down} source / {n_tgt_down} target points remain (< {min_points})"
        )
    common = dict(
        init_T_target_source=T0,
        max_correspondence_distance=max_correspondence_distance,
        num_threads=num_threads,
        max_iterations=max_iterations,
    )
    if registration_type == "VGICP":
        voxelmap = small_gicp.GaussianVoxelMap(voxel_resolution)
        voxelmap.insert(tgt_pc)
        result = small_gicp.align(voxelmap, src_pc, **common)
    else:
        result = small_gicp.align(
            tgt_pc, src_pc, tgt_tree, registration_type=registration_type, **common
        )
    info = {
        "converged": bool(result.converged),
        "iterations": int(result.iterations),
        "num_inliers": int(result.num_inliers),
        "error": float(result.error),
        "n_source": len(src),
        "n_target": len(tgt),
        "n_source_down": int(n_src_down),
        "n_target_down": int(n_tgt_down),
        "inlier_ratio": float(result.num_inliers) / max(n_src_down, 1),
    }
    return np.array(result.T_target_source, dtype=np.float64), info


def relative_errors(T_est: np.ndarray, T_gt: np.ndarray) -> tuple[float, float]:
    """(RTE in m, RRE in deg) between an estimated and a ground-truth transform.

    RTE = |t_est - t_gt|; RRE = rotation angle of R_est^T R_gt, computed with atan2 so it
    stays accurate near 0 and 180 deg (arccos of the trace does not).
    """
    A, B = _as_pose(T_est, "T_est"), _as_pose(T_gt, "T_gt")
    rte = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    R = A[:3, :3].T @ B[:3, :3]
    cos = 0.5 * (np.trace(R) - 1.0)
    sin = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return rte, math.degrees(math.atan2(sin, cos))


def registration_summary(
    errors: Iterable[tuple[float, float]],
    rte_threshold: float = 0.5,
    rre_threshold: float = 5.0,
) -> dict[str, float | int]:
    """Recall and mean errors over (rte_m, rre_deg) pairs, as in the paper's table.

    success: RRE < rre_threshold and RTE < rte_threshold (strict). Keys: n, n_success,
    n_invalid (pairs with a non-finite error, counted as failures), recall (n_success / n),
    rte_success / rre_success (means over successful pairs), rte_all / rre_all (means over
    all pairs with finite errors). Means over no pair are NaN, as is the recall of no pair.
    """
    arr = np.asarray(list(errors), dtype=np.float64).reshape(-1, 2)
    n = len(arr)
    finite = np.all(np.isfinite(arr), axis=1)
    ok = finite & (arr[:, 0] < rte_threshold) & (arr[:, 1] < rre_threshold)

    def mean(col: int, mask: np.ndarray) -> float:
        return float(arr[mask, col].mean()) if mask.any() else math.nan

    return {
        "n": n,
        "n_success": int(ok.sum()),
        "n_invalid": int((~finite).sum()),
        "recall": float(ok.sum()) / n if n else math.nan,
        "rte_success": mean(0, ok),
        "rre_success": mean(1, ok),
        "rte_all": mean(0, finite),
        "rre_all": mean(1, finite),
    }
