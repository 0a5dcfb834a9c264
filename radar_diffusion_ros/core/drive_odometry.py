"""Ego-motion of a recorded drive from LiDAR registration, checked by the radar's Doppler.

A dataset of snapshots that come from drives (Astyx HiRes2019) ships no odometry. Each step
between neighbouring frames is estimated by GICP (small_gicp, :func:`core.registration.register`)
of the older LiDAR scan onto the newer one, both already in the radar frame, and then checked
by an independent sensor: on a static world a radar target's radial velocity is
``v_r = -u . v_ego`` (Kellner et al. 2013), so the share of the newer scan's targets that
match the velocity the step implies says whether the step is right (80-90 % on a good step,
5-25 % on a wrong one). Where the LiDAR slips (a constant-velocity guess converging to the wrong
minimum along a featureless road), the step is registered again from the velocity the Doppler
alone fits; where neither agrees, the drive is split there (:func:`split_runs`).

Conventions: ``T_prev_cur`` is the pose of the newer frame in the older one, so a drive's
world poses chain as ``T_world_cur = T_world_prev @ T_prev_cur``. Pure: no ROS, no files.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from radar_diffusion_ros.core.attributes import ego_velocity_from_doppler, wrap_velocity
from radar_diffusion_ros.core.geometry import invert, make_pose
from radar_diffusion_ros.core.registration import register
from radar_diffusion_ros.errors import InputError

__all__ = ["DriveStep", "doppler_agreement", "estimate_step", "split_runs", "step_velocity"]


@dataclass(frozen=True)
class DriveStep:
    """One estimated step between two frames ``dt`` seconds apart.

    ``agreement``: share of the newer scan's radar targets whose radial velocity matches the
    step's (:func:`doppler_agreement`); ``doppler_seeded``: the step came from the GICP run
    seeded by the Doppler velocity, because the first run disagreed with the radar;
    ``converged``: GICP's own verdict; ``fitness``: its inlier share."""

    T_prev_cur: np.ndarray
    dt: float
    agreement: float
    doppler_seeded: bool
    converged: bool
    fitness: float

    @property
    def distance(self) -> float:
        return float(np.linalg.norm(self.T_prev_cur[:3, 3]))

    @property
    def speed(self) -> float:
        return self.distance / self.dt if self.dt > 0 else math.nan

    @property
    def yaw_deg(self) -> float:
        R = self.T_prev_cur[:3, :3]
        return math.degrees(math.atan2(R[1, 0], R[0, 0]))


def step_velocity(T_prev_cur: np.ndarray, dt: float) -> np.ndarray:
    """The sensor's mean velocity over the step, in the newer frame (m/s)."""
    if not dt > 0:
        raise InputError(f"step_velocity: dt must be > 0 s, got {dt}")
    R, t = T_prev_cur[:3, :3], T_prev_cur[:3, 3]
    return R.T @ t / dt


def doppler_agreement(
    xyz: np.ndarray,
    v_r: np.ndarray,
    velocity: np.ndarray,
    ambiguity: float = 0.0,
    tolerance: float = 0.3,
    sign: float = 1.0,
    min_range: float = 1.0,
) -> float:
    """Share of targets (beyond ``min_range`` m) whose radial velocity ``v_r`` matches
    ``-sign * u . velocity`` within ``tolerance`` m/s, residuals folded by ``ambiguity``
    (m/s, 0: none). ``sign``: the radar's convention, +1 where a receding target is
    positive (a range rate, View-of-Delft), -1 where an approaching one is (Astyx 6455).
    NaN with no usable target."""
    xyz, v_r = np.asarray(xyz, np.float64), np.asarray(v_r, np.float64)
    r = np.linalg.norm(xyz, axis=1)
    ok = np.isfinite(v_r) & (r > min_range)
    if not ok.any():
        return math.nan
    u = xyz[ok] / r[ok, None]
    res = wrap_velocity(v_r[ok] + sign * (u @ np.asarray(velocity, np.float64)), ambiguity)
    return float((np.abs(res) < tolerance).mean())


def _translation_guess(velocity: np.ndarray, dt: float) -> np.ndarray:
    """T_cur_prev of a straight step at ``velocity`` (newer frame) over ``dt``."""
    return invert(make_pose(np.eye(3), np.asarray(velocity, np.float64) * dt))


def estimate_step(
    lidar_prev: np.ndarray,
    lidar_cur: np.ndarray,
    radar_cur: np.ndarray,
    dt: float,
    guess: np.ndarray | None = None,
    *,
    ambiguity: float = 0.0,
    sign: float = 1.0,
    min_agreement: float = 0.5,
    tolerance: float = 0.3,
    position_tolerance: float = 0.1,
    downsampling: float = 0.25,
    max_correspondence: float = 1.0,
) -> DriveStep:
    """Register ``lidar_prev`` onto ``lidar_cur`` (both (N, >=3) in the radar frame).

    ``guess``: T_prev_cur to start from (e.g. the previous step scaled to ``dt``), else the
    velocity the newer scan's Doppler fits, else no motion. ``radar_cur``: (N, >=5) the newer
    radar scan as x, y, z and its raw radial velocity in column 4 (the
    :class:`datasets.base.Frame` layout), ``sign`` its convention (:func:`doppler_agreement`).
    A target agrees within ``max(tolerance, position_tolerance / dt)`` m/s: the step gives the
    mean velocity over ``dt`` and the Doppler the instantaneous one, and what matters for
    aggregation is the step's position error (0.1 m: under a BEV pixel). A step whose
    agreement is under ``min_agreement`` is registered again from the Doppler velocity, and
    the run the radar agrees with more is kept. Raises InputError for clouds too small to
    register."""
    if not dt > 0:
        raise InputError(f"estimate_step: dt must be > 0 s, got {dt}")
    radar_cur = np.asarray(radar_cur)
    if radar_cur.ndim != 2 or radar_cur.shape[1] < 5:
        raise InputError("estimate_step: radar_cur must be (N, >=5) with v_r in column 4")
    xyz, v_r = radar_cur[:, :3], radar_cur[:, 4]
    tolerance = max(tolerance, position_tolerance / dt)
    # v_r + u . ego = 0 on a static world (attributes' convention): the sensor moves at sign * ego
    ego = ego_velocity_from_doppler(xyz, v_r, ambiguity)
    doppler = None if ego is None else sign * ego

    def run(init: np.ndarray, seeded: bool) -> DriveStep:
        T_cur_prev, info = register(
            lidar_prev,
            lidar_cur,
            init,
            downsampling_resolution=downsampling,
            max_correspondence_distance=max_correspondence,
        )
        T_prev_cur = invert(T_cur_prev)
        v = step_velocity(T_prev_cur, dt)
        agree = doppler_agreement(xyz, v_r, v, ambiguity, tolerance, sign)
        return DriveStep(
            T_prev_cur, float(dt), agree, seeded, info["converged"], info["inlier_ratio"]
        )

    if guess is not None:
        first = run(invert(np.asarray(guess, np.float64)), False)
    elif doppler is not None:
        return run(_translation_guess(doppler, dt), True)
    else:
        first = run(np.eye(4), False)
    if doppler is None or first.agreement >= min_agreement:
        return first
    second = run(_translation_guess(doppler, dt), True)
    return second if second.agreement > first.agreement else first


def split_runs(
    stamps: Sequence[float],
    steps: Sequence[DriveStep | None],
    *,
    max_gap: float = 1.0,
    max_speed: float = 30.0,
    max_yaw_rate: float = 200.0,
    min_agreement: float = 0.5,
) -> list[int]:
    """Run id per frame. ``steps[k]`` is the step from frame k-1 to k (``steps[0]`` None);
    a run continues over a step when its stamp gap is in (0, ``max_gap``] s (the node's
    ``max_frame_age``), it moved at most ``max_speed`` m/s and turned at most
    ``max_yaw_rate`` deg/s (the View-of-Delft reader's pose-jump rule, 3 m and 20 deg per
    0.1 s frame, over the step's time) and the radar agrees with it (``min_agreement``)."""
    if len(stamps) != len(steps):
        raise InputError("split_runs: one step per frame (None where there is none)")
    runs, current = [], 0
    for k, step in enumerate(steps):
        gap = stamps[k] - stamps[k - 1] if k else math.inf
        ok = (
            step is not None
            and 0 < gap <= max_gap
            and step.distance <= max_speed * gap
            and abs(step.yaw_deg) <= max_yaw_rate * gap
            and step.agreement >= min_agreement
        )
        if k and not ok:
            current += 1
        runs.append(current)
    return runs
