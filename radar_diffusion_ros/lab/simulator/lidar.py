"""Spinning LiDARs: HDL-64-like (64 beams, 2000 azimuths) or VLP-16-like (16 beams), 10 Hz."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from radar_diffusion_ros.lab.simulator import labels as L
from radar_diffusion_ros.lab.simulator.ground import Ground
from radar_diffusion_ros.lab.simulator.primitives import Primitives
from radar_diffusion_ros.lab.simulator.raycast import GROUND_HIT, RayGrid, cast

__all__ = ["LidarConfig", "hdl64", "lidar_grid", "scan_lidar", "vlp16"]

# Diffuse reflectivity per class (0..1), scaled to the 0..255 reflectance VoD stores.
_ALBEDO = np.zeros(len(L.CLASS_NAMES))
for _c, _a in {
    L.GROUND: 0.32,
    L.SIDEWALK: 0.42,
    L.CURB: 0.48,
    L.BUILDING: 0.5,
    L.CAR: 0.55,
    L.PEDESTRIAN: 0.35,
    L.CYCLIST: 0.4,
    L.POLE: 0.6,
    L.TRUNK: 0.3,
    L.FOLIAGE: 0.28,
    L.FENCE: 0.5,
}.items():
    _ALBEDO[_c] = _a


@dataclass(frozen=True)
class LidarConfig:
    """Beam layout and error model; the default is an HDL-64E (two blocks of 32 lasers).

    ``elevations_deg``, when given, replaces the two blocks (e.g. a VLP-16's 16 beams).
    """

    upper_block: tuple[float, float] = (2.0, -8.33)  # degrees, first and last beam
    lower_block: tuple[float, float] = (-8.83, -24.8)
    beams_per_block: int = 32
    azimuths: int = 2000
    max_range: float = 100.0
    min_range: float = 1.5
    range_noise: float = 0.02  # metres, 1 sigma
    dropout: float = 0.01  # rays that return nothing, plus more at long range
    foliage_pass: float = 0.3  # rays that pass through a tree crown
    fence_pass: float = 0.25
    elevations_deg: tuple[float, ...] | None = None

    @property
    def beams(self) -> int:
        return len(self.elevations_deg) if self.elevations_deg else 2 * self.beams_per_block


def hdl64() -> LidarConfig:
    """Velodyne HDL-64E-like (View-of-Delft's LiDAR)."""
    return LidarConfig()


def vlp16() -> LidarConfig:
    """Velodyne VLP-16-like (Astyx HiRes2019's LiDAR): 16 beams -15..+15 deg, 0.2 deg azimuth."""
    return LidarConfig(
        elevations_deg=tuple(float(e) for e in np.arange(-15.0, 15.1, 2.0)),
        azimuths=1800,
        range_noise=0.03,
        min_range=1.0,
        dropout=0.2,  # Astyx frames hold ~20k points (sky, dark and wet surfaces)
    )


@lru_cache(maxsize=4)
def lidar_grid(cfg: LidarConfig) -> RayGrid:
    n = cfg.beams_per_block
    if cfg.elevations_deg:
        el = np.asarray(cfg.elevations_deg, dtype=np.float64)
    else:
        el = np.concatenate([np.linspace(*cfg.upper_block, n), np.linspace(*cfg.lower_block, n)])
    az = -np.pi + np.arange(cfg.azimuths) * (2 * np.pi / cfg.azimuths)
    return RayGrid.make(np.radians(np.sort(el)), az, wrap=True)


def scan_lidar(
    prims: Primitives,
    ground: Ground,
    T_world_lidar: np.ndarray,
    cfg: LidarConfig,
    rng: np.random.Generator,
    key: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(M, 4) float32 x, y, z, reflectance in the LiDAR frame and (M,) uint8 class ids."""
    grid = lidar_grid(cfg)
    hits = cast(
        grid,
        T_world_lidar,
        prims,
        ground,
        cfg.max_range,
        pass_prob={L.FOLIAGE: cfg.foliage_pass, L.FENCE: cfg.fence_pass},
        key=key,
        face_labels=(L.SIDEWALK,),
    )
    t = hits.t.reshape(-1)
    prim = hits.prim.reshape(-1)
    face = hits.face.reshape(-1)
    keep = np.isfinite(t) & (t >= cfg.min_range)
    u = rng.random(t.shape)
    keep &= u >= cfg.dropout + 0.08 * np.minimum(t / cfg.max_range, 1.0) ** 2
    idx = np.nonzero(keep)[0]
    t, prim, face = t[idx], prim[idx], face[idx]
    labels = np.where(prim == GROUND_HIT, L.GROUND, prims.labels()[np.maximum(prim, 0)])
    labels = np.where((labels == L.SIDEWALK) & (face != 2), L.CURB, labels)
    dirs = np.column_stack(
        [grid.dx.reshape(-1)[idx], grid.dy.reshape(-1)[idx], grid.dz.reshape(-1)[idx]]
    )
    r = t + rng.normal(0.0, cfg.range_noise, len(t))
    pts = np.empty((len(t), 4), dtype=np.float32)
    pts[:, :3] = dirs * r[:, None]
    # Reflectance: class albedo, a speckle factor, weaker at grazing ground and long range.
    Rz = T_world_lidar[2, :3].astype(np.float32)
    world_dz = Rz[0] * dirs[:, 0] + Rz[1] * dirs[:, 1] + Rz[2] * dirs[:, 2]
    incidence = np.where(
        np.isin(labels, L.GROUND_CLASSES), 0.45 + 0.55 * np.abs(world_dz) ** 0.5, 1.0
    )
    refl = 255.0 * _ALBEDO[labels] * incidence * np.exp(rng.normal(0.0, 0.25, len(t)))
    refl *= 1.0 - 0.3 * np.minimum(t / cfg.max_range, 1.0)
    pts[:, 3] = np.clip(refl, 1.0, 255.0)
    return pts, labels.astype(np.uint8)
