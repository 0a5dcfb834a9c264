"""Object bodies of a procedural scene, built from primitives and set on the ground.

Orientation frames (tilted with the ground, or upright), multi-part boxes laid on the
height field, and the shapes and random sizes of cars and pedestrians, shared by the
static objects and the movers.
"""

from __future__ import annotations

import numpy as np

from radar_diffusion_ros.lab.simulator.ground import Ground
from radar_diffusion_ros.lab.simulator.primitives import Boxes, Cylinders, Spheroids

__all__ = [
    "car_parts",
    "car_sizes",
    "ground_axes",
    "parts_on_ground",
    "pedestrian_parts",
    "upright_axes",
]


def ground_axes(ground: Ground, x: np.ndarray, y: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations whose x axis is the heading laid on the ground, z the ground normal."""
    n = ground.normal(x, y)
    f = np.stack([np.cos(heading), np.sin(heading), np.zeros_like(heading)], axis=-1)
    ax = f - np.sum(f * n, axis=-1, keepdims=True) * n
    ax /= np.linalg.norm(ax, axis=-1, keepdims=True)
    ay = np.cross(n, ax)
    return np.stack([ax, ay, n], axis=-1)


def upright_axes(heading: np.ndarray) -> np.ndarray:
    c, s = np.cos(heading), np.sin(heading)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack(
        [np.stack([c, s, z], -1), np.stack([-s, c, z], -1), np.stack([z, z, o], -1)], -1
    )


def parts_on_ground(
    ground: Ground,
    x: np.ndarray,
    y: np.ndarray,
    heading: np.ndarray,
    offsets: np.ndarray,
    halves: np.ndarray,
    label: int,
    vel: np.ndarray,
) -> Boxes:
    """Boxes of N objects with P parts each, placed on the ground and tilted with it.

    ``offsets`` (N, P, 3) are part centres in each object's ground-aligned frame;
    ``halves`` (N, P, 3) their half extents.
    """
    n, p = offsets.shape[:2]
    if n == 0:
        return Boxes.empty()
    axes = ground_axes(ground, x, y, heading)  # (N, 3, 3)
    foot = np.column_stack([x, y, ground.height(x, y)])
    centers = foot[:, None, :] + np.einsum("nij,npj->npi", axes, offsets)
    return Boxes(
        center=centers.reshape(-1, 3),
        axes=np.repeat(axes, p, axis=0),
        half=halves.reshape(-1, 3),
        label=np.full(n * p, label),
        vel=np.repeat(vel, p, axis=0),
    )


def car_parts(length: np.ndarray, width: np.ndarray, height: np.ndarray, van: np.ndarray):
    """Body, cabin and two axles (wheels) per car: (N, 4, 3) offsets and half extents."""
    n = len(length)
    off = np.zeros((n, 4, 3))
    half = np.zeros((n, 4, 3))
    body_lo, body_hi = 0.28, np.where(van, height, 1.0)
    off[:, 0] = np.column_stack([np.zeros(n), np.zeros(n), 0.5 * (body_lo + body_hi)])
    half[:, 0] = np.column_stack([length / 2, width / 2, 0.5 * (body_hi - body_lo)])
    cab_len = np.where(van, 0.1, 0.55 * length)
    cab_hi = np.where(van, height - 0.05, height)
    cab_lo = np.where(van, height - 0.15, 1.0)
    off[:, 1] = np.column_stack([-0.08 * length, np.zeros(n), 0.5 * (cab_lo + cab_hi)])
    half[:, 1] = np.column_stack([cab_len / 2, 0.45 * width, 0.5 * (cab_hi - cab_lo)])
    for j, sign in ((2, 1.0), (3, -1.0)):
        off[:, j] = np.column_stack([sign * 0.33 * length, np.zeros(n), np.full(n, 0.16)])
        half[:, j] = np.column_stack([np.full(n, 0.32), width / 2 - 0.02, np.full(n, 0.16)])
    return off, half


def car_sizes(rng: np.random.Generator, n: int) -> np.ndarray:
    van = rng.random(n) < 0.15
    length = np.where(van, rng.uniform(4.8, 5.6, n), rng.uniform(3.8, 4.9, n))
    width = np.where(van, rng.uniform(1.9, 2.05, n), rng.uniform(1.7, 1.95, n))
    height = np.where(van, rng.uniform(1.9, 2.4, n), rng.uniform(1.4, 1.6, n))
    return np.column_stack([length, width, height, van.astype(float)])


def pedestrian_parts(ground, x, y, size, vel, label):
    """Body cylinder plus head spheroid; ``size[:, 2]`` is the height, ``size[:, 1]`` the radius."""
    n = len(x)
    gz = ground.height(x, y)
    height = size[:, 2]
    cyl = Cylinders(
        np.column_stack([x, y]),
        np.column_stack([gz - 0.05, gz + 0.84 * height]),
        size[:, 1],
        np.full(n, label),
        vel,
    )
    sph = Spheroids(
        np.column_stack([x, y, gz + 0.925 * height]),
        np.column_stack([np.full(n, 0.1), 0.075 * height]),
        np.full(n, label),
        vel,
    )
    return cyl, sph
