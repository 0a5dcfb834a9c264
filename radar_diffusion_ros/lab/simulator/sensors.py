"""Per-clip sensor setups: mount height, LiDAR type and radar error model, randomised.

Real datasets disagree: View-of-Delft has a low radar (0.47 m) under an HDL-64 LiDAR and
a sparse radar (~130 points in the BEV box); Astyx HiRes2019 has a high radar (~1.55 m)
next to a VLP-16 and a dense one (~530 points in the box). Every clip draws one of two
profiles (``vod`` or ``astyx``) and then randomises around it, so that simulated data
brackets both (``radar-diffusion realism`` checks it). The draws come from their own
random stream per (seed, clip): the scene of a clip does not change with them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from radar_diffusion_ros.lab.simulator.lidar import LidarConfig, hdl64, vlp16
from radar_diffusion_ros.lab.simulator.radar import RadarConfig

if TYPE_CHECKING:  # pragma: no cover
    from radar_diffusion_ros.lab.simulator import SensorRig

__all__ = ["ClipSensors", "SensorRandomisation", "draw_sensors"]

LIDAR_HEIGHT = 1.73  # = GroundConfig.sensor_height: Patchwork++ knows the mount


@dataclass(frozen=True)
class ClipSensors:
    """The sensors of one clip."""

    profile: str  # "vod", "astyx" or "fixed"
    rig: Any  # SensorRig
    lidar: LidarConfig
    radar: RadarConfig
    density: float = 1.0  # multiplies the scene's object density for this clip


@dataclass(frozen=True)
class SensorRandomisation:
    """Ranges of the per-clip draws (uniform unless said otherwise).

    ``astyx_share`` of the clips get the high, dense-radar, 16-beam profile; the others the
    low, sparse-radar, 64-beam one. ``lidar_swap`` of the clips take the other LiDAR.
    """

    astyx_share: float = 0.5
    lidar_swap: float = 0.0
    vod_height: tuple[float, float] = (0.3, 0.55)
    vod_pitch_deg: tuple[float, float] = (-3.0, 0.0)
    astyx_height: tuple[float, float] = (1.3, 1.65)
    astyx_pitch_deg: tuple[float, float] = (0.0, 3.0)
    noise_scale: tuple[float, float] = (0.7, 1.6)  # multiplies range/azimuth/elevation sigmas
    clutter_scale: tuple[float, float] = (0.7, 1.4)
    ghost_scale: tuple[float, float] = (0.5, 1.6)
    points_scale: tuple[float, float] = (0.7, 1.4)  # radar point budget per frame
    vod_density: tuple[float, float] = (1.2, 2.0)  # dense old-town streets
    astyx_density: tuple[float, float] = (0.4, 0.9)


def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(*lo_hi))


def _vod_radar(base: RadarConfig, rng: np.random.Generator) -> RadarConfig:
    """ZF FRGen21-like (View-of-Delft): sparse, ~1 deg azimuth error, few returns from the
    road or from behind objects, many multipath images under cars, missed patches."""
    return dataclasses.replace(
        base,
        az_sigma_deg=1.0,
        through_scale=_u(rng, (0.2, 0.6)),
        cfar_ground_pass=_u(rng, (0.0, 0.02)),
        clutter_rate=_u(rng, (2.0, 8.0)),
        wall_ghost_prob=_u(rng, (0.05, 0.2)),
        ground_ghost_prob=_u(rng, (0.2, 0.4)),
        el_shrink=_u(rng, (0.4, 0.7)),
        miss_prob=_u(rng, (0.4, 0.6)),
        miss_patch=_u(rng, (1.0, 3.0)),
        min_points=130,
        max_points=450,
        flat_rcs_offset_db=20.0,  # fitted: docs/simulator.md, "Radar attributes"
    )


def _astyx_radar(base: RadarConfig, rng: np.random.Generator) -> RadarConfig:
    """Astyx 6455 HiRes-like 4D radar: ~1000-2000 detections per scan from fine range,
    azimuth and elevation cells, a narrower elevation FOV, near-range sensitivity loss
    (STC and the high mount's beam), more clutter and many missed structure patches."""
    return dataclasses.replace(
        base,
        snr_threshold_db=base.snr_threshold_db - 14.0,
        el_fov_deg=10.0,
        az_step_deg=0.25,
        el_step_deg=0.5,
        cell_range=0.15,
        cell_az_deg=0.5,
        cell_el_sector_deg=2.0,
        peaks_per_cell=8,
        cfar_wall_pass=0.9,
        cfar_ground_pass=_u(rng, (0.15, 0.35)),
        clutter_rate=_u(rng, (60.0, 150.0)),
        clutter_range_power=1.0,
        stc_db=_u(rng, (40.0, 60.0)),
        stc_range=_u(rng, (20.0, 30.0)),
        az_sigma_deg=base.az_sigma_deg * 3.0,
        az_edge_loss_db=12.0,
        el_shrink=_u(rng, (0.45, 0.75)),
        miss_prob=_u(rng, (0.45, 0.75)),
        miss_patch=_u(rng, (6.0, 14.0)),
        min_points=300,
        max_points=2600,
        flat_rcs_offset_db=39.0,  # fitted: docs/simulator.md, "Radar attributes"
    )


def draw_sensors(
    rng: np.random.Generator, rand: SensorRandomisation, rig: SensorRig, radar: RadarConfig
) -> ClipSensors:
    """One clip's sensors, randomised around ``rig`` and ``radar`` (the VoD-like defaults)."""
    astyx = bool(rng.random() < rand.astyx_share)
    swap = bool(rng.random() < rand.lidar_swap)
    height = _u(rng, rand.astyx_height if astyx else rand.vod_height)
    lidar = vlp16() if astyx != swap else hdl64()
    if lidar.beams == 64:  # VoD's HDL-64 frames hold ~170k-190k points
        lidar = dataclasses.replace(lidar, azimuths=int(rng.integers(2600, 3100)))
    # Radar position: low ones sit in the bumper ~1.8 m ahead of the LiDAR, high ones on
    # a rack near it; a real calibration is never exactly aligned.
    dx = _u(rng, (0.3, 1.2)) if astyx else _u(rng, (1.5, 2.1))
    # Pitch (positive: nose down) from the mount: the high rack tilts down, bumpers up a bit.
    roll, yaw = (float(v) for v in rng.normal(0.0, 0.5, 2))
    pitch = _u(rng, rand.astyx_pitch_deg if astyx else rand.vod_pitch_deg)
    rpy = (roll, pitch, yaw)
    rig = dataclasses.replace(
        rig,
        radar_in_lidar_xyz=(dx, float(rng.uniform(-0.1, 0.1)), height - LIDAR_HEIGHT),
        radar_in_lidar_rpy_deg=rpy,
    )
    r = _astyx_radar(radar, rng) if astyx else _vod_radar(radar, rng)
    noise = _u(rng, rand.noise_scale)
    pts = _u(rng, rand.points_scale)
    ghosts = _u(rng, rand.ghost_scale)
    r = dataclasses.replace(
        r,
        range_sigma=r.range_sigma * noise,
        az_sigma_deg=r.az_sigma_deg * noise,
        el_sigma_deg=r.el_sigma_deg * noise,
        miss_seed=int(rng.integers(1, 2**31 - 1)),
        clutter_rate=r.clutter_rate * _u(rng, rand.clutter_scale),
        wall_ghost_prob=min(r.wall_ghost_prob * ghosts, 1.0),
        ground_ghost_prob=min(r.ground_ghost_prob * ghosts, 1.0),
        min_points=max(1, round(r.min_points * pts)),
        max_points=max(2, round(r.max_points * pts)),
    )
    density = _u(rng, rand.astyx_density if astyx else rand.vod_density)
    return ClipSensors("astyx" if astyx else "vod", rig, lidar, r, density)
