"""What moves in a procedural scene: the ego's drive along its lane and the road users.

Oncoming and lead cars, cyclists at the lane edges and pedestrians on the sidewalks, each
following the road at its own (signed) speed; lead cars keep a gap to the ego.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radar_diffusion_ros.lab.simulator import labels as L
from radar_diffusion_ros.lab.simulator.placement import car_sizes
from radar_diffusion_ros.lab.simulator.road import LANE_OFFSET, Road
from radar_diffusion_ros.lab.simulator.scene_config import SceneConfig

__all__ = ["EgoTrajectory", "Movers", "make_movers"]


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


def make_movers(rng: np.random.Generator, road: Road, duration: float, cfg: SceneConfig) -> Movers:
    density = cfg.density
    rows: list[dict] = []
    span = road.length
    # Oncoming cars in the left lane.
    n = rng.poisson(density * cfg.cars * span / 70.0)
    sizes = car_sizes(rng, n)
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
                    size=car_sizes(rng, 1)[0],
                )
            )
    # Cyclists at the lane edges, both directions.
    for _ in range(rng.poisson(density * cfg.cyclists * span / 120.0)):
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
