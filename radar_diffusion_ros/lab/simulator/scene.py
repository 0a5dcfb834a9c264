"""Procedural urban scene along a winding road, and the ego drive through it.

The scene frame is local to one clip (z up, ground near z = 0). A road centreline made of
straight pieces and circular arcs carries lanes, parking strips, raised sidewalks with
curbs, buildings, fences, trees, poles, parked and moving cars, cyclists and pedestrians.
The ground is a smooth height field (flat, or rolling hills of a few per cent grade), so
that ground removal is tested on terrain that is not one plane in the sensor frame.

This module is the facade: :class:`SceneConfig`, :class:`Scene` and
:func:`generate_scene`. The parts live beside it: ``ground`` (height field), ``road``
(centreline and lane layout), ``placement`` (object bodies set on the ground),
``static_objects`` (what stands along the road) and ``motion`` (ego drive and movers).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from radar_diffusion_ros.lab.simulator import labels as L
from radar_diffusion_ros.lab.simulator.ground import Ground, make_ground
from radar_diffusion_ros.lab.simulator.motion import EgoTrajectory, Movers, make_movers
from radar_diffusion_ros.lab.simulator.placement import (
    car_parts,
    ground_axes,
    parts_on_ground,
    pedestrian_parts,
)
from radar_diffusion_ros.lab.simulator.primitives import (
    Boxes,
    Cylinders,
    Primitives,
    Spheroids,
)
from radar_diffusion_ros.lab.simulator.road import LANE_OFFSET, Road, make_road
from radar_diffusion_ros.lab.simulator.scene_config import SceneConfig
from radar_diffusion_ros.lab.simulator.static_objects import static_objects

__all__ = ["EgoTrajectory", "Ground", "Road", "Scene", "SceneConfig", "generate_scene"]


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
            off, half = car_parts(sz[:, 0], sz[:, 1], sz[:, 2], sz[:, 3] > 0.5)
            boxes.append(
                parts_on_ground(self.ground, x[car], y[car], h[car], off, half, L.CAR, vel[car])
            )
        ped = m.kind == L.PEDESTRIAN
        if ped.any():
            c, s_ = pedestrian_parts(
                self.ground, x[ped], y[ped], m.size[ped], vel[ped], L.PEDESTRIAN
            )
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
                parts_on_ground(self.ground, x[cyc], y[cyc], h[cyc], off, half, L.CYCLIST, vel[cyc])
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
    road = make_road(rng, cfg.margin * 2 + path_len)
    ground, hilly = make_ground(rng, cfg)
    static = static_objects(rng, road, ground, cfg)
    movers = make_movers(rng, road, duration, cfg)
    return Scene(road=road, ground=ground, hilly=hilly, static=static, movers=movers, ego=ego)
