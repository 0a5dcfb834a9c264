"""What a 5-frame radar buffer sees: multi-frame realism statistics (pure numpy).

The single-frame report (:mod:`radar_diffusion_ros.core.realism`) cannot tell whether a
simulator's clutter and ghosts behave like real ones over time: the models see the last
``num_frames`` scans moved into the newest frame, so what matters is how much of a scan
comes back in the next one after ego-motion, and how much of the buffer is isolated
(no persistent structure near it). Per frame, in 2D (x, y) and in the frame's own radar
frame, from its points in the BEV box and FOV wedge of ``bev.in_radar_frame(radar_height)``
(``core.bev.pixel_indices`` and ``fov_mask``):

- ``n_box``: points in the box;
- ``range_median``: median horizontal range sqrt(x^2 + y^2) (m);
- ``lateral_iqr``: lateral spread, the inter-quartile range of y (m): robust to the few
  far-off-axis points of a ~100-point scan, where a standard deviation is not;
- ``persist_0.5``: share of the frame's points with a point of the previous frame within
  0.5 m after ego-motion (NaN for an empty frame, or without a previous frame or motion);
- ``isolated_1``: share of all points of the full buffer (this frame and the ``num_frames
  - 1`` before it, moved into this frame, each cropped to the box of its own frame) with no
  point of any *other* buffer frame within 1 m (NaN until the buffer is full);
- ``ego_step``: the ego translation from the previous frame (m), context for the two
  above (a slow car re-observes the same spots; NaN without motion).

``motions[i]`` is T_prev_cur of frame i (maps frame i's points into frame i-1, as
``geometry.relative(T_world_i, T_world_prev)``), or None where frame i starts a new
chain (first frame, sequence break, unknown motion): no buffer reaches across a None.
:func:`aggregate_buffer_stats` averages each statistic over the frames where it is defined;
:func:`compare_buffer` gives the relative deviation of a candidate from a reference.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from radar_diffusion_ros.config import BEVConfig
from radar_diffusion_ros.core.geometry import invert
from radar_diffusion_ros.core.metrics import nn_distances
from radar_diffusion_ros.errors import InputError

__all__ = [
    "BUFFER_KEYS",
    "BUFFER_LABELS",
    "BufferComparison",
    "BufferStats",
    "aggregate_buffer_stats",
    "buffer_frame_stats",
    "compare_buffer",
    "crop_to_box",
]

BUFFER_KEYS: tuple[str, ...] = (
    "n_box",
    "range_median",
    "lateral_iqr",
    "persist_0.5",
    "isolated_1",
    "ego_step",
)
BUFFER_LABELS: dict[str, str] = {
    "n_box": "points / frame in box",
    "range_median": "range, per-frame median (m)",
    "lateral_iqr": "lateral spread, IQR of y (m)",
    "persist_0.5": "points with a previous-frame point within 0.5 m",
    "isolated_1": "buffer points isolated (nothing within 1 m in other 4 frames)",
    "ego_step": "ego translation / frame (m)",
}


def _points(cloud: np.ndarray, i: int) -> np.ndarray:
    a = np.asarray(cloud, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] < 3:
        raise InputError(f"buffer stats: frame {i} must be an (N, >=3) array, got {a.shape}")
    if not np.all(np.isfinite(a[:, :3])):
        raise InputError(f"buffer stats: frame {i} has non-finite coordinates")
    return a[:, :3]


def _motion(T: np.ndarray | None, i: int) -> np.ndarray | None:
    if T is None:
        return None
    M = np.asarray(T, dtype=np.float64)
    if M.shape != (4, 4) or not np.all(np.isfinite(M)):
        raise InputError(f"buffer stats: motion of frame {i} must be a finite 4x4 or None")
    return M


def crop_to_box(
    points: np.ndarray, bev: BEVConfig, radar_height: float | None = None
) -> np.ndarray:
    """The (N, 3) points of one radar-frame cloud inside the BEV box and FOV wedge of
    ``bev`` at the radar's mount ``radar_height`` (what a BEV of that frame can show)."""
    from radar_diffusion_ros.core.bev import fov_mask, pixel_indices

    p = np.asarray(points, dtype=np.float64)[:, :3]
    cfg = bev.in_radar_frame(radar_height)
    _, _, inside = pixel_indices(p, cfg)
    return p[inside & fov_mask(p, cfg)]


def _moved_xy(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """x, y of ``points`` after the full 3D rigid motion ``T`` (a pitched or rolled motion
    also moves points horizontally)."""
    return points @ T[:2, :3].T + T[:2, 3]


def buffer_frame_stats(
    frames: Sequence[np.ndarray],
    motions: Sequence[np.ndarray | None],
    bev: BEVConfig | None = None,
    radar_heights: float | Sequence[float | None] | None = None,
    num_frames: int | None = None,
    persist_radius: float = 0.5,
    isolated_radius: float = 1.0,
) -> list[dict[str, float]]:
    """Per-frame statistics (:data:`BUFFER_KEYS`) of a radar sequence.

    ``frames``: (N, >=3) clouds, each in its own radar frame; ``motions``: T_prev_cur per
    frame or None (see the module docstring); ``bev``: the box (default ``BEVConfig()``);
    ``radar_heights``: one mount height (m) or one per frame, for a ground-referenced
    ``bev``; ``num_frames``: buffer length (default ``bev.num_frames``, 5).
    """
    bev = bev or BEVConfig()
    n_buf = int(num_frames or bev.num_frames)
    if len(frames) != len(motions):
        raise InputError(f"buffer stats: {len(frames)} frames but {len(motions)} motions")
    if n_buf < 2:
        raise InputError(f"buffer stats: num_frames must be >= 2, got {n_buf}")
    if not (persist_radius > 0 and isolated_radius > 0):
        raise InputError("buffer stats: radii must be > 0")
    if radar_heights is None or isinstance(radar_heights, (int, float)):
        heights: list[float | None] = [radar_heights] * len(frames)  # type: ignore[list-item]
    else:
        heights = list(radar_heights)
        if len(heights) != len(frames):
            raise InputError(f"buffer stats: {len(frames)} frames but {len(heights)} heights")
    boxed = [crop_to_box(_points(f, i), bev, heights[i]) for i, f in enumerate(frames)]
    moves = [_motion(T, i) for i, T in enumerate(motions)]
    rows: list[dict[str, float]] = []
    for i, cur in enumerate(boxed):
        # T_i_j of the frames j < i reachable without crossing a None, newest first
        back: list[tuple[int, np.ndarray]] = []
        T = np.eye(4)  # T_j_i: maps frame i into frame j
        j = i
        while j > 0 and len(back) < n_buf - 1 and moves[j] is not None:
            T = moves[j] @ T  # T_{j-1}_i = T_{j-1}_j @ T_j_i
            j -= 1
            back.append((j, invert(T)))
        row = _one_frame(cur, boxed, back, n_buf, persist_radius, isolated_radius)
        step = moves[i]
        row["ego_step"] = math.nan if step is None else float(np.linalg.norm(step[:3, 3]))
        rows.append(row)
    return rows


def _one_frame(
    cur: np.ndarray,
    boxed: Sequence[np.ndarray],
    back: Sequence[tuple[int, np.ndarray]],
    n_buf: int,
    persist_radius: float,
    isolated_radius: float,
) -> dict[str, float]:
    xy = cur[:, :2]
    out = {
        "n_box": float(len(cur)),
        "range_median": float(np.median(np.hypot(xy[:, 0], xy[:, 1]))) if len(cur) else math.nan,
        "lateral_iqr": math.nan,
        "persist_0.5": math.nan,
        "isolated_1": math.nan,
    }
    if len(cur) >= 2:
        q1, q3 = np.percentile(xy[:, 1], [25.0, 75.0])
        out["lateral_iqr"] = float(q3 - q1)
    older = [_moved_xy(boxed[j], T) for j, T in back]  # T_i_j, newest first
    if older and len(cur):  # an empty previous frame: nothing persists (inf distances)
        d = nn_distances(xy, older[0], dims=2)
        out["persist_0.5"] = float(np.mean(d <= persist_radius))
    if len(older) == n_buf - 1:
        buf = [xy, *older]
        total = sum(len(b) for b in buf)
        if total:
            isolated = 0
            for k, b in enumerate(buf):
                rest = [o for m, o in enumerate(buf) if m != k and len(o)]
                if not len(b):
                    continue
                if not rest:
                    isolated += len(b)
                    continue
                d = nn_distances(b, np.concatenate(rest), dims=2)
                isolated += int(np.sum(d > isolated_radius))
            out["isolated_1"] = isolated / total
    return out


@dataclass(frozen=True)
class BufferStats:
    """Aggregated buffer statistics of one source; ``n_defined``: frames per statistic."""

    name: str
    values: dict[str, float]
    n_frames: int
    n_defined: dict[str, int]
    note: str = ""


def aggregate_buffer_stats(
    name: str, rows: Iterable[Mapping[str, float]], note: str = ""
) -> BufferStats:
    """Mean over frames of each statistic, over the frames where it is defined (finite;
    a missing key counts as undefined)."""
    rows = list(rows)
    values, n_defined = {}, {}
    for k in BUFFER_KEYS:
        x = np.array([float(r.get(k, math.nan)) for r in rows], dtype=np.float64)
        x = x[np.isfinite(x)]
        values[k] = float(x.mean()) if len(x) else math.nan
        n_defined[k] = len(x)
    return BufferStats(name, values, len(rows), n_defined, note)


@dataclass(frozen=True)
class BufferComparison:
    """One statistic of a candidate against a reference."""

    key: str
    value: float
    ref: float
    deviation: float  # (value - ref) / |ref|
    passed: bool  # |deviation| <= tol


def compare_buffer(
    candidate: BufferStats, ref: BufferStats, tol: float = 0.2
) -> list[BufferComparison]:
    """Per statistic: relative deviation of ``candidate`` from ``ref`` and the band test."""
    out = []
    for k in BUFFER_KEYS:
        v, r = candidate.values[k], ref.values[k]
        if not (math.isfinite(v) and math.isfinite(r)):
            dev = math.nan
        elif r == 0:
            dev = 0.0 if v == 0 else math.inf
        else:
            dev = (v - r) / abs(r)
        out.append(BufferComparison(k, v, r, dev, bool(math.isfinite(dev) and abs(dev) <= tol)))
    return out
