"""The procedural scene's settings (apart from the scene, so its parts can read them)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from radar_diffusion_ros.errors import ConfigError

__all__ = ["SceneConfig"]


@dataclass(frozen=True)
class SceneConfig:
    """Knobs of the procedural scene. ``terrain='random'`` draws flat or hilly per clip."""

    terrain: Literal["random", "flat", "hilly"] = "random"
    hill_grade: float = 0.06  # largest gradient of hilly terrain
    speed_range: tuple[float, float] = (5.0, 12.0)  # ego speed, m/s
    density: float = 1.0  # multiplies the number of objects
    # Share of straight road pieces whose side has no buildings (squares, parks, canal quays:
    # bicycles, bollards, hedges, trees); 0 gives the street canyons of the older simulator.
    open_sides: float = 0.0
    # Share of straight sidewalk pieces with rows of parked bicycles (0: none, as before).
    parked_bicycles: float = 0.0
    cars: float = 1.0  # multiplies the parked and oncoming cars
    cyclists: float = 1.0  # multiplies the cyclists riding at the lane edges
    margin: float = 130.0  # road built beyond the ego path at both ends, m
    frame_period: float = 0.1  # LiDAR is the lead sensor at 10 Hz

    def __post_init__(self) -> None:
        for name in ("open_sides", "parked_bicycles", "density", "cars", "cyclists"):
            value = getattr(self, name)
            share = name in ("open_sides", "parked_bicycles")
            if not (math.isfinite(value) and 0.0 <= value <= (1.0 if share else math.inf)):
                bound = "in [0, 1]" if share else "finite and >= 0"
                raise ConfigError(f"SceneConfig.{name} must be {bound}, got {value}")
