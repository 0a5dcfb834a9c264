"""Bird's-eye-view height images (paper III-A): FOV crop, rasterise, decode, aggregate.

Image layout: row 0 is the far edge (x = x_range[1]), column 0 the left edge
(y = y_range[1]), so an image reads like a map with the sensor at the bottom centre.
BEVs are uint8 grey levels; 0 means blank. Models work on ``bev / 255``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from radar_diffusion_ros.config import BEVConfig
from radar_diffusion_ros.core.geometry import relative, transform_points
from radar_diffusion_ros.errors import InputError

__all__ = [
    "ATTRIBUTE_CHANNELS",
    "BUFFER_CHANNELS",
    "POINT_CHANNELS",
    "aggregate",
    "decode",
    "extra_channels",
    "far_ramp",
    "fov_image_mask",
    "fov_mask",
    "grey_to_heights",
    "heights_to_grey",
    "pixel_indices",
    "rasterise",
]


def _need_radar_frame(cfg: BEVConfig) -> None:
    # A ground-referenced window is a height above the ground, not a radar-frame z: using it
    # as one would cut the wrong slice silently, so it must be resolved with its mount first.
    if cfg.z_reference != "sensor":
        raise InputError(
            "BEV geometry is ground-referenced: resolve it with bev.in_radar_frame(radar_height)"
        )


def fov_mask(points: np.ndarray, cfg: BEVConfig) -> np.ndarray:
    """Boolean mask of points inside the shared horizontal FOV, |atan2(y, x)| <= fov_deg."""
    yaw = np.degrees(np.arctan2(points[:, 1], points[:, 0]))
    return np.abs(yaw) <= cfg.fov_deg


@lru_cache(maxsize=8)
def _pixel_centres(cfg: BEVConfig) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of every pixel centre, (H, W) each, read-only: computed once per geometry,
    since inference asks for them (range channel) on every frame."""
    rows, cols = np.mgrid[0 : cfg.height, 0 : cfg.width]
    x = cfg.x_range[1] - (rows + 0.5) * cfg.resolution
    y = cfg.y_range[1] - (cols + 0.5) * cfg.resolution
    x.setflags(write=False)
    y.setflags(write=False)
    return x, y


def fov_image_mask(cfg: BEVConfig) -> np.ndarray:
    """(H, W) bool: pixels whose centre lies inside the FOV (outside it nothing is observed)."""
    x, y = _pixel_centres(cfg)
    return np.abs(np.degrees(np.arctan2(y, x))) <= cfg.fov_deg


@lru_cache(maxsize=8)
def far_ramp(cfg: BEVConfig, start: float, end: float) -> np.ndarray:
    """(H, W) float32 in [0, 1], read-only: 0 at pixel centres up to ``start`` m from the
    radar (2D), 1 from ``end`` m on, linear in between (the far-range operating point,
    ``inference.occupancy_far_range``)."""
    x, y = _pixel_centres(cfg)
    ramp = np.clip((np.hypot(x, y) - start) / (end - start), 0.0, 1.0).astype(np.float32)
    ramp.setflags(write=False)
    return ramp


MOUNT_SCALE = 2.0  # m: the ``mount`` channel is the radar height over this
# Channels made from the radar points' own attributes, per frame (core.attributes); here
# they are placeholders (zeros: unknown) that the caller fills with the frame's images.
ATTRIBUTE_CHANNELS = ("rcs", "doppler")
# Channels made from which buffer frame each point came from (core.attributes): a surface
# is hit again and again once the frames are pose-aligned, a ghost seldom is.
# ``repeats`` and ``staleness`` say the same as ``hits`` and ``recency`` but are 0 for a
# single snapshot, so a network that learns them sees a snapshot as it did without them.
BUFFER_CHANNELS = ("hits", "recency", "repeats", "staleness")
# Every channel that is an image of the aggregated points, in the row order of the
# ``(C, H, W)`` images that ``runtime.pipeline.radar_inputs`` makes and training caches.
POINT_CHANNELS = ATTRIBUTE_CHANNELS + BUFFER_CHANNELS


def history_value(frames: int | np.ndarray, num_frames: int) -> np.ndarray:
    """The ``history`` channel's value for ``frames`` aggregated radar frames."""
    return np.asarray(frames, np.float32) / np.float32(num_frames)


def extra_channels(
    names: Sequence[str],
    cfg: BEVConfig,
    radar_height: float | None = None,
    frames: int | None = None,
) -> np.ndarray:
    """(C, H, W) float32 images, the model's extra inputs (``model.input_channels``).

    ``range``: distance of each pixel centre from the radar over the farthest corner's.
    ``mount``: the radar's height above the ground (default ``cfg.radar_height``) over
    :data:`MOUNT_SCALE`, the same value everywhere.
    ``history``: ``frames`` radar frames in the BEV (default: a full buffer) over
    ``cfg.num_frames``, the same value everywhere.
    ``rcs``, ``doppler`` and the buffer's images (:data:`POINT_CHANNELS`): zeros, "unknown",
    until the images of the frame's points replace them (``core.generate.with_extra_channels``).
    """
    x, y = _pixel_centres(cfg)
    far = np.hypot(max(abs(v) for v in cfg.x_range), max(abs(v) for v in cfg.y_range))
    out = []
    h = cfg.mount(radar_height)
    n = cfg.num_frames if frames is None else frames
    for name in names:
        if name == "range":
            out.append(np.hypot(x, y) / far)
        elif name == "mount":
            if not (np.isfinite(h) and h >= 0):
                raise InputError(f"radar height must be a finite number >= 0, got {h}")
            out.append(np.full(x.shape, h / MOUNT_SCALE))
        elif name == "history":
            if not 1 <= n <= cfg.num_frames:
                raise InputError(f"radar frame count must be 1..{cfg.num_frames}, got {n}")
            out.append(np.full(x.shape, history_value(n, cfg.num_frames)))
        elif name in POINT_CHANNELS:
            out.append(np.zeros(x.shape))
        else:
            raise InputError(f"unknown input channel {name!r}")
    return np.stack(out).astype(np.float32) if out else np.zeros((0, *x.shape), np.float32)


def heights_to_grey(z: np.ndarray, cfg: BEVConfig) -> np.ndarray:
    """Grey level of heights: round([z - gamma]_+ / range_z * 255), occupied >= 1."""
    _need_radar_frame(cfg)
    g = np.rint((np.asarray(z, dtype=np.float64) - cfg.gamma) / cfg.range_z * 255.0)
    return np.clip(g, 1, 255).astype(np.uint8)


def grey_to_heights(grey: np.ndarray, cfg: BEVConfig) -> np.ndarray:
    """Inverse of :func:`heights_to_grey` (float grey levels allowed)."""
    _need_radar_frame(cfg)
    return cfg.gamma + np.asarray(grey, dtype=np.float64) / 255.0 * cfg.range_z


def pixel_indices(points: np.ndarray, cfg: BEVConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, keep): pixel of each point and the mask of points inside the BEV box.

    The box is x in (x_min, x_max], y in (y_min, y_max], z in [gamma, z_max].
    """
    _need_radar_frame(cfg)
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    rows = np.floor((cfg.x_range[1] - x) / cfg.resolution).astype(np.int64)
    cols = np.floor((cfg.y_range[1] - y) / cfg.resolution).astype(np.int64)
    keep = (
        (rows >= 0)
        & (rows < cfg.height)
        & (cols >= 0)
        & (cols < cfg.width)
        & (z >= cfg.gamma)
        & (z <= cfg.z_range[1])
        & np.isfinite(z)
    )
    return rows, cols, keep


def rasterise(points: np.ndarray, cfg: BEVConfig) -> np.ndarray:
    """(H, W) uint8 BEV: each pixel holds the grey level of its highest point (0 = blank)."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] < 3:
        raise InputError(f"rasterise: expected an (N, >=3) array, got shape {points.shape}")
    bev = np.zeros((cfg.height, cfg.width), dtype=np.uint8)
    if len(points) == 0:
        return bev
    rows, cols, keep = pixel_indices(points, cfg)
    grey = heights_to_grey(points[keep, 2], cfg)
    np.maximum.at(bev.reshape(-1), rows[keep] * cfg.width + cols[keep], grey)
    return bev


def decode(
    bev: np.ndarray, cfg: BEVConfig, threshold: float = 0.5, extra: np.ndarray | None = None
) -> np.ndarray:
    """(N, 4) float32 points x, y, z, value from a BEV: one point per pixel >= threshold.

    ``bev`` is uint8 grey levels or float in [0, 1]; ``threshold`` is in grey levels.
    x, y are pixel centres, z comes from the grey value, value is grey / 255.
    ``extra``: an (H, W) image (e.g. the occupancy probability) whose value at each decoded
    pixel becomes a fifth column, so a per-pixel quantity stays aligned with its point.
    """
    bev = np.asarray(bev)
    if bev.shape != (cfg.height, cfg.width):
        raise InputError(f"decode: BEV shape {bev.shape} != ({cfg.height}, {cfg.width})")
    if extra is not None and np.shape(extra) != bev.shape:
        raise InputError(f"decode: extra image shape {np.shape(extra)} != BEV {bev.shape}")
    grey = bev.astype(np.float64) if bev.dtype == np.uint8 else bev.astype(np.float64) * 255.0
    rows, cols = np.nonzero(grey >= threshold)
    g = np.clip(grey[rows, cols], 0.0, 255.0)
    out = np.empty((len(rows), 4 if extra is None else 5), dtype=np.float32)
    out[:, 0] = cfg.x_range[1] - (rows + 0.5) * cfg.resolution
    out[:, 1] = cfg.y_range[1] - (cols + 0.5) * cfg.resolution
    out[:, 2] = grey_to_heights(g, cfg)
    out[:, 3] = g / 255.0
    if extra is not None:
        out[:, 4] = np.asarray(extra)[rows, cols]
    return out


def aggregate(clouds: Sequence[np.ndarray], poses: Sequence[np.ndarray]) -> np.ndarray:
    """Move every cloud into the newest (last) frame with its world pose, and stack them.

    ``poses[i]`` is T_world_sensor of ``clouds[i]``; extra columns (RCS, velocity...) are kept.
    """
    if len(clouds) != len(poses):
        raise InputError(f"aggregate: {len(clouds)} clouds but {len(poses)} poses")
    if not clouds:
        raise InputError("aggregate: need at least one cloud")
    T_newest = poses[-1]
    moved = [
        c if i == len(clouds) - 1 else transform_points(relative(T, T_newest), c)
        for i, (c, T) in enumerate(zip(clouds, poses, strict=True))
    ]
    cols = {c.shape[1] for c in moved}
    if len(cols) != 1:
        raise InputError(f"aggregate: clouds have different column counts {sorted(cols)}")
    return np.concatenate(moved, axis=0).astype(moved[-1].dtype, copy=False)
