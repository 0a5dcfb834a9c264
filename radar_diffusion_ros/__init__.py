"""radar_diffusion_ros: mmWave radar point-cloud super-resolution with a mean-reverting SDE."""

from __future__ import annotations

__version__ = "0.1.0"
