"""Static objects of a procedural scene, placed along both sides of the road.

Sidewalk slabs with curbs, buildings, fences, trees, poles and parked cars, plus the
backdrop of buildings behind the street; anything a bend pushed into the driving lanes
is dropped.
"""

from __future__ import annotations

import math

import numpy as np

from radar_diffusion_ros.lab.simulator import labels as L
from radar_diffusion_ros.lab.simulator.ground import Ground
from radar_diffusion_ros.lab.simulator.placement import (
    car_parts,
    car_sizes,
    parts_on_ground,
    upright_axes,
)
from radar_diffusion_ros.lab.simulator.primitives import (
    Boxes,
    Cylinders,
    Primitives,
    Spheroids,
)
from radar_diffusion_ros.lab.simulator.road import (
    LANE_HALF_WIDTH,
    Road,
    centreline_tree,
    footprint_distance,
    road_pieces,
)
from radar_diffusion_ros.lab.simulator.scene_config import SceneConfig

__all__ = ["static_objects"]


def static_objects(
    rng: np.random.Generator, road: Road, ground: Ground, cfg: SceneConfig
) -> Primitives:
    """The street's static objects. ``cfg.open_sides`` is the share of straight pieces whose
    side has no buildings (:func:`_open_side`), ``cfg.parked_bicycles`` the share with rows of
    parked bicycles along the building line, ``cfg.cars`` scales the parked cars. At their
    defaults no extra random number is drawn, so a seed's scenes are those of the simulator
    before the options existed."""
    density = cfg.density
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
            boxes.append(parts_on_ground(ground, x, y, h, off, half, label, np.zeros((n, 3))))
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
        for a, b, k in road_pieces(road):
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
        for a, b, k in road_pieces(road):
            if k != 0:
                # Curves: trees and fences only (a long box would cut the bend).
                _trees(rng, road, ground, a, b, sign * (half_w + 1.0), density, cyls, sphs)
                if rng.random() < 0.5:
                    _fence(rng, road, a, b, sign * (front + 0.3), add_box)
                continue
            if cfg.open_sides > 0 and rng.random() < cfg.open_sides:
                _open_side(
                    rng, road, ground, a, b, sign, half_w, front, density, add_box, cyls, sphs
                )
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
            if cfg.parked_bicycles > 0 and rng.random() < cfg.parked_bicycles:
                # Along the building line, or at the curb where bicycles are chained to poles.
                edge = front - 0.9 if rng.random() < 0.6 else half_w + 0.9
                _bicycle_rows(rng, road, a, b, sign, edge, (-0.3, 0.3), density, add_box)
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
            lat = sign * (LANE_HALF_WIDTH + 1.1)
            _parked_cars(rng, road, ground, lat, density, cfg.cars, boxes)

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
    d = footprint_distance(boxes, centreline_tree(road))
    return boxes.take(np.nonzero(d >= 12.0)[0])


def _open_side(
    rng, road: Road, ground: Ground, a, b, sign, half_w, front, density, add_box, cyls, sphs
) -> None:
    """A side with no facade: a square, a park or a canal quay, as in much of Delft.

    What stands there is low and scattered: rows of parked bicycles, bollards on the curb,
    hedges, a quay railing and trees set back from the road. A radar sees a few aligned
    returns there that are not a wall, which a street canyon alone never shows a model.
    """
    length = b - a
    if rng.random() < 0.4:  # bollards along the curb
        s = np.arange(a + rng.uniform(0, 2), b, rng.uniform(1.5, 4.0))
        if len(s):
            x, y, _ = road.point(s, np.full(len(s), sign * (half_w + 0.35)))
            gz = ground.height(x, y)
            cyls.append(
                Cylinders(
                    np.column_stack([x, y]),
                    np.column_stack([gz - 0.1, gz + rng.uniform(0.7, 1.1, len(s))]),
                    rng.uniform(0.08, 0.12, len(s)),
                    np.full(len(s), L.POLE),
                    np.zeros((len(s), 3)),
                )
            )
    _bicycle_rows(rng, road, a, b, sign, front, (-1.5, 3.0), density, add_box)
    if rng.random() < 0.3:  # a hedge or planter row
        s0 = rng.uniform(a, max(a, b - 6.0))
        s1 = min(b, s0 + rng.uniform(5.0, 25.0))
        n = max(1, math.ceil((s1 - s0) / 4.0))
        edges = np.linspace(s0, s1, n + 1)
        mid = 0.5 * (edges[:-1] + edges[1:])
        x, y, h = road.point(mid, np.full(n, sign * (front + rng.uniform(0.5, 4.0))))
        add_box(
            x,
            y,
            h,
            0.0,
            rng.uniform(0.5, 1.3),
            np.diff(edges),
            rng.uniform(0.6, 1.2),
            L.FOLIAGE,
            False,
        )
    if rng.random() < 0.3:  # a low railing at a quay or park edge
        n = max(1, math.ceil(length / 4.0))
        edges = np.linspace(a, b, n + 1)
        mid = 0.5 * (edges[:-1] + edges[1:])
        x, y, h = road.point(mid, np.full(n, sign * (front + rng.uniform(3.0, 8.0))))
        add_box(x, y, h, -0.2, rng.uniform(0.8, 1.1), np.diff(edges) + 0.05, 0.05, L.FENCE, False)
    if rng.random() < 0.6:  # trees standing back from the road
        _trees(
            rng, road, ground, a, b, sign * (front + rng.uniform(2.0, 10.0)), density, cyls, sphs
        )


def _bicycle_rows(rng, road: Road, a, b, sign, line, offsets, density, add_box) -> None:
    """Rows of parked bicycles side by side, across the pavement, each ``offsets`` (m, a
    range) away from the lateral ``line`` on side ``sign``: a bicycle is a strong, compact
    radar target about 0.6 m wide."""
    for _ in range(rng.poisson(0.08 * (b - a) * min(density, 2.0))):
        s0 = rng.uniform(a, b)
        row = rng.uniform(2.0, 12.0)
        spacing = rng.uniform(0.55, 0.8)
        s = s0 + spacing * np.arange(max(int(row / spacing), 1))
        s = s[s < b]
        if len(s) == 0:
            continue
        lat = sign * (line + rng.uniform(*offsets))
        x, y, h = road.point(s, np.full(len(s), lat))
        h = h + np.pi / 2 + rng.normal(0.0, np.radians(8.0), len(s))
        add_box(x, y, h, 0.0, rng.uniform(0.95, 1.1), 1.7, rng.uniform(0.1, 0.2), L.CYCLIST, False)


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


def _parked_cars(
    rng, road: Road, ground: Ground, lat: float, density: float, share: float, boxes
) -> None:
    slots, s = [], rng.uniform(0, 5)
    sizes = car_sizes(rng, int(road.length / 4) + 2)
    i = 0
    while s < road.length and i < len(sizes):
        length = sizes[i, 0]
        if rng.random() < min(0.7 * density, 0.95) * share:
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
    off, half = car_parts(sz[:, 0], sz[:, 1], sz[:, 2], sz[:, 3] > 0.5)
    boxes.append(parts_on_ground(ground, x, y, h, off, half, L.CAR, np.zeros((len(s_c), 3))))


def _clear_of_lanes(prims: Primitives, road: Road) -> Primitives:
    """Drop static objects that a bend pushed into the driving lanes (never into the ego's way)."""
    tree = centreline_tree(road)
    clearance = LANE_HALF_WIDTH + 0.3

    b = prims.boxes
    if len(b):
        d = footprint_distance(b, tree)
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
