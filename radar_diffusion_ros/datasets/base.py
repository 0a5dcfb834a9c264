"""The one dataset protocol: indexed frames of paired radar and LiDAR with poses."""

from __future__ import annotations

import operator
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One frame. Clouds are in their sensor frames; poses are world poses of the radar.

    - ``radar``: (N, 7) float32 x, y, z, RCS, v_r, v_r_compensated, time (radar frame).
    - ``lidar``: (M, 4) float32 x, y, z, reflectance (LiDAR frame), or None.
    - ``T_radar_lidar``: 4x4, maps LiDAR points into the radar frame.
    - ``pose``: 4x4 T_odom_radar, or None when the pose file is missing or broken.
    - ``sequence``: segment id; frames of different segments are never aggregated.
    - ``radar_height``: the radar's height above the ground (m) from the dataset's calibration
      or documented mount, or None when the dataset does not know it; ground-referenced BEVs
      use it (``BEVConfig.in_radar_frame``).
    """

    frame_id: str
    radar: np.ndarray
    lidar: np.ndarray | None
    T_radar_lidar: np.ndarray
    pose: np.ndarray | None
    sequence: int
    radar_height: float | None = None


class Dataset(Protocol):
    """What every loader provides (VoD on disk; the simulator writes the same layout)."""

    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> Frame: ...

    def __iter__(self) -> Iterator[Frame]: ...

    def radar(self, index: int) -> np.ndarray:
        """Radar cloud of frame ``index`` alone (cheap: no LiDAR read)."""
        ...

    def pose(self, index: int) -> np.ndarray | None:
        """T_odom_radar of frame ``index`` alone, or None."""
        ...

    def sequence(self, index: int) -> int:
        """Segment id of frame ``index`` (frames of different segments are never aggregated)."""
        ...

    def history(self, index: int, num_frames: int) -> list[int]:
        """Indices of up to ``num_frames`` frames ending at ``index`` (oldest first), all of
        the same sequence and with valid poses; always includes ``index`` itself."""
        ...


def check_index(index: int, n: int, what: str = "dataset") -> int:
    """``index`` in ``0..n-1`` (negative counts from the end), else IndexError."""
    index = operator.index(index)
    if not -n <= index < n:
        raise IndexError(f"frame index {index} out of range ({what} of {n})")
    return index % n


class IndexedFrames:
    """What the on-disk readers share: frame ids, bounds checks, iteration, and a
    :class:`Frame` assembled from their per-part accessors (``radar``, ``lidar``,
    ``T_radar_lidar``, ``pose``, ``sequence``, ``radar_height``)."""

    root: Path
    with_lidar: bool
    id_digits: int = 5  # frame ids are zero-padded numbers
    _ids: list[str]
    _index_of: dict[str, int]

    def __len__(self) -> int:
        return len(self._ids)

    def _check(self, index: int) -> int:
        return check_index(index, len(self._ids))

    def __getitem__(self, index: int) -> Frame:
        index = self._check(index)
        return Frame(
            frame_id=self._ids[index],
            radar=self.radar(index),  # type: ignore[attr-defined]
            lidar=self.lidar(index) if self.with_lidar else None,  # type: ignore[attr-defined]
            T_radar_lidar=self.T_radar_lidar(index),  # type: ignore[attr-defined]
            pose=self.pose(index),  # type: ignore[attr-defined]
            sequence=self.sequence(index),  # type: ignore[attr-defined]
            radar_height=self.radar_height(index),  # type: ignore[attr-defined]
        )

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self[i]

    @property
    def frame_ids(self) -> list[str]:
        return list(self._ids)

    def index_of(self, frame_id: str | int) -> int:
        """Index of a frame id (the zero-padded string, or its number)."""
        from radar_diffusion_ros.errors import DatasetError

        key = f"{frame_id:0{self.id_digits}d}" if isinstance(frame_id, int) else str(frame_id)
        if key not in self._index_of:
            raise DatasetError(f"frame {key} not in dataset {self.root}")
        return self._index_of[key]
