"""Classical, nothing-learned radar densification: the rows every learned model must beat.

- :func:`dilate`: every radar point copied onto a ``size x size`` grid ``spacing`` apart in
  x and y (same z), the trivial densifier of the real-data comparison.
- :func:`remove_outliers`: radius outlier removal in the ground plane: a point with fewer
  than ``min_neighbours`` other points within ``radius`` is taken for a ghost (multipath and
  clutter are isolated; real structure returns come in groups, more so over 5 frames).
"""

from __future__ import annotations

import numpy as np

__all__ = ["dilate", "outlier_filter_dilate", "remove_outliers"]


def dilate(points: np.ndarray, spacing: float = 0.25, size: int = 3) -> np.ndarray:
    """(N * size^2, C) copies of ``points`` shifted over a ``size x size`` grid in (x, y)."""
    points = np.asarray(points)
    if size < 1 or size % 2 == 0:
        raise ValueError(f"dilate: size must be odd and >= 1, got {size}")
    half = size // 2
    offsets = np.arange(-half, half + 1, dtype=np.float64) * spacing
    dx, dy = np.meshgrid(offsets, offsets, indexing="ij")
    out = np.repeat(points[None], size * size, axis=0)  # (size^2, N, C)
    out[..., 0] += dx.reshape(-1, 1).astype(points.dtype)
    out[..., 1] += dy.reshape(-1, 1).astype(points.dtype)
    return out.reshape(-1, points.shape[1])


def remove_outliers(points: np.ndarray, radius: float = 1.0, min_neighbours: int = 2) -> np.ndarray:
    """Points with at least ``min_neighbours`` others within ``radius`` m in (x, y)."""
    points = np.asarray(points)
    if len(points) == 0 or min_neighbours <= 0:
        return points
    from scipy.spatial import cKDTree

    xy = points[:, :2].astype(np.float64)
    counts = cKDTree(xy).query_ball_point(xy, r=radius, return_length=True) - 1
    return points[counts >= min_neighbours]


def outlier_filter_dilate(
    points: np.ndarray,
    radius: float = 1.0,
    min_neighbours: int = 2,
    spacing: float = 0.25,
    size: int = 3,
) -> np.ndarray:
    """Radius outlier removal, then :func:`dilate` of what is left."""
    return dilate(remove_outliers(points, radius, min_neighbours), spacing, size)
