"""The one dataset protocol: indexed frames of paired radar and LiDAR with poses."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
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
    """

    frame_id: str
    radar: np.ndarray
    lidar: np.ndarray | None
    T_radar_lidar: np.ndarray
    pose: np.ndarray | None
    sequence: int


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
        """Segment id of frame ``index`` alone (``Frame.sequence``, no cloud read)."""
        ...

    def history(self, index: int, num_frames: int) -> list[int]:
        """Indices of up to ``num_frames`` frames ending at ``index`` (oldest first), all of
        the same sequence and with valid poses; always includes ``index`` itself."""
        ...
