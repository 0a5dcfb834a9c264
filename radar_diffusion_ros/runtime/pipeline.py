"""Paper section III-A as a few pure functions: sensor clouds -> BEV images, and back.

These are the stages shared by training (BEV pairs), the Enhancer, and evaluation, so that
all of them see exactly the same geometry.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from radar_diffusion_ros.config import BEVConfig, GroundConfig
from radar_diffusion_ros.core.attributes import (
    POINT_CHANNELS,
    attribute_images,
    radar_attributes,
)
from radar_diffusion_ros.core.bev import aggregate, fov_mask, pixel_indices, rasterise
from radar_diffusion_ros.core.geometry import transform_points

__all__ = [
    "in_bev_box",
    "lidar_bev",
    "lidar_reference",
    "radar_bev",
    "radar_input_points",
    "radar_inputs",
]


def in_bev_box(points: np.ndarray, cfg: BEVConfig) -> np.ndarray:
    """Points inside the FOV wedge and the BEV box (what a BEV can represent)."""
    _, _, keep = pixel_indices(points, cfg)
    return keep & fov_mask(points, cfg)


def radar_input_points(
    clouds: Sequence[np.ndarray],
    poses: Sequence[np.ndarray],
    cfg: BEVConfig,
    attributes: bool = True,
) -> np.ndarray:
    """(N, 6) float32 x, y, z, RCS, compensated v_r, age: the last ``cfg.num_frames`` radar
    clouds moved into the newest frame, FOV-cropped, each point with the number of frames
    it is older than the newest (0: the newest frame). Each cloud is (N, 3) x, y, z
    (attributes unknown: NaN) or in the View-of-Delft layout
    (``core.attributes.radar_attributes``); Doppler is compensated per scan, before its
    frame is moved. ``attributes`` False: the RCS and Doppler columns are NaN (no ego-motion
    fit), for callers that need x, y, z (and ages) only."""
    clouds, poses = list(clouds)[-cfg.num_frames :], list(poses)[-cfg.num_frames :]
    parts = [
        np.column_stack(
            [
                np.asarray(c, np.float32)[:, :3],
                radar_attributes(c) if attributes else np.full((len(c), 2), np.nan, np.float32),
                np.full((len(c), 1), len(clouds) - 1 - i, np.float32),
            ]
        )
        for i, c in enumerate(clouds)
    ]
    pts = aggregate(parts, poses)
    return pts[fov_mask(pts, cfg)]


def radar_bev(
    clouds: Sequence[np.ndarray], poses: Sequence[np.ndarray], cfg: BEVConfig
) -> np.ndarray:
    """Network input mu: the multi-frame radar BEV (uint8)."""
    return rasterise(radar_input_points(clouds, poses, cfg, attributes=False), cfg)


def radar_inputs(
    clouds: Sequence[np.ndarray], poses: Sequence[np.ndarray], cfg: BEVConfig
) -> tuple[np.ndarray, np.ndarray]:
    """``(mu, images)``: the radar BEV (H, W) uint8 and the images of its points
    (``core.bev.POINT_CHANNELS``: RCS, Doppler, hits, recency), (4, H, W) uint8
    (``core.attributes.attribute_images`` x 255; 0 blank/unknown)."""
    pts = radar_input_points(clouds, poses, cfg)
    attrs = attribute_images(pts, cfg, POINT_CHANNELS)
    return rasterise(pts, cfg), np.rint(attrs * 255.0).astype(np.uint8)


def lidar_reference(
    lidar: np.ndarray, T_radar_lidar: np.ndarray, bev: BEVConfig, ground: GroundConfig
) -> np.ndarray:
    """Ground-removed LiDAR in the radar frame, cropped to the FOV and the BEV box.

    Ground removal runs in the LiDAR frame, where Patchwork++ knows the sensor height.
    """
    lidar = np.asarray(lidar, dtype=np.float32)
    if ground.enabled:
        from radar_diffusion_ros.core.ground import remove_ground

        lidar = lidar[remove_ground(lidar, ground)]
    pts = transform_points(T_radar_lidar, lidar[:, :3])
    return pts[in_bev_box(pts, bev)]


def lidar_bev(
    lidar: np.ndarray, T_radar_lidar: np.ndarray, bev: BEVConfig, ground: GroundConfig
) -> np.ndarray:
    """Training target x0: the ground-removed LiDAR BEV (uint8)."""
    return rasterise(lidar_reference(lidar, T_radar_lidar, bev, ground), bev)
