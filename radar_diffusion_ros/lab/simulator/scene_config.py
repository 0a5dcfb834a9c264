"""The procedural scene's settings (apart from the scene, so its parts can read them)."""

from __future__ import annotations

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
    margin: float = 130.0  # road built beyond the ego path at both ends, m
    frame_period: float = 0.1  # LiDAR is the lead sensor at 10 Hz

    def __post_init__(self) -> None:
        if not 0.0 <= self.open_sides <= 1.0:
            raise ConfigError(f"SceneConfig.open_sides must be in [0, 1], got {self.open_sides}")
