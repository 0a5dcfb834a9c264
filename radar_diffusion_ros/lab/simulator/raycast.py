"""Vectorised ray casting of a regular (elevation x azimuth) ray grid against primitives.

A spinning LiDAR or a scanning radar fires rays on a fixed grid in its own frame. Each
primitive covers a small rectangle of that grid (its angular footprint), so it is tested
only against those rays: numpy work on views of the direction array, no per-ray loops,
and the cost scales with the screen area the primitives cover rather than rays x prims.
The ground height field is intersected first, for all rays at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radar_diffusion_ros.lab.simulator.ground import Ground
from radar_diffusion_ros.lab.simulator.primitives import Primitives

__all__ = ["GROUND_HIT", "NO_HIT", "Hits", "RayGrid", "cast"]

GROUND_HIT = -1
NO_HIT = -2
_EPS = 1e-3  # angular slack of footprints, rad


@dataclass(frozen=True)
class RayGrid:
    """Rays at ``elevation[i]`` (ascending) and ``azimuth[j]`` (uniform, ascending), sensor frame.

    Directions are kept as three contiguous float32 (H, W) planes: elementwise numpy on
    planes is several times faster than on a trailing axis of length 3.
    """

    elevation: np.ndarray
    azimuth: np.ndarray
    wrap: bool  # azimuths cover the full circle
    dx: np.ndarray
    dy: np.ndarray
    dz: np.ndarray

    @classmethod
    def make(cls, elevation: np.ndarray, azimuth: np.ndarray, wrap: bool) -> RayGrid:
        el = np.asarray(elevation, dtype=np.float64)
        az = np.asarray(azimuth, dtype=np.float64)
        ce, se = np.cos(el)[:, None], np.sin(el)[:, None]
        dx, dy, dz = np.broadcast_arrays(ce * np.cos(az)[None, :], ce * np.sin(az)[None, :], se)
        planes = [np.ascontiguousarray(a, dtype=np.float32) for a in (dx, dy, dz)]
        return cls(el, az, wrap, *planes)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.elevation), len(self.azimuth)

    @property
    def az_step(self) -> float:
        return float(self.azimuth[1] - self.azimuth[0]) if len(self.azimuth) > 1 else 1.0

    def directions(self) -> np.ndarray:
        """(H, W, 3) float32 unit directions in the sensor frame."""
        return np.stack([self.dx, self.dy, self.dz], axis=-1)


@dataclass
class Hits:
    """Per-ray first (and optionally second) hit: distance and primitive index.

    ``prim`` is the global primitive index (boxes, then cylinders, then spheroids),
    ``GROUND_HIT`` for the ground or ``NO_HIT``. ``face`` is the local axis of the box face
    hit first (2 = top or bottom), -1 for other hits.
    """

    t: np.ndarray
    prim: np.ndarray
    face: np.ndarray
    t2: np.ndarray | None = None
    prim2: np.ndarray | None = None


def _hash_uniform(ids: np.ndarray, key: int) -> np.ndarray:
    """Deterministic uniform [0, 1) numbers from integer ids (splitmix64 finaliser)."""
    h = ids.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
    h ^= np.uint64(key & 0xFFFFFFFFFFFFFFFF)
    h ^= h >> np.uint64(31)
    h *= np.uint64(0xBF58476D1CE4E5B9)
    h ^= h >> np.uint64(27)
    h *= np.uint64(0x94D049BB133111EB)
    h ^= h >> np.uint64(31)
    return (h >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def _footprints(
    origin: np.ndarray,
    R: np.ndarray,
    rho_min: np.ndarray,
    rho_max: np.ndarray,
    dz_lo: np.ndarray,
    dz_hi: np.ndarray,
    az_lo: np.ndarray,
    az_hi: np.ndarray,
    full_az: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sensor-frame angular bounds from level-frame ones, widened by the sensor's tilt."""
    tilt = float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))
    inside = rho_min <= 1e-6
    safe_min = np.where(inside, 1.0, rho_min)
    el_hi = np.where(dz_hi > 0, np.arctan2(dz_hi, safe_min), np.arctan2(dz_hi, rho_max))
    el_lo = np.where(dz_lo < 0, np.arctan2(dz_lo, safe_min), np.arctan2(dz_lo, rho_max))
    el_hi = np.where(inside & (dz_hi > 0), np.pi / 2, el_hi) + tilt + _EPS
    el_lo = np.where(inside & (dz_lo < 0), -np.pi / 2, el_lo) - tilt - _EPS
    steep = np.maximum(np.abs(el_lo), np.abs(el_hi))
    full = full_az | inside | (steep > np.radians(75))
    m_az = tilt / np.cos(np.minimum(steep, np.radians(75))) + _EPS
    return el_lo, el_hi, az_lo - m_az, az_hi + m_az, full


def _sensor_yaw(R: np.ndarray) -> float:
    """Yaw of the sensor's forward axis in the world."""
    return float(np.arctan2(R[1, 0], R[0, 0]))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _disk_bounds(origin, yaw, xy, radius, z_lo, z_hi):
    d = xy - origin[:2]
    rho_c = np.hypot(d[:, 0], d[:, 1])
    inside = rho_c <= radius + 0.05
    az_c = _wrap(np.arctan2(d[:, 1], d[:, 0]) - yaw)
    half = np.arcsin(np.clip(radius / np.maximum(rho_c, 1e-9), 0.0, 1.0))
    rho_min = np.where(inside, 0.0, rho_c - radius)
    return (
        rho_min,
        rho_c + radius,
        z_lo - origin[2],
        z_hi - origin[2],
        az_c - half,
        az_c + half,
        inside,
    )


def _box_bounds(origin, yaw, boxes):
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    corners = boxes.center[:, None, :] + np.einsum("bij,kj,bj->bki", boxes.axes, signs, boxes.half)
    rel = corners - origin
    rho = np.hypot(rel[..., 0], rel[..., 1])
    az_c = np.arctan2(boxes.center[:, 1] - origin[1], boxes.center[:, 0] - origin[0])
    daz = _wrap(np.arctan2(rel[..., 1], rel[..., 0]) - az_c[:, None])
    lo, hi = daz.min(axis=1), daz.max(axis=1)
    # Horizontal distance to the footprint, in the box's own xy plane (boxes tilt little).
    p_local = np.einsum("bji,bj->bi", boxes.axes, origin - boxes.center)
    dx = np.maximum(np.abs(p_local[:, 0]) - boxes.half[:, 0], 0.0)
    dy = np.maximum(np.abs(p_local[:, 1]) - boxes.half[:, 1], 0.0)
    tilt_margin = boxes.half[:, 2] * np.sqrt(np.maximum(1.0 - boxes.axes[:, 2, 2] ** 2, 0.0))
    rho_min = np.maximum(np.hypot(dx, dy) - tilt_margin - 0.01, 0.0)
    az_mid = _wrap(az_c - yaw)
    full = (hi - lo) > np.pi
    return (
        rho_min,
        rho.max(axis=1),
        rel[..., 2].min(axis=1),
        rel[..., 2].max(axis=1),
        az_mid + lo,
        az_mid + hi,
        full,
    )


def _blocks(grid: RayGrid, el_lo, el_hi, az_lo, az_hi, full):
    """Yield (index, row slice, column slice) blocks of the grid each primitive may cover."""
    r0 = np.searchsorted(grid.elevation, el_lo, side="left")
    r1 = np.searchsorted(grid.elevation, el_hi, side="right")
    a0, step, w = grid.azimuth[0], grid.az_step, grid.shape[1]
    c0 = np.ceil((az_lo - a0) / step).astype(np.int64)
    c1 = np.floor((az_hi - a0) / step).astype(np.int64) + 1
    out = []
    for k in np.nonzero(r1 > r0)[0]:
        rows = slice(int(r0[k]), int(r1[k]))
        if grid.wrap:
            if full[k] or c1[k] - c0[k] >= w:
                out.append((k, rows, slice(0, w)))
                continue
            lo, hi = int(c0[k]) % w, int(c1[k]) % w
            if lo < hi:
                out.append((k, rows, slice(lo, hi)))
            elif lo > hi:
                out.append((k, rows, slice(lo, w)))
                if hi > 0:
                    out.append((k, rows, slice(0, hi)))
        else:
            lo, hi = (0, w) if full[k] else (max(int(c0[k]), 0), min(int(c1[k]), w))
            if hi > lo:
                out.append((k, rows, slice(lo, hi)))
    return out


def _box_t(o, d, Q, center_l, half, want_face):
    """Slab test. ``Q`` maps sensor-frame directions to the box frame; ``center_l`` is the
    sensor origin in the box frame. Returns distances (inf = miss) and, if asked, whether
    the entry face is the top/bottom (local z)."""
    dx, dy, dz = d
    t_in = t_out = tnz = None
    tn_xy = None
    for j in range(3):
        dl = Q[j, 0] * dx + Q[j, 1] * dy + Q[j, 2] * dz
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.float32(1.0) / dl
        ta = np.float32(-half[j] - center_l[j]) * inv
        tb = np.float32(half[j] - center_l[j]) * inv
        tn = np.minimum(ta, tb)
        tf = np.maximum(ta, tb)
        if t_in is None:
            t_in, t_out = tn, tf
        else:
            if j == 2 and want_face:
                tn_xy = t_in
                tnz = tn
            t_in = np.maximum(t_in, tn)
            t_out = np.minimum(t_out, tf)
    hit = (t_in <= t_out) & (t_in > 0)
    t = np.where(hit, t_in, np.float32(np.inf))
    top = (tnz >= tn_xy) if want_face else None
    return t, top


def _cyl_t(o, d, xy, z, r):
    ox, oy = np.float32(o[0] - xy[0]), np.float32(o[1] - xy[1])
    dx, dy, dz = d
    a = dx * dx + dy * dy
    b = ox * dx + oy * dy
    c = np.float32(ox * ox + oy * oy - r * r)
    disc = b * b - a * c
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = (-b - np.sqrt(np.maximum(disc, 0))) / a
    zs = np.float32(o[2]) + ts * dz
    t = np.where((disc >= 0) & (ts > 0) & (zs >= z[0]) & (zs <= z[1]), ts, np.float32(np.inf))
    if o[2] > z[1]:
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = np.float32(z[1] - o[2]) / dz
        px, py = ox + tt * dx, oy + tt * dy
        top = (tt > 0) & (px * px + py * py <= np.float32(r * r)) & (tt < t)
        t = np.where(top, tt, t)
    return t


def _sph_t(o, d, center, radii):
    s = radii[0] / radii[1]
    oc = (o - center) * np.array([1.0, 1.0, s])
    c = float(oc @ oc) - radii[0] ** 2
    dx, dy, dz = d
    if c <= 0:
        return np.full(dx.shape, np.inf, dtype=np.float32)  # origin inside: no visible surface
    dzs = dz * np.float32(s)
    a = dx * dx + dy * dy + dzs * dzs
    b = np.float32(oc[0]) * dx + np.float32(oc[1]) * dy + np.float32(oc[2]) * dzs
    disc = b * b - a * np.float32(c)
    t = (-b - np.sqrt(np.maximum(disc, 0))) / a
    return np.where((disc >= 0) & (t > 0), t, np.float32(np.inf))


def cast(
    grid: RayGrid,
    T_world_sensor: np.ndarray,
    prims: Primitives,
    ground: Ground | None,
    max_range: float,
    pass_prob: dict[int, float] | None = None,
    key: int = 0,
    second: bool = False,
    face_labels: tuple[int, ...] = (),
) -> Hits:
    """Cast every ray of ``grid`` from the sensor pose; nearest hits within ``max_range``.

    ``pass_prob[label]`` lets that fraction of rays pass through primitives of a class
    (foliage, fences), decided by a hash of (ray, primitive, ``key``) so runs are
    reproducible. ``second`` also keeps the second-nearest hit of each ray. Boxes whose
    label is in ``face_labels`` record whether their top face was hit (``Hits.face``).
    """
    R = T_world_sensor[:3, :3].astype(np.float64)
    o = T_world_sensor[:3, 3].astype(np.float64)
    H, W = grid.shape
    R32 = R.astype(np.float32)
    wx = R32[0, 0] * grid.dx + R32[0, 1] * grid.dy + R32[0, 2] * grid.dz
    wy = R32[1, 0] * grid.dx + R32[1, 1] * grid.dy + R32[1, 2] * grid.dz
    wz = R32[2, 0] * grid.dx + R32[2, 1] * grid.dy + R32[2, 2] * grid.dz
    inf = np.float32(np.inf)
    if ground is not None:
        t1 = ground.intersect(o, (wx, wy, wz), max_range)
    else:
        t1 = np.full((H, W), inf, dtype=np.float32)
    p1 = np.where(np.isfinite(t1), GROUND_HIT, NO_HIT).astype(np.int32)
    face = np.full((H, W), -1, dtype=np.int8)
    t2 = np.full((H, W), inf, dtype=np.float32) if second else None
    p2 = np.full((H, W), NO_HIT, dtype=np.int32) if second else None
    pass_prob = pass_prob or {}
    yaw = _sensor_yaw(R)
    col_ids = np.arange(W, dtype=np.int64)

    def update(k_global, rows, cols, t, top, label):
        p = pass_prob.get(int(label), 0.0)
        if p > 0:
            ids = (
                np.arange(rows.start, rows.stop, dtype=np.int64)[:, None] * W + col_ids[None, cols]
            )
            u = _hash_uniform(ids, key * 1000003 + k_global)
            t = np.where(u < p, inf, t)
        tb = t1[rows, cols]
        closer = t < tb
        if second:
            t2b = t2[rows, cols]
            beat2 = t < t2b
            p2[rows, cols] = np.where(
                closer, p1[rows, cols], np.where(beat2, k_global, p2[rows, cols])
            )
            t2[rows, cols] = np.where(closer, tb, np.minimum(t, t2b))
        elif not closer.any():
            return
        t1[rows, cols] = np.where(closer, t, tb)
        p1[rows, cols] = np.where(closer, k_global, p1[rows, cols])
        if top is not None:
            face[rows, cols] = np.where(closer, np.where(top, 2, 0), face[rows, cols])

    index_maps = _index_maps(prims, o, max_range)
    b, c, e = (
        s.take(i)
        for s, i in zip((prims.boxes, prims.cylinders, prims.spheroids), index_maps, strict=True)
    )
    offsets = (0, len(prims.boxes), len(prims.boxes) + len(prims.cylinders))
    sensor_dirs = (grid.dx, grid.dy, grid.dz)
    world_dirs = (wx, wy, wz)

    def view(planes, rows, cols):
        return tuple(p[rows, cols] for p in planes)

    if len(b):
        bounds = _footprints(o, R, *_box_bounds(o, yaw, b))
        Q = np.einsum("bji,jk->bik", b.axes, R).astype(np.float32)  # sensor dir -> box frame
        o_l = np.einsum("bji,bj->bi", b.axes, o - b.center)
        want = np.isin(b.label, face_labels)
        for k, rows, cols in _blocks(grid, *bounds):
            t, top = _box_t(o, view(sensor_dirs, rows, cols), Q[k], o_l[k], b.half[k], want[k])
            update(int(index_maps[0][k]) + offsets[0], rows, cols, t, top, b.label[k])
    if len(c):
        bounds = _footprints(o, R, *_disk_bounds(o, yaw, c.xy, c.radius, c.z[:, 0], c.z[:, 1]))
        for k, rows, cols in _blocks(grid, *bounds):
            t = _cyl_t(o, view(world_dirs, rows, cols), c.xy[k], c.z[k], c.radius[k])
            update(int(index_maps[1][k]) + offsets[1], rows, cols, t, None, c.label[k])
    if len(e):
        zc, rv = e.center[:, 2], e.radii[:, 1]
        bounds = _footprints(
            o, R, *_disk_bounds(o, yaw, e.center[:, :2], e.radii[:, 0], zc - rv, zc + rv)
        )
        for k, rows, cols in _blocks(grid, *bounds):
            t = _sph_t(o, view(world_dirs, rows, cols), e.center[k], e.radii[k])
            update(int(index_maps[2][k]) + offsets[2], rows, cols, t, None, e.label[k])
    far = t1 > max_range
    t1[far] = inf
    p1[far] = NO_HIT
    if second:
        far2 = t2 > max_range
        t2[far2] = inf
        p2[far2] = NO_HIT
    return Hits(t1, p1, face, t2, p2)


def _index_maps(prims: Primitives, o: np.ndarray, max_range: float):
    """Indices, within each kind, of the primitives that can come within ``max_range``."""
    out = []
    for s in (prims.boxes, prims.cylinders, prims.spheroids):
        d = np.linalg.norm(s.center - o, axis=1) - s.bounding_radius()
        out.append(np.nonzero(d < max_range)[0])
    return out
