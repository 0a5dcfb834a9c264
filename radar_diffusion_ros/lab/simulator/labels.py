"""Class ids of simulated LiDAR points and kinds of simulated radar points (the known truth)."""

from __future__ import annotations

CLASS_NAMES: tuple[str, ...] = (
    "none",
    "ground",
    "sidewalk",
    "curb",
    "building",
    "car",
    "pedestrian",
    "cyclist",
    "pole",
    "trunk",
    "foliage",
    "fence",
)
(
    NONE,
    GROUND,
    SIDEWALK,
    CURB,
    BUILDING,
    CAR,
    PEDESTRIAN,
    CYCLIST,
    POLE,
    TRUNK,
    FOLIAGE,
    FENCE,
) = range(len(CLASS_NAMES))

#: Walkable/drivable surfaces: what ground removal should remove.
GROUND_CLASSES: tuple[int, ...] = (GROUND, SIDEWALK)
#: Curb faces are 10-15 cm steps: neither clearly ground nor an obstacle, so metrics skip them.
AMBIGUOUS_CLASSES: tuple[int, ...] = (CURB,)
#: Everything standing on the ground.
OBJECT_CLASSES: tuple[int, ...] = (BUILDING, CAR, PEDESTRIAN, CYCLIST, POLE, TRUNK, FOLIAGE, FENCE)
#: Classes that move in some scenes (their radar returns carry object Doppler).
DYNAMIC_CLASSES: tuple[int, ...] = (CAR, PEDESTRIAN, CYCLIST)

RADAR_KIND_NAMES: tuple[str, ...] = ("direct", "ghost_wall", "ghost_ground", "clutter", "through")
#: A real scatterer seen on the direct line of sight.
DIRECT = 0
#: Multipath image of a scatterer mirrored across a building facade.
GHOST_WALL = 1
#: Multipath image of a scatterer mirrored across the ground (appears below the road).
GHOST_GROUND = 2
#: Noise detection with no scatterer behind it.
CLUTTER = 3
#: A real scatterer hidden behind a first object (under-car propagation, through foliage).
THROUGH = 4
#: Radar points that do not correspond to a real surface at their position.
SPURIOUS_KINDS: tuple[int, ...] = (GHOST_WALL, GHOST_GROUND, CLUTTER)
