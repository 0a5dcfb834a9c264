"""Road of a procedural scene: a centreline of straight pieces and circular arcs.

The centreline carries lanes, parking strips and raised sidewalks with curbs; the
constants below fix the lane layout that every object placement keys off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from radar_diffusion_ros.lab.simulator.primitives import Boxes

__all__ = [
    "LANE_HALF_WIDTH",
    "LANE_OFFSET",
    "PARKING_WIDTH",
    "Road",
    "centreline_tree",
    "footprint_distance",
    "make_road",
    "road_pieces",
]

LANE_OFFSET = 1.75  # lane centre from the road centreline (ego drives at -LANE_OFFSET)
LANE_HALF_WIDTH = 3.5  # centreline to the edge of the driving lanes
PARKING_WIDTH = 2.2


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


def make_road(rng: np.random.Generator, length: float) -> Road:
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


def road_pieces(road: Road) -> list[tuple[float, float, float]]:
    ends = np.append(road.start[1:], road.length)
    return [
        (float(a), float(b), float(k)) for a, b, k in zip(road.start, ends, road.kappa, strict=True)
    ]


def centreline_tree(road: Road) -> cKDTree:
    s = np.arange(-20.0, road.length + 20.0, 0.5)
    x, y, _ = road.frame(s)
    return cKDTree(np.column_stack([x, y]))


def footprint_distance(b: Boxes, tree: cKDTree) -> np.ndarray:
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
