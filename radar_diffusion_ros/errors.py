"""Exceptions of radar_diffusion_ros: one base class, one subclass per failure domain."""

from __future__ import annotations


class RadarDiffusionError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(RadarDiffusionError, ValueError):
    """A configuration is invalid: unknown key, wrong type, or inconsistent values."""


class DatasetError(RadarDiffusionError):
    """A dataset file is missing, truncated or malformed; the message names the file."""


class ModelError(RadarDiffusionError):
    """A model file is missing, corrupt, of the wrong kind, or does not match the caller."""


class InputError(RadarDiffusionError, ValueError):
    """Runtime input (a point cloud, a pose) cannot be used; the message says why."""


class MetricUnavailable(RadarDiffusionError):
    """A metric cannot be computed here (missing optional package or weights); says which."""
