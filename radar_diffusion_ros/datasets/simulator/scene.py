"""Procedural urban scene along a winding road, and the ego drive through it.

The scene frame is local to one clip (z up, ground near z = 0). A road centreline made of
straight pieces and circular arcs carries lanes, parking strips, raised sidewalks with
curbs, buildings, fences, trees, poles, parked and moving cars, cyclists and pedestrians.
The ground is a smooth height field (flat, or rolling hills of a few per cent grade), so
that ground removal is tested on terrain that is not one plane in the sensor frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial import cKDTree

from radar_diffusion_ros.datasets.simulator import labels as L
from radar_diffusion_ros.datasets.simulator.primitives import (
    Boxes,
    Cylinders,
    Primitives,
    Spheroids,
)

__all__ = ["EgoTrajectory", "Ground", "Road", "Scene", "SceneConfig", "generate_scene"]

LANE_OFFSET = 1.75  # lane centre from the road centreline (ego drives at -LANE_OFFSET)
LANE_HALF_WIDTH = 3.5  # centreline to the edge of the driving lanes
PARKING_WIDTH = 2.2


@dataclass(frozen=True)
class SceneConfig:
    """Knobs of the procedural scene. ``terrain='random'`` draws flat or hilly per clip."""

    terrain: Literal["random", "flat", "hilly"] = "random"
    hill_grade: float = 0.06  # largest gradient of hilly terrain
    speed_range: tuple[float, float] = (5.0, 12.0)  # ego speed, m/s
    density: float = 1.0  # multiplies the number of objects
    margin: float = 130.0  # road built beyond the ego path at both ends, m
    frame_period: float = 0.1  # LiDAR is the lead sensor at 10 Hz


# --- ground -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Ground:
    """Height field z = c + g.xy + sum_i a_i sin(k_i.xy + phi_i): smooth, so Newton converges."""

    offset: float
    grade: np.ndarray  # (2,)
    amp: np.ndarray  # (K,)
    wavevec: np.ndarray  # (K, 2)
    phase: np.ndarray  # (K,)

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        z = self.offset + self.grade[0] * x + self.grade[1] * y
        for a, (kx, ky), p in zip(self.amp, self.wavevec, self.phase, strict=True):
            z = z + a * np.sin(kx * x + ky * y + p)
        return z

    def gradient(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        gx = np.full(np.shape(x), self.grade[0])
        gy = np.full(np.shape(x), self.grade[1])
        for a, (kx, ky), p in zip(self.amp, self.wavevec, self.phase, strict=True):
            c = a * np.cos(kx * x + ky * y + p)
            gx = gx + c * kx
            gy = gy + c * ky
        return gx, gy

    def normal(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        gx, gy = self.gradient(x, y)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def intersect(
        self, origin: np.ndarray, dirs: tuple[np.ndarray, np.ndarray, np.ndarray], max_range: float
    ) -> np.ndarray:
        """Distance along each unit ray (three float32 direction planes) to the ground.

        inf where there is none within ``max_range``. A plane is solved in closed form;
        hills by Newton iteration from the tangent plane under the origin, in float32 with
        each sine's phase split as A + t B (A per scene, B per ray). A result is kept only
        if it converged onto a crossing from above.
        """
        o = np.asarray(origin, dtype=np.float64)
        dx, dy, dz = dirs
        f32 = np.float32
        h0 = o[2] - float(self.height(o[0], o[1]))
        gx0, gy0 = (float(v) for v in self.gradient(o[0], o[1]))
        # Height of the ray above the plane through the origin's ground point with the
        # constant grade only: f_lin(t) = h_lin + t * s_lin.
        h_lin = f32(o[2] - self.offset - self.grade[0] * o[0] - self.grade[1] * o[1])
        s_lin = dz - (f32(self.grade[0]) * dx + f32(self.grade[1]) * dy)
        inf = f32(np.inf)
        if len(self.amp) == 0:
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(s_lin < -1e-7, h_lin / -s_lin, inf)
            return np.where(t <= max_range, t, inf).astype(np.float32)
        A = [
            f32(kx * o[0] + ky * o[1] + p)
            for (kx, ky), p in zip(self.wavevec, self.phase, strict=True)
        ]
        B = [f32(kx) * dx + f32(ky) * dy for kx, ky in self.wavevec]
        amp = [f32(a) for a in self.amp]
        slope0 = dz - (f32(gx0) * dx + f32(gy0) * dy)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(slope0 < -1e-6, f32(h0) / -slope0, f32(max_range))
        t = np.clip(t, 0, 1.5 * max_range).astype(np.float32)

        def f_and_fp(t):
            f = h_lin + t * s_lin
            fp = s_lin
            for a_i, A_i, B_i in zip(amp, A, B, strict=True):
                arg = A_i + t * B_i
                f = f - a_i * np.sin(arg)
                fp = fp - a_i * B_i * np.cos(arg)
            return f, fp

        for _ in range(4):
            f, fp = f_and_fp(t)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = np.where(fp < -1e-7, f / fp, 0)
            t = np.clip(t - step, 0, 1.5 * max_range).astype(np.float32)
        f, fp = f_and_fp(t)
        ok = (np.abs(f) < 3e-3) & (fp < 0) & (t > 0) & (t <= max_range)
        return np.where(ok, t, inf).astype(np.float32)


def _make_ground(rng: np.random.Generator, cfg: SceneConfig) -> tuple[Ground, bool]:
    hilly = cfg.terrain == "hilly" or (cfg.terrain == "random" and rng.random() < 0.45)
    grade = rng.normal(0.0, 0.01, 2) if cfg.terrain != "flat" else np.zeros(2)
    if not hilly:
        return Ground(0.0, grade, np.zeros(0), np.zeros((0, 2)), np.zeros(0)), False
    k_count = 3
    wavelength = rng.uniform(90.0, 220.0, k_count)
    angle = rng.uniform(0, 2 * np.pi, k_count)
    k = 2 * np.pi / wavelength
    wavevec = np.column_stack([k * np.cos(angle), k * np.sin(angle)])
    # Share the grade budget between components: sum |a_i k_i| <= hill_grade.
    share = rng.dirichlet(np.ones(k_count))
    amp = cfg.hill_grade * share / k
    phase = rng.uniform(0, 2 * np.pi, k_count)
    return Ground(0.0, grade * 0.5, amp, wavevec, phase), True


# --- road ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Road:
    """Centreline of straights and arcs, parameterised by arc length s (extends straight)."""

    start: np.ndarray  # (P,) arc length at each piece start
    kappa: np.ndarray  # (P,) curvature, 0 for straights, > 0 turns left
    x0: np.ndarray
    y0: np.ndarray
    h0: np.ndarray
    length: float
    half_right: float  # centreline to the right curb
    half_left: float
    parking_right: bool
    parking_left: bool
    sidewalk_right: float
    sidewalk_left: float
    curb_height: float

    def frame(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, heading) of the centreline at arc length s."""
        s = np.asarray(s, dtype=np.float64)
        i = np.clip(np.searchsorted(self.start, s, side="right") - 1, 0, len(self.start) - 1)
        u = s - self.start[i]
        k = self.kappa[i]
        # Beyond the road's ends, continue straight.
        past = s > self.length
        k = np.where(past | (s < 0), 0.0, k)
        h0 = self.h0[i]
        x0, y0 = self.x0[i], self.y0[i]
        # Past the last piece: restart from the end pose, straight.
        if np.any(past):
            xe, ye, he = self._end
            u = np.where(past, s - self.length, u)
            h0 = np.where(past, he, h0)
            x0 = np.where(past, xe, x0)
            y0 = np.where(past, ye, y0)
        h = h0 + k * u
        safe = np.where(np.abs(k) < 1e-12, 1.0, k)
        x = np.where(np.abs(k) < 1e-12, x0 + u * np.cos(h0), x0 + (np.sin(h) - np.sin(h0)) / safe)
        y = np.where(np.abs(k) < 1e-12, y0 + u * np.sin(h0), y0 - (np.cos(h) - np.cos(h0)) / safe)
        return x, y, h

    @property
    def _end(self) -> tuple[float, float, float]:
        i = len(self.start) - 1
        u = self.length - self.start[i]
        k = self.kappa[i]
        h = self.h0[i] + k * u
        if abs(k) < 1e-12:
            return (
                self.x0[i] + u * math.cos(self.h0[i]),
                self.y0[i] + u * math.sin(self.h0[i]),
                h,
            )
        return (
            self.x0[i] + (math.sin(h) - math.sin(self.h0[i])) / k,
            self.y0[i] - (math.cos(h) - math.cos(self.h0[i])) / k,
            h,
        )

    def point(
        self, s: np.ndarray, lateral: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, heading) at arc length s, ``lateral`` metres to the left of the centreline."""
        x, y, h = self.frame(s)
        return x - lateral * np.sin(h), y + lateral * np.cos(h), h

    def curvature(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        i = np.clip(np.searchsorted(self.start, s, side="right") - 1, 0, len(self.start) - 1)
        return np.where((s < 0) | (s > self.length), 0.0, self.kappa[i])


def _make_road(rng: np.random.Generator, length: float) -> Road:
    starts, kappas = [], []
    x, y, h = 0.0, 0.0, 0.0
    xs, ys, hs = [], [], []
    s = 0.0
    straight = True
    while s < length:
        if straight:
            seg, k = rng.uniform(30.0, 90.0), 0.0
        else:
            radius = rng.uniform(28.0, 90.0)
            turn = rng.uniform(np.radians(15), np.radians(80))
            # Keep the heading within +-80 deg of the start: the road never loops back.
            sign = rng.choice([-1.0, 1.0])
            if abs(h + sign * turn) > np.radians(80):
                sign = -sign
            seg, k = radius * turn, sign / radius
        starts.append(s)
        kappas.append(k)
        xs.append(x)
        ys.append(y)
        hs.append(h)
        h1 = h + k * seg
        if k == 0.0:
            x, y = x + seg * math.cos(h), y + seg * math.sin(h)
        else:
            x, y = x + (math.sin(h1) - math.sin(h)) / k, y - (math.cos(h1) - math.cos(h)) / k
        h = h1
        s += seg
        straight = (not straight) if rng.random() < 0.8 else straight
    parking_r, parking_l = bool(rng.random() < 0.6), bool(rng.random() < 0.5)
    return Road(
        start=np.array(starts),
        kappa=np.array(kappas),
        x0=np.array(xs),
        y0=np.array(ys),
        h0=np.array(hs),
        length=float(s),
        half_right=LANE_HALF_WIDTH + (PARKING_WIDTH if parking_r else 0.0),
        half_left=LANE_HALF_WIDTH + (PARKING_WIDTH if parking_l else 0.0),
        parking_right=parking_r,
        parking_left=parking_l,
        sidewalk_right=float(rng.uniform(2.5, 5.0)),
        sidewalk_left=float(rng.uniform(2.5, 5.0)),
        curb_height=float(rng.uniform(0.10, 0.15)),
    )


# --- orientation helpers -------------------------------------------------------------------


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


def _parts_on_ground(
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


def _car_parts(length: np.ndarray, width: np.ndarray, height: np.ndarray, van: np.ndarray):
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


# --- ego ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EgoTrajectory:
    """Arc length of the ego along its lane: s(t) = s0 + v t + smooth speed oscillation."""

    s0: float
    v_mean: float
    v_amp: float
    period: float
    phase: float

    def s(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        w = 2 * np.pi / self.period
        return (
            self.s0
            + self.v_mean * t
            + self.v_amp / w * (np.cos(self.phase) - np.cos(w * t + self.phase))
        )

    def speed(self, t: np.ndarray) -> np.ndarray:
        w = 2 * np.pi / self.period
        return self.v_mean + self.v_amp * np.sin(w * np.asarray(t) + self.phase)


# --- moving objects -----------------------------------------------------------------------


@dataclass(frozen=True)
class Movers:
    """Objects moving along the road: s(t) = s0 + v t (+ ego-following for lead cars)."""

    kind: np.ndarray  # class id
    s0: np.ndarray
    v: np.ndarray  # ds/dt, signed
    lateral: np.ndarray
    backwards: np.ndarray  # bool: faces -s
    follow: np.ndarray  # bool: s(t) = ego.s(t) + s0 + gap_amp sin(...)
    gap_amp: np.ndarray
    gap_w: np.ndarray
    size: np.ndarray  # (M, 4): length, width, height, van flag / radius


@dataclass
class Scene:
    """One clip's world: road, ground, static primitives, movers and the ego's drive."""

    road: Road
    ground: Ground
    hilly: bool
    static: Primitives
    movers: Movers
    ego: EgoTrajectory
    base_to_sensors: dict[str, np.ndarray] = field(default_factory=dict)

    def ego_base_pose(self, t: float) -> np.ndarray:
        """T_scene_base: the vehicle frame on the ground under the rear axle (x forward)."""
        s = self.ego.s(np.array([t]))
        x, y, h = self.road.point(s, np.array([-LANE_OFFSET]))
        T = np.eye(4)
        T[:3, :3] = ground_axes(self.ground, x, y, h)[0]
        T[:3, 3] = [x[0], y[0], float(self.ground.height(x, y)[0])]
        return T

    def _mover_s(self, t: float) -> np.ndarray:
        m = self.movers
        follow_s = self.ego.s(np.array([t]))[0] + m.s0 + m.gap_amp * np.sin(m.gap_w * t)
        return np.where(m.follow, follow_s, m.s0 + m.v * t)

    def dynamic_at(self, t: float) -> Primitives:
        """Primitives of the moving objects at time t, with their world velocities."""
        m = self.movers
        if len(m.kind) == 0:
            return Primitives(Boxes.empty(), Cylinders.empty(), Spheroids.empty())
        dt = 1e-3
        s = self._mover_s(t)
        x, y, h = self.road.point(s, m.lateral)
        x1, y1, _ = self.road.point(self._mover_s(t + dt), m.lateral)
        x0, y0, _ = self.road.point(self._mover_s(t - dt), m.lateral)
        z1, z0 = self.ground.height(x1, y1), self.ground.height(x0, y0)
        vel = np.column_stack([x1 - x0, y1 - y0, z1 - z0]) / (2 * dt)
        h = np.where(m.backwards, h + np.pi, h)
        boxes, cyls, sphs = [], [], []
        car = m.kind == L.CAR
        if car.any():
            sz = m.size[car]
            off, half = _car_parts(sz[:, 0], sz[:, 1], sz[:, 2], sz[:, 3] > 0.5)
            boxes.append(
                _parts_on_ground(self.ground, x[car], y[car], h[car], off, half, L.CAR, vel[car])
            )
        ped = m.kind == L.PEDESTRIAN
        if ped.any():
            c, s_ = _pedestrians(self.ground, x[ped], y[ped], m.size[ped], vel[ped], L.PEDESTRIAN)
            cyls.append(c)
            sphs.append(s_)
        cyc = m.kind == L.CYCLIST
        if cyc.any():
            sz = m.size[cyc]
            n = int(cyc.sum())
            off = np.zeros((n, 1, 3))
            off[:, 0, 2] = 0.55
            half = np.tile(np.array([0.85, 0.08, 0.5]), (n, 1, 1))
            boxes.append(
                _parts_on_ground(
                    self.ground, x[cyc], y[cyc], h[cyc], off, half, L.CYCLIST, vel[cyc]
                )
            )
            gz = self.ground.height(x[cyc], y[cyc])
            cyls.append(
                Cylinders(
                    np.column_stack([x[cyc], y[cyc]]),
                    np.column_stack([gz + 0.85, gz + sz[:, 2] - 0.25]),
                    sz[:, 1],
                    np.full(n, L.CYCLIST),
                    vel[cyc],
                )
            )
            sphs.append(
                Spheroids(
                    np.column_stack([x[cyc], y[cyc], gz + sz[:, 2] - 0.12]),
                    np.tile([0.13, 0.14], (n, 1)),
                    np.full(n, L.CYCLIST),
                    vel[cyc],
                )
            )
        return Primitives(Boxes.concat(boxes), Cylinders.concat(cyls), Spheroids.concat(sphs))

    def primitives_at(self, t: float) -> Primitives:
        return Primitives.concat([self.static, self.dynamic_at(t)])


def _pedestrians(ground, x, y, size, vel, label):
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


# --- scene generation -------------------------------------------------------------------------


def generate_scene(rng: np.random.Generator, duration: float, cfg: SceneConfig) -> Scene:
    """A random scene long enough for ``duration`` seconds of driving, plus margins."""
    v_lo, v_hi = cfg.speed_range
    v_mean = float(rng.uniform(v_lo + 1.0, v_hi - 1.0))
    v_amp = float(rng.uniform(0.0, min(v_mean - v_lo, v_hi - v_mean)))
    ego = EgoTrajectory(
        s0=cfg.margin,
        v_mean=v_mean,
        v_amp=v_amp,
        period=float(rng.uniform(8.0, 25.0)),
        phase=float(rng.uniform(0, 2 * np.pi)),
    )
    path_len = float(ego.s(np.array([duration]))[0] - ego.s0)
    road = _make_road(rng, cfg.margin * 2 + path_len)
    ground, hilly = _make_ground(rng, cfg)
    static = _static_objects(rng, road, ground, cfg.density)
    movers = _movers(rng, road, duration, cfg.density)
    return Scene(road=road, ground=ground, hilly=hilly, static=static, movers=movers, ego=ego)


def _pieces(road: Road) -> list[tuple[float, float, float]]:
    ends = np.append(road.start[1:], road.length)
    return [
        (float(a), float(b), float(k)) for a, b, k in zip(road.start, ends, road.kappa, strict=True)
    ]


def _static_objects(
    rng: np.random.Generator, road: Road, ground: Ground, density: float
) -> Primitives:
    boxes: list[Boxes] = []
    cyls: list[Cylinders] = []
    sphs: list[Spheroids] = []

    def add_box(x, y, h, z_lo, z_hi, length, width, label, follow_ground):
        x, y, h = np.atleast_1d(x), np.atleast_1d(y), np.atleast_1d(h)
        n = len(x)
        if n == 0:
            return
        z_lo, z_hi = np.broadcast_to(z_lo, (n,)), np.broadcast_to(z_hi, (n,))
        length, width = np.broadcast_to(length, (n,)), np.broadcast_to(width, (n,))
        if follow_ground:
            off = np.zeros((n, 1, 3))
            off[:, 0, 2] = 0.5 * (z_lo + z_hi)
            half = np.stack([length / 2, width / 2, 0.5 * (z_hi - z_lo)], -1)[:, None, :]
            boxes.append(_parts_on_ground(ground, x, y, h, off, half, label, np.zeros((n, 3))))
        else:
            gz = ground.height(x, y)
            center = np.column_stack([x, y, gz + 0.5 * (z_lo + z_hi)])
            half = np.column_stack([length / 2, width / 2, 0.5 * (z_hi - z_lo)])
            boxes.append(Boxes(center, upright_axes(h), half, np.full(n, label), np.zeros((n, 3))))

    for side, sign in (("right", -1.0), ("left", 1.0)):
        half_w = road.half_right if side == "right" else road.half_left
        walk = road.sidewalk_right if side == "right" else road.sidewalk_left
        parking = road.parking_right if side == "right" else road.parking_left
        verge = 8.0
        # Sidewalk slabs: top = curb height above the ground, sunk 0.6 m into it.
        for a, b, k in _pieces(road):
            step = 3.0 if k != 0 else 8.0
            n = max(1, math.ceil((b - a) / step))
            edges = np.linspace(a, b, n + 1)
            mid = 0.5 * (edges[:-1] + edges[1:])
            lat = sign * (half_w + 0.5 * (walk + verge))
            x, y, h = road.point(mid, np.full(n, lat))
            add_box(
                x,
                y,
                h,
                -0.6,
                road.curb_height,
                np.diff(edges) + 0.25,
                walk + verge,
                L.SIDEWALK,
                True,
            )
        front = half_w + walk
        for a, b, k in _pieces(road):
            if k != 0:
                # Curves: trees and fences only (a long box would cut the bend).
                _trees(rng, road, ground, a, b, sign * (half_w + 1.0), density, cyls, sphs)
                if rng.random() < 0.5:
                    _fence(rng, road, a, b, sign * (front + 0.3), add_box)
                continue
            s = a + rng.uniform(0, 6)
            while s < b - 8:
                length = rng.uniform(8.0, 35.0)
                length = min(length, b - s - 1.0)
                if length < 6 or rng.random() > 0.8 * min(density, 1.25):
                    gap = rng.uniform(3.0, 14.0)
                    if rng.random() < 0.6:
                        _fence(rng, road, s, min(s + gap, b), sign * (front + 0.3), add_box)
                    s += gap
                    continue
                depth = rng.uniform(8.0, 18.0)
                height = rng.uniform(5.0, 22.0)
                setback = rng.uniform(0.0, 1.5)
                mid = s + length / 2
                x, y, h = road.point(
                    np.array([mid]), np.array([sign * (front + setback + depth / 2)])
                )
                slope_drop = 0.08 * max(length, depth)
                add_box(x, y, h, -1.0 - slope_drop, height, length, depth, L.BUILDING, False)
                s += length + (rng.uniform(0.0, 6.0) if rng.random() < 0.5 else 0.0)
            if rng.random() < 0.55:
                _trees(
                    rng,
                    road,
                    ground,
                    a,
                    b,
                    sign * (half_w + rng.uniform(0.9, 1.4)),
                    density,
                    cyls,
                    sphs,
                )
        # Poles along the curb.
        s_pole = np.arange(rng.uniform(0, 20), road.length, rng.uniform(18.0, 35.0))
        if len(s_pole):
            x, y, _ = road.point(s_pole, np.full(len(s_pole), sign * (half_w + 0.45)))
            gz = ground.height(x, y)
            hgt = rng.uniform(4.0, 9.0, len(s_pole))
            cyls.append(
                Cylinders(
                    np.column_stack([x, y]),
                    np.column_stack([gz - 0.3, gz + hgt]),
                    rng.uniform(0.06, 0.13, len(s_pole)),
                    np.full(len(s_pole), L.POLE),
                    np.zeros((len(s_pole), 3)),
                )
            )
        if parking:
            _parked_cars(rng, road, ground, sign * (LANE_HALF_WIDTH + 1.1), density, boxes)

    prims = Primitives(Boxes.concat(boxes), Cylinders.concat(cyls), Spheroids.concat(sphs))
    prims = _clear_of_lanes(prims, road)
    backdrop = _backdrop(rng, road, ground, density)
    return Primitives(Boxes.concat([prims.boxes, backdrop]), prims.cylinders, prims.spheroids)


def _backdrop(rng: np.random.Generator, road: Road, ground: Ground, density: float) -> Boxes:
    """Buildings of the blocks behind the street, seen through gaps and beyond bends.

    They give the far (40-100 m) returns a city radar gets; kept 12 m clear of the road.
    """
    s = np.arange(rng.uniform(0, 20), road.length, 14.0 / max(density, 0.1))
    n = len(s)
    if n == 0:
        return Boxes.empty()
    side = rng.choice([-1.0, 1.0], n)
    x, y, h = road.point(s, side * rng.uniform(22.0, 90.0, n))
    h = h + rng.normal(0.0, np.radians(10.0), n)
    length, depth = rng.uniform(10.0, 35.0, n), rng.uniform(10.0, 25.0, n)
    height = rng.uniform(8.0, 26.0, n)
    gz = ground.height(x, y)
    base = gz - 1.0 - 0.08 * np.maximum(length, depth)
    boxes = Boxes(
        np.column_stack([x, y, 0.5 * (base + gz + height)]),
        upright_axes(h),
        np.column_stack([length / 2, depth / 2, 0.5 * (gz + height - base)]),
        np.full(n, L.BUILDING),
        np.zeros((n, 3)),
    )
    d = _footprint_distance(boxes, _centreline_tree(road))
    return boxes.take(np.nonzero(d >= 12.0)[0])


def _centreline_tree(road: Road) -> cKDTree:
    s = np.arange(-20.0, road.length + 20.0, 0.5)
    x, y, _ = road.frame(s)
    return cKDTree(np.column_stack([x, y]))


def _footprint_distance(b: Boxes, tree: cKDTree) -> np.ndarray:
    """Smallest distance from each box's footprint (corners, mid-edges, centre) to the road."""
    u = np.array([-1, 0, 1, -1, 1, -1, 0, 1, 0])
    v = np.array([-1, -1, -1, 0, 0, 1, 1, 1, 0])
    pts = (
        b.center[:, None, :2]
        + (u[None, :, None] * b.half[:, None, 0:1]) * b.axes[:, None, :2, 0]
        + (v[None, :, None] * b.half[:, None, 1:2]) * b.axes[:, None, :2, 1]
    )
    d, _ = tree.query(pts.reshape(-1, 2))
    return d.reshape(len(b), -1).min(axis=1)


def _fence(rng, road: Road, a: float, b: float, lat: float, add_box) -> None:
    n = max(1, math.ceil((b - a) / 4.0))
    edges = np.linspace(a, b, n + 1)
    mid = 0.5 * (edges[:-1] + edges[1:])
    x, y, h = road.point(mid, np.full(n, lat))
    add_box(x, y, h, -0.2, rng.uniform(1.0, 2.0), np.diff(edges) + 0.05, 0.06, L.FENCE, False)


def _trees(rng, road: Road, ground: Ground, a, b, lat, density, cyls, sphs) -> None:
    spacing = rng.uniform(7.0, 15.0) / max(density, 0.1)
    s = np.arange(a + rng.uniform(0, spacing), b, spacing)
    n = len(s)
    if n == 0:
        return
    x, y, _ = road.point(s, np.full(n, lat))
    gz = ground.height(x, y)
    rv = rng.uniform(1.2, 2.2, n)
    rh = rng.uniform(1.5, 3.0, n)
    trunk_h = rng.uniform(2.4, 3.5, n) + 0.5 * rv
    cyls.append(
        Cylinders(
            np.column_stack([x, y]),
            np.column_stack([gz - 0.3, gz + trunk_h]),
            rng.uniform(0.12, 0.25, n),
            np.full(n, L.TRUNK),
            np.zeros((n, 3)),
        )
    )
    sphs.append(
        Spheroids(
            np.column_stack([x, y, gz + trunk_h + 0.5 * rv]),
            np.column_stack([rh, rv]),
            np.full(n, L.FOLIAGE),
            np.zeros((n, 3)),
        )
    )


def _car_sizes(rng: np.random.Generator, n: int) -> np.ndarray:
    van = rng.random(n) < 0.15
    length = np.where(van, rng.uniform(4.8, 5.6, n), rng.uniform(3.8, 4.9, n))
    width = np.where(van, rng.uniform(1.9, 2.05, n), rng.uniform(1.7, 1.95, n))
    height = np.where(van, rng.uniform(1.9, 2.4, n), rng.uniform(1.4, 1.6, n))
    return np.column_stack([length, width, height, van.astype(float)])


def _parked_cars(rng, road: Road, ground: Ground, lat: float, density: float, boxes) -> None:
    slots, s = [], rng.uniform(0, 5)
    sizes = _car_sizes(rng, int(road.length / 4) + 2)
    i = 0
    while s < road.length and i < len(sizes):
        length = sizes[i, 0]
        if rng.random() < min(0.7 * density, 0.95):
            slots.append((s + length / 2, i))
        s += length + rng.uniform(0.8, 6.0)
        i += 1
    if not slots:
        return
    s_c = np.array([p[0] for p in slots])
    sz = sizes[[p[1] for p in slots]]
    x, y, h = road.point(s_c, np.full(len(s_c), lat))
    h = (
        h
        + rng.normal(0, np.radians(1.5), len(s_c))
        + np.where(rng.random(len(s_c)) < 0.15, np.pi, 0)
    )
    off, half = _car_parts(sz[:, 0], sz[:, 1], sz[:, 2], sz[:, 3] > 0.5)
    boxes.append(_parts_on_ground(ground, x, y, h, off, half, L.CAR, np.zeros((len(s_c), 3))))


def _clear_of_lanes(prims: Primitives, road: Road) -> Primitives:
    """Drop static objects that a bend pushed into the driving lanes (never into the ego's way)."""
    tree = _centreline_tree(road)
    clearance = LANE_HALF_WIDTH + 0.3

    b = prims.boxes
    if len(b):
        d = _footprint_distance(b, tree)
        keep_b = (d >= clearance) | (b.label == L.SIDEWALK)
        # Parked cars sit in the parking strip: keep them unless they reach the lanes.
        keep_b |= (b.label == L.CAR) & (d >= LANE_HALF_WIDTH - 0.05)
        b = b.take(np.nonzero(keep_b)[0])
    c = prims.cylinders
    if len(c):
        d, _ = tree.query(c.xy)
        c = c.take(np.nonzero(d - c.radius >= clearance)[0])
    # Crowns (the only static spheroids) may overhang the road: they start >= 2.4 m up.
    return Primitives(b, c, prims.spheroids)


def _movers(rng: np.random.Generator, road: Road, duration: float, density: float) -> Movers:
    rows: list[dict] = []
    span = road.length
    # Oncoming cars in the left lane.
    n = rng.poisson(density * span / 70.0)
    sizes = _car_sizes(rng, n)
    for i in range(n):
        v = rng.uniform(6.0, 13.0)
        rows.append(
            dict(
                kind=L.CAR,
                s0=rng.uniform(0, span + v * duration),
                v=-v,
                lateral=LANE_OFFSET,
                backwards=True,
                size=sizes[i],
            )
        )
    # A lead car (and sometimes a follower) in the ego lane, keeping a gap.
    for gap_sign, prob in ((1.0, 0.6), (-1.0, 0.35)):
        if rng.random() < prob:
            rows.append(
                dict(
                    kind=L.CAR,
                    s0=gap_sign * rng.uniform(14.0, 35.0),
                    v=0.0,
                    lateral=-LANE_OFFSET,
                    backwards=False,
                    follow=True,
                    gap_amp=rng.uniform(0.0, 6.0),
                    gap_w=rng.uniform(0.1, 0.4),
                    size=_car_sizes(rng, 1)[0],
                )
            )
    # Cyclists at the lane edges, both directions.
    for _ in range(rng.poisson(density * span / 120.0)):
        fwd = rng.random() < 0.6
        v = rng.uniform(3.0, 6.5)
        rows.append(
            dict(
                kind=L.CYCLIST,
                s0=rng.uniform(0, span),
                v=v if fwd else -v,
                lateral=-3.1 if fwd else 3.1,
                backwards=not fwd,
                size=np.array([1.7, rng.uniform(0.18, 0.24), rng.uniform(1.65, 1.9), 0.0]),
            )
        )
    # Pedestrians on the sidewalks, walking or standing.
    for _ in range(rng.poisson(density * span / 12.0)):
        right = rng.random() < 0.5
        half_w = road.half_right if right else road.half_left
        walk = road.sidewalk_right if right else road.sidewalk_left
        lat = half_w + rng.uniform(0.6, walk - 0.4)
        v = 0.0 if rng.random() < 0.3 else rng.uniform(0.8, 1.7) * rng.choice([-1.0, 1.0])
        rows.append(
            dict(
                kind=L.PEDESTRIAN,
                s0=rng.uniform(0, span),
                v=v,
                lateral=-lat if right else lat,
                backwards=v < 0,
                size=np.array([0.5, rng.uniform(0.18, 0.26), rng.uniform(1.5, 1.95), 0.0]),
            )
        )

    def col(name, default=0.0):
        return np.array([r.get(name, default) for r in rows], dtype=float)

    return Movers(
        kind=col("kind").astype(int),
        s0=col("s0"),
        v=col("v"),
        lateral=col("lateral"),
        backwards=col("backwards").astype(bool),
        follow=col("follow").astype(bool),
        gap_amp=col("gap_amp"),
        gap_w=col("gap_w"),
        size=np.array([r["size"] for r in rows]).reshape(-1, 4),
    )
