"""View-of-Delft (VoD) reader: radar + LiDAR frames, KITTI calib and JSON-lines poses.

Layout (the simulator writes the same)::

    root/radar/training/{velodyne,calib,pose}/NNNNN.{bin,txt,json}
    root/lidar/training/{velodyne,calib,pose}/NNNNN.{bin,txt,json}
    root/radar_3frames/training/velodyne/...   (optional; calib/pose fall back to radar/)
    root/{lidar,radar}/ImageSets/<split>.txt   (optional frame lists)

Sequences: VoD concatenates clips with consecutive frame numbers, so a new sequence starts at
a frame-number gap, at a pose jump (translation or rotation between consecutive camera poses
above the limits) and, by default, around every frame without a valid pose: such a frame is a
sequence of its own and the next frame starts a new one, because a missing pose cannot prove
that its neighbours belong to the same clip. With ``break_on_missing_pose=False`` the frames
around a pose-less frame stay together when the pose change across the hole is within the
limits scaled by the number of frame steps (the pose-less frame still never enters a history).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from radar_diffusion_ros.core.geometry import invert
from radar_diffusion_ros.datasets.base import IndexedFrames
from radar_diffusion_ros.datasets.vod_files import (
    LIDAR_COLUMNS,
    POSE_KEYS,
    RADAR_COLUMNS,
    VOD_RADAR_HEIGHT,
    load_lidar_bin,
    load_radar_bin,
    parse_pose,
    read_calib,
    read_extrinsic,
    read_pose,
    read_text,
    rotation_angle_deg,
)
from radar_diffusion_ros.errors import DatasetError

__all__ = [
    "LIDAR_COLUMNS",
    "RADAR_COLUMNS",
    "VOD_RADAR_HEIGHT",
    "VoDDataset",
    "load_lidar_bin",
    "load_radar_bin",
    "read_calib",
    "read_extrinsic",
    "read_pose",
]

logger = logging.getLogger("radar_diffusion_ros.vod")

# --- dataset -----------------------------------------------------------------------------------


class VoDDataset(IndexedFrames):
    """Indexed VoD frames (radar, LiDAR, T_radar_lidar, T_odom_radar, sequence id).

    Nothing is loaded up front but the file listing: point clouds are read per frame,
    poses (tiny) on the first call that needs sequences or poses.

    - ``radar_folder``: ``radar``, ``radar_3frames`` or ``radar_5frames`` (same layout; calib
      and pose files missing there are taken from ``radar/``).
    - ``split``: name of an ImageSets list (``lidar/ImageSets/<split>.txt``, else
      ``radar/ImageSets/<split>.txt``) or a path to such a file; missing -> DatasetError.
    - ``with_lidar``: keep only frames with a LiDAR scan, and load it; else ``lidar`` is None.
    - ``max_pose_jump_m`` / ``max_pose_jump_deg``: pose change between consecutive frames
      above which a new sequence starts (VoD is 10 Hz: ~3 m is over 100 km/h).
    - ``pose_key``: ``odomToCamera`` (default), ``mapToCamera`` or ``UTMToCamera``.
    - ``frames``: ``(start, stop)`` frame numbers to keep, stop exclusive.
    - ``radar_height``: the radar's height above the ground (m) for every frame, instead of
      the calib's ``radar_height`` key or ``VOD_RADAR_HEIGHT``.
    """

    def __init__(
        self,
        root: str | Path,
        split: str | Path | None = None,
        radar_folder: str = "radar",
        with_lidar: bool = True,
        max_pose_jump_m: float = 3.0,
        max_pose_jump_deg: float = 20.0,
        break_on_missing_pose: bool = True,
        pose_key: str = "odomToCamera",
        subset: str = "training",
        frames: tuple[int, int] | None = None,
        radar_height: float | None = None,
    ) -> None:
        self.root = Path(root)
        self.radar_height_override = radar_height
        self.radar_folder = radar_folder
        self.with_lidar = with_lidar
        self.max_pose_jump_m = float(max_pose_jump_m)
        self.max_pose_jump_deg = float(max_pose_jump_deg)
        self.break_on_missing_pose = break_on_missing_pose
        if pose_key not in POSE_KEYS:
            raise DatasetError(f"unknown pose key {pose_key!r}; expected one of {POSE_KEYS}")
        self.pose_key = pose_key
        if self.max_pose_jump_m <= 0 or self.max_pose_jump_deg <= 0:
            raise DatasetError("max_pose_jump_m and max_pose_jump_deg must be positive")

        self._radar_dir = self.root / radar_folder / subset
        self._base_radar_dir = self.root / "radar" / subset
        self._lidar_dir = self.root / "lidar" / subset
        ids = self._list_bins(self._radar_dir / "velodyne")
        if with_lidar:
            lidar_ids = set(self._list_bins(self._lidar_dir / "velodyne"))
            ids = [i for i in ids if i in lidar_ids]
        if split is not None:
            wanted = self._read_split(split)
            ids = [i for i in ids if i in wanted]
        if frames is not None:
            ids = [i for i in ids if frames[0] <= int(i) < frames[1]]
        if not ids:
            raise DatasetError(
                f"{self.root}: no frames (radar folder {radar_folder!r}"
                f"{', with LiDAR' if with_lidar else ''}{f', split {split!r}' if split else ''}"
                f"{f', frames {frames[0]}:{frames[1]}' if frames else ''})"
            )
        self._ids: list[str] = ids
        self._numbers = np.array([int(i) for i in ids], dtype=np.int64)
        self._index_of = {fid: k for k, fid in enumerate(ids)}
        self._cam_poses: list[np.ndarray | None] | None = None
        self._sequences: np.ndarray | None = None
        self._T_cam_radar: dict[int, np.ndarray] = {}

    # -- listing -------------------------------------------------------------------------------

    @staticmethod
    def _list_bins(folder: Path) -> list[str]:
        if not folder.is_dir():
            raise DatasetError(f"{folder}: point folder missing")
        stems = [p.stem for p in folder.glob("*.bin") if p.stem.isdigit()]
        return sorted(stems, key=int)

    def _read_split(self, split: str | Path) -> set[str]:
        path = Path(split)
        if not path.is_file():
            candidates = [self.root / d / "ImageSets" / f"{split}.txt" for d in ("lidar", "radar")]
            found = [c for c in candidates if c.is_file()]
            if not found:
                raise DatasetError(
                    f"split {str(split)!r}: no split file ({' or '.join(map(str, candidates))})"
                )
            path = found[0]
        wanted = {line.strip() for line in read_text(path, "split").splitlines() if line.strip()}
        # normalise "549" and "00549" alike to the 5-digit VoD ids
        return {w.zfill(5) if w.isdigit() else w for w in wanted}

    def _path(self, index: int, kind: str, ext: str, lidar: bool = False) -> Path:
        fid = self._ids[index]
        if lidar:
            return self._lidar_dir / kind / f"{fid}.{ext}"
        p = self._radar_dir / kind / f"{fid}.{ext}"
        if kind != "velodyne" and not p.exists():
            p = self._base_radar_dir / kind / f"{fid}.{ext}"
        return p

    # -- protocol ------------------------------------------------------------------------------

    # -- per-frame parts (cheap accessors; history frames need no LiDAR) ---------------------

    def radar(self, index: int) -> np.ndarray:
        """(N, 7) float32 radar points of frame ``index``."""
        return load_radar_bin(self._path(self._check(index), "velodyne", "bin"))

    def lidar(self, index: int) -> np.ndarray:
        """(M, 4) float32 LiDAR points of frame ``index`` (read even when with_lidar=False)."""
        return load_lidar_bin(self._path(self._check(index), "velodyne", "bin", lidar=True))

    def T_cam_radar(self, index: int) -> np.ndarray:
        index = self._check(index)
        if index not in self._T_cam_radar:
            self._T_cam_radar[index] = read_extrinsic(self._path(index, "calib", "txt"))
        return self._T_cam_radar[index].copy()

    def T_radar_lidar(self, index: int) -> np.ndarray:
        """4x4 mapping LiDAR points into the radar frame: inv(T_cam_radar) @ T_cam_lidar.

        Without a LiDAR calib file (only allowed when with_lidar=False) it is the identity.
        """
        index = self._check(index)
        lidar_calib = self._path(index, "calib", "txt", lidar=True)
        if not self.with_lidar and not lidar_calib.exists():
            return np.eye(4)
        return invert(self.T_cam_radar(index)) @ read_extrinsic(lidar_calib)

    def radar_height(self, index: int) -> float:
        """Radar height above the ground (m): the radar calib's ``radar_height`` key when it
        has one (the simulator writes it), else View-of-Delft's mount, ``VOD_RADAR_HEIGHT``."""
        if self.radar_height_override is not None:
            return float(self.radar_height_override)
        calib = read_calib(self._path(self._check(index), "calib", "txt"))
        value = calib.get("radar_height")
        if value is None or value.size == 0:
            return VOD_RADAR_HEIGHT
        if value.size != 1 or value[0] < 0:
            path = self._path(index, "calib", "txt")
            raise DatasetError(f"{path}: radar_height must be one number >= 0, got {value}")
        return float(value[0])

    def camera_pose(self, index: int) -> np.ndarray | None:
        """T_odom_cam (``pose_key``) of frame ``index``, or None."""
        T = self._load_poses()[self._check(index)]
        return None if T is None else T.copy()

    def pose(self, index: int) -> np.ndarray | None:
        """T_odom_radar = T_odom_cam @ T_cam_radar of frame ``index``, or None."""
        T = self._load_poses()[self._check(index)]
        return None if T is None else T @ self.T_cam_radar(index)

    def sequence(self, index: int) -> int:
        return int(self.sequences[self._check(index)])

    # -- poses and sequences -------------------------------------------------------------------

    def _load_poses(self) -> list[np.ndarray | None]:
        """Camera poses of all frames, read once; one warning per unusable pose file."""
        if self._cam_poses is None:
            poses: list[np.ndarray | None] = []
            for i in range(len(self._ids)):
                T = None
                problems = []
                for path in (self._path(i, "pose", "json"), self._path(i, "pose", "json", True)):
                    T, reason = parse_pose(path, self.pose_key)
                    if T is not None:
                        break
                    if reason != "missing":
                        logger.warning("%s: pose %s", path, reason)
                    problems.append(f"{path}: {reason}")
                if T is None and all(p.endswith(": missing") for p in problems):
                    logger.warning("frame %s: no pose file (%s)", self._ids[i], "; ".join(problems))
                poses.append(T)
            self._cam_poses = poses
        return self._cam_poses

    @property
    def sequences(self) -> np.ndarray:
        """(N,) int sequence id per frame, 0.. in frame order (see the module docstring)."""
        if self._sequences is None:
            self._sequences = self._compute_sequences()
        return self._sequences

    def _pose_jump(self, T0: np.ndarray, T1: np.ndarray, steps: int) -> bool:
        dt = float(np.linalg.norm(T1[:3, 3] - T0[:3, 3]))
        dr = rotation_angle_deg(T0[:3, :3].T @ T1[:3, :3])
        return dt > self.max_pose_jump_m * steps or dr > self.max_pose_jump_deg * steps

    def _compute_sequences(self) -> np.ndarray:
        poses = self._load_poses()
        seq = np.zeros(len(poses), dtype=np.int64)
        current = 0
        last_valid = 0 if poses and poses[0] is not None else None  # in the current sequence
        for i in range(1, len(poses)):
            new = bool(self._numbers[i] - self._numbers[i - 1] != 1)
            if not new and self.break_on_missing_pose:
                new = (
                    poses[i] is None
                    or poses[i - 1] is None
                    or self._pose_jump(poses[i - 1], poses[i], 1)
                )
            elif not new and poses[i] is not None and last_valid is not None:
                steps = int(self._numbers[i] - self._numbers[last_valid])
                new = self._pose_jump(poses[last_valid], poses[i], steps)
            if new:
                current += 1
                last_valid = None
            seq[i] = current
            if poses[i] is not None:
                last_valid = i
        return seq

    def history(self, index: int, num_frames: int) -> list[int]:
        """Up to ``num_frames`` indices ending at ``index`` (oldest first): same sequence,
        valid poses; always includes ``index`` itself (even when its own pose is missing)."""
        index = self._check(index)
        if num_frames < 1:
            raise DatasetError(f"history: num_frames must be >= 1, got {num_frames}")
        seqs = self.sequences
        poses = self._load_poses()
        out = [index]
        j = index - 1
        while j >= 0 and len(out) < num_frames and seqs[j] == seqs[index]:
            if poses[j] is not None:
                out.append(j)
            j -= 1
        return out[::-1]

    def __repr__(self) -> str:
        return (
            f"VoDDataset({str(self.root)!r}, frames={len(self)}, radar_folder="
            f"{self.radar_folder!r}, with_lidar={self.with_lidar})"
        )
