"""Analytic scene primitives (oriented boxes, vertical cylinders, vertical spheroids).

Each kind is a struct of arrays so that ray casting and culling stay vectorised. Every
primitive carries a class id and a world velocity (what the radar's Doppler sees).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

__all__ = ["Boxes", "Cylinders", "Primitives", "Spheroids"]


class _Set:
    """Shared struct-of-arrays helpers (take, concatenation, length)."""

    label: np.ndarray

    def __len__(self) -> int:
        return len(self.label)

    def take(self, index: np.ndarray) -> _Set:
        return type(self)(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @classmethod
    def concat(cls, parts: list) -> _Set:
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        return cls(
            **{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)}
        )


@dataclass
class Boxes(_Set):
    """Oriented boxes: ``axes[:, :, k]`` is the world direction of local axis k."""

    center: np.ndarray  # (B, 3)
    axes: np.ndarray  # (B, 3, 3), columns are the local x, y, z axes
    half: np.ndarray  # (B, 3) half extents along the local axes
    label: np.ndarray  # (B,) class id
    vel: np.ndarray  # (B, 3) world velocity

    @classmethod
    def empty(cls) -> Boxes:
        return cls(
            np.zeros((0, 3)),
            np.zeros((0, 3, 3)),
            np.zeros((0, 3)),
            np.zeros(0, int),
            np.zeros((0, 3)),
        )

    def bounding_radius(self) -> np.ndarray:
        return np.linalg.norm(self.half, axis=1)


@dataclass
class Cylinders(_Set):
    """Vertical cylinders with a flat top and bottom."""

    xy: np.ndarray  # (C, 2) axis position
    z: np.ndarray  # (C, 2) bottom and top heights
    radius: np.ndarray  # (C,)
    label: np.ndarray
    vel: np.ndarray

    @classmethod
    def empty(cls) -> Cylinders:
        return cls(
            np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros(0, int), np.zeros((0, 3))
        )

    @property
    def center(self) -> np.ndarray:
        return np.column_stack([self.xy, self.z.mean(axis=1)])

    def bounding_radius(self) -> np.ndarray:
        return np.hypot(self.radius, 0.5 * (self.z[:, 1] - self.z[:, 0]))


@dataclass
class Spheroids(_Set):
    """Ellipsoids of revolution about the vertical: horizontal radius a, vertical radius b."""

    center: np.ndarray  # (E, 3)
    radii: np.ndarray  # (E, 2) horizontal, vertical
    label: np.ndarray
    vel: np.ndarray

    @classmethod
    def empty(cls) -> Spheroids:
        return cls(np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0, int), np.zeros((0, 3)))

    def bounding_radius(self) -> np.ndarray:
        return self.radii.max(axis=1)


@dataclass
class Primitives:
    """All primitives of one instant, in the scene (world) frame."""

    boxes: Boxes
    cylinders: Cylinders
    spheroids: Spheroids

    @classmethod
    def concat(cls, parts: list[Primitives]) -> Primitives:
        return cls(
            Boxes.concat([p.boxes for p in parts]),
            Cylinders.concat([p.cylinders for p in parts]),
            Spheroids.concat([p.spheroids for p in parts]),
        )

    def near(self, origin: np.ndarray, max_range: float) -> Primitives:
        """Only the primitives whose bounding sphere comes within ``max_range`` of ``origin``."""

        def keep(s: _Set) -> _Set:
            d = np.linalg.norm(s.center - origin, axis=1) - s.bounding_radius()
            return s.take(np.nonzero(d < max_range)[0])

        return Primitives(keep(self.boxes), keep(self.cylinders), keep(self.spheroids))

    @property
    def count(self) -> int:
        return len(self.boxes) + len(self.cylinders) + len(self.spheroids)

    def labels(self) -> np.ndarray:
        """Class id of every primitive in global order (boxes, cylinders, spheroids)."""
        return np.concatenate([self.boxes.label, self.cylinders.label, self.spheroids.label])

    def velocities(self) -> np.ndarray:
        """World velocity of every primitive in global order."""
        return np.concatenate([self.boxes.vel, self.cylinders.vel, self.spheroids.vel])
