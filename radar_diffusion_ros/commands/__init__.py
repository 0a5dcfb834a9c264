"""CLI commands, one module each (see :mod:`radar_diffusion_ros.cli`)."""
