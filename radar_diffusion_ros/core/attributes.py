"""Radar point attributes as network inputs: RCS and ego-motion-compensated Doppler.

Multipath ghosts and clutter are weaker than the surfaces they mirror (RCS), and a moving
object's older frames land in the wrong place once the buffer is pose-aligned (Doppler), so
both tell the network which radar pixels to trust. Sensors disagree on units (View-of-Delft
RCS in dBsm, Astyx a magnitude) and on whether Doppler is compensated or even unambiguous, so:

- RCS enters as its rank within the aggregated cloud (sensor-agnostic, monotone);
- Doppler enters as the speed over the ground, ``|v_r_compensated|``; where a sensor gives
  only the raw radial velocity, the ego velocity is fitted from the static majority of its
  points (``v_r = -u . v_ego``, Kellner et al. 2013), optionally modulo the sensor's
  unambiguous velocity interval (Astyx wraps at +-5.2 m/s).

Per pixel the images hold the largest value of the points in it, mapped to [0.1, 1]; 0 is a
blank pixel or an unknown attribute, so a cloud without the field still runs (the network is
trained with attributes dropped, ``train.attribute_dropout``).

Two more images come from the buffer itself, from which frame each point was measured in
(its age: 0 the newest), and are known for every cloud:

- ``hits``: how many buffer frames have a detection within a pixel's 3 x 3 neighbourhood,
  over :data:`BUFFER_SCALE`. Once the frames are pose-aligned a surface is hit again and
  again, while a multipath ghost or a clutter return seldom lands twice: on simulated
  5-frame drives (data/sim5/val_low) a radar pixel hit by all five frames lies within 0.25 m
  of the LiDAR 98 % of the time, one hit by a single frame 36 %
  (``git show b5ffed3:benchmarks/buffer_hits_probe.py``);
- ``recency``: ``1 - age / BUFFER_SCALE`` of a pixel's newest point, 0 blank: a mover's
  older frames land where it no longer is;
- ``repeats`` and ``staleness``: the same two without a value for a snapshot: the frames
  beyond the first over ``BUFFER_SCALE - 1``, and the age of a pixel's newest point over
  ``BUFFER_SCALE - 1`` (0 blank). With one frame both are 0 everywhere, where ``hits``
  (1/5 around every point) and ``recency`` (1) hold the values that mark a likely ghost in a
  full buffer (``docs/decisions.md``, "Buffer channels").

Pure numpy: no ROS, no file formats.
"""

from __future__ import annotations

import numpy as np

from radar_diffusion_ros.config import BEVConfig
from radar_diffusion_ros.core.bev import ATTRIBUTE_CHANNELS, POINT_CHANNELS, pixel_indices
from radar_diffusion_ros.errors import InputError

__all__ = [
    "ATTRIBUTE_CHANNELS",
    "BUFFER_SCALE",
    "MOVING_SPEED",
    "POINT_CHANNELS",
    "attribute_images",
    "compensate_doppler",
    "ego_velocity_from_doppler",
    "radar_attributes",
    "rcs_rank",
]

MOVING_SPEED = 2.0  # m/s: the doppler channel saturates here (a walking pedestrian is ~1.4)
# frames: ``hits`` and ``recency`` are counted in frames over this, a constant rather than the
# buffer length, so a snapshot reads the same in training (``@1`` pairs) and in a node whose
# buffer holds one frame so far
BUFFER_SCALE = 5
_FLOOR = 0.1  # smallest value of a known attribute: 0 stays "blank or unknown"


def wrap_velocity(v: np.ndarray, ambiguity: float) -> np.ndarray:
    """``v`` folded into [-ambiguity / 2, ambiguity / 2) (no folding for ambiguity <= 0)."""
    if ambiguity <= 0:
        return v
    return (v + ambiguity / 2) % ambiguity - ambiguity / 2


def ego_velocity_from_doppler(
    xyz: np.ndarray,
    v_r: np.ndarray,
    ambiguity: float = 0.0,
    max_speed: float = 30.0,
    inlier: float = 0.25,
    min_inliers: int = 8,
) -> np.ndarray | None:
    """The sensor's planar velocity (vx, vy, 0) in its own frame from one scan's radial
    velocities, assuming most detections are static: a coarse grid search over
    ``|v| <= max_speed`` scoring points within ``inlier`` m/s (residuals folded by the
    ``ambiguity`` interval, m/s, 0: none), refined by least squares on its inliers.
    None when too few points agree (a crowd of movers, or too few points)."""
    xyz, v_r = np.asarray(xyz, np.float64), np.asarray(v_r, np.float64)
    r = np.linalg.norm(xyz, axis=1)
    ok = np.isfinite(v_r) & np.isfinite(r) & (r > 0.5)
    if ok.sum() < min_inliers:
        return None
    u, v = xyz[ok, :2] / r[ok, None], v_r[ok]
    # subsample for the search only: 160 points decide a grid cell as well as 5,000 do
    pick = np.linspace(0, len(v) - 1, min(len(v), 160)).astype(int)
    coarse = 0.5
    gx = np.arange(-max_speed, max_speed + 1e-9, coarse)
    gy = np.arange(-max_speed / 4, max_speed / 4 + 1e-9, coarse)
    hyp = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)
    res = wrap_velocity(
        v[pick][None, :] + hyp @ u[pick].T, ambiguity
    )  # v_r + u . v_ego per hypothesis
    best = hyp[np.argmax((np.abs(res) < coarse).sum(axis=1))]
    for tol in (coarse, inlier, inlier):  # refine: LSQ on the inliers, unwrapped around best
        res = wrap_velocity(v + u @ best, ambiguity)
        keep = np.abs(res) < tol
        if keep.sum() < min_inliers:
            return None
        target = u[keep] @ best - res[keep]  # -(v_r unwrapped near the model) = u . v_ego
        best, *_ = np.linalg.lstsq(u[keep], target, rcond=None)
    share = float((np.abs(wrap_velocity(v + u @ best, ambiguity)) < inlier).mean())
    if share < 0.3:
        return None
    return np.array([best[0], best[1], 0.0])


def compensate_doppler(
    xyz: np.ndarray, v_r: np.ndarray, ego_velocity: np.ndarray, ambiguity: float = 0.0
) -> np.ndarray:
    """Radial velocity over the ground: ``v_r + u . v_ego``, folded by ``ambiguity``."""
    xyz = np.asarray(xyz, np.float64)
    r = np.maximum(np.linalg.norm(xyz, axis=1), 1e-6)
    out = np.asarray(v_r, np.float64) + (xyz / r[:, None]) @ np.asarray(ego_velocity, np.float64)
    return wrap_velocity(out, ambiguity).astype(np.float32)


def radar_attributes(cloud: np.ndarray, ambiguity: float = 0.0) -> np.ndarray:
    """(N, 2) float32 RCS and compensated radial velocity of a radar cloud, NaN where
    unknown. ``cloud``: (N, 3) x, y, z (nothing known) or the View-of-Delft layout of
    :class:`datasets.base.Frame`, x, y, z, RCS, v_r, v_r_compensated[, time]; where
    ``v_r_compensated`` is NaN and ``v_r`` is not, it is compensated here with the ego
    velocity fitted from the scan (:func:`ego_velocity_from_doppler`)."""
    cloud = np.asarray(cloud, np.float32)
    out = np.full((len(cloud), 2), np.nan, np.float32)
    if cloud.shape[1] < 6:
        return out
    out[:, 0] = cloud[:, 3]
    out[:, 1] = cloud[:, 5]
    raw = np.isnan(out[:, 1]) & np.isfinite(cloud[:, 4])
    if raw.any():
        ego = ego_velocity_from_doppler(cloud[raw, :3], cloud[raw, 4], ambiguity)
        if ego is not None:
            out[raw, 1] = compensate_doppler(cloud[raw, :3], cloud[raw, 4], ego, ambiguity)
    return out


def rcs_rank(values: np.ndarray) -> np.ndarray:
    """Rank of each finite value among the finite ones, in (0, 1]; NaN stays NaN."""
    out = np.full(values.shape, np.nan, np.float64)
    ok = np.isfinite(values)
    n = int(ok.sum())
    if n:
        order = np.argsort(values[ok], kind="stable")
        ranks = np.empty(n)
        ranks[order] = np.arange(1, n + 1)
        out[ok] = ranks / n
    return out


def attribute_images(
    points: np.ndarray, cfg: BEVConfig, names: tuple[str, ...] = POINT_CHANNELS
) -> np.ndarray:
    """(len(names), H, W) float32 images of ``points`` (N, 6) x, y, z, RCS, compensated
    v_r, age (:func:`runtime.pipeline.radar_input_points`): ``rcs`` the RCS rank in the
    cloud, ``doppler`` ``|v| / MOVING_SPEED`` clipped, each mapped to [0.1, 1] and the
    largest of a pixel's points kept, 0 where a pixel is blank or its points' attribute is
    unknown; the buffer's images from the ages (module docstring). Only the attribute
    channels may take (N, 5) points, without ages."""
    out = np.zeros((len(names), cfg.height, cfg.width), np.float32)
    points = np.asarray(points)
    if len(points) == 0 or not names:
        return out
    need = 6 if any(n not in ATTRIBUTE_CHANNELS for n in names) else 5
    if points.ndim != 2 or points.shape[1] < need:
        raise InputError(f"attribute_images: expected (N, {need}) points, got {points.shape}")
    rows, cols, keep = pixel_indices(points, cfg)
    flat = rows[keep] * cfg.width + cols[keep]
    count = None  # the frames per neighbourhood, made once for ``hits`` and ``repeats``
    for k, name in enumerate(names):
        if name in ("hits", "repeats"):
            if count is None:
                count = _hits(flat, points[keep, 5], cfg)
            first = 0 if name == "hits" else 1
            out[k] = np.clip((count - first) / (BUFFER_SCALE - first), 0.0, 1.0)
            continue
        if name == "staleness":
            age = np.full(cfg.height * cfg.width, np.inf)
            np.minimum.at(age, flat, points[keep, 5].astype(np.float64))
            seen = np.isfinite(age)
            out[k].reshape(-1)[seen] = np.minimum(age[seen] / (BUFFER_SCALE - 1), 1.0)
            continue
        if name == "rcs":
            value = _FLOOR + (1.0 - _FLOOR) * rcs_rank(points[:, 3].astype(np.float64))
        elif name == "doppler":
            speed = np.abs(points[:, 4].astype(np.float64)) / MOVING_SPEED
            value = _FLOOR + (1.0 - _FLOOR) * np.clip(speed, 0.0, 1.0)
        elif name == "recency":
            value = np.clip(1.0 - points[:, 5].astype(np.float64) / BUFFER_SCALE, _FLOOR, 1.0)
        else:
            raise InputError(f"unknown point channel {name!r}")
        value = value[keep]
        known = np.isfinite(value)
        np.maximum.at(out[k].reshape(-1), flat[known], value[known].astype(np.float32))
    return out


def _hits(flat: np.ndarray, age: np.ndarray, cfg: BEVConfig) -> np.ndarray:
    """(H, W) float32: how many distinct frames (ages ``age``) have a point, at flat pixel
    indices ``flat``, in each pixel's 3 x 3 neighbourhood."""
    import cv2

    count = np.zeros((cfg.height, cfg.width), np.float32)
    ages = np.asarray(age, np.float64)
    box = np.ones((3, 3), np.uint8)
    for a in np.unique(ages[np.isfinite(ages)]):
        frame = np.zeros(cfg.height * cfg.width, np.uint8)
        frame[flat[ages == a]] = 1
        count += cv2.dilate(frame.reshape(cfg.height, cfg.width), box)
    return count
