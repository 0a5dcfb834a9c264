"""Dataset loaders behind one small protocol (see :mod:`radar_diffusion_ros.datasets.base`)."""
