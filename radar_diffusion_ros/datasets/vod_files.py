"""View-of-Delft file readers: point .bin files, KITTI calib text and JSON-lines poses.

Shared by the dataset reader (``datasets.vod``) and the VoD-to-rosbag2 converter; every
malformed file raises one DatasetError that names it.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np

from radar_diffusion_ros.core.geometry import is_valid_pose
from radar_diffusion_ros.errors import DatasetError

logger = logging.getLogger("radar_diffusion_ros.vod")

__all__ = [
    "LIDAR_COLUMNS",
    "POSE_KEYS",
    "RADAR_COLUMNS",
    "VOD_RADAR_HEIGHT",
    "load_lidar_bin",
    "load_radar_bin",
    "parse_pose",
    "read_calib",
    "read_extrinsic",
    "read_pose",
    "read_text",
    "rotation_angle_deg",
]


RADAR_COLUMNS = 7  # x, y, z, RCS, v_r, v_r_compensated, time
LIDAR_COLUMNS = 4  # x, y, z, reflectance
# View-of-Delft's radar sits ~0.47 m above the ground (its LiDAR is 1.18 m above the radar and
# sees the ground at z ~ -1.65 m).
VOD_RADAR_HEIGHT = 0.47
POSE_KEYS = ("odomToCamera", "mapToCamera", "UTMToCamera")
# KITTI calib keys with a fixed count of numbers; an empty value (as VoD's Tr_imu_to_velo) is
# allowed for all of them except the extrinsic actually read (see read_extrinsic).
_CALIB_SIZES = {"P0": 12, "P1": 12, "P2": 12, "P3": 12, "R0_rect": 9}


# --- small readers (reused by the VoD-to-rosbag2 converter) --------------------------------


def _load_bin(path: str | Path, columns: int) -> np.ndarray:
    path = Path(path)
    row = 4 * columns
    try:
        size = path.stat().st_size
        if size % row:
            raise DatasetError(
                f"{path}: truncated point file: {size} bytes is not a multiple of "
                f"{row} ({columns} float32 per point)"
            )
        data = np.fromfile(path, dtype="<f4")
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read point file: {exc.strerror or exc}") from exc
    if data.size * 4 != size:  # file changed under us
        raise DatasetError(f"{path}: short read ({data.size * 4} of {size} bytes)")
    return data.astype(np.float32, copy=False).reshape(-1, columns)


def load_radar_bin(path: str | Path) -> np.ndarray:
    """(N, 7) float32 radar points: x, y, z, RCS, v_r, v_r_compensated, time."""
    return _load_bin(path, RADAR_COLUMNS)


def load_lidar_bin(path: str | Path) -> np.ndarray:
    """(N, 4) float32 LiDAR points: x, y, z, reflectance."""
    return _load_bin(path, LIDAR_COLUMNS)


def read_text(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read {what} file: {exc}") from exc


def read_calib(path: str | Path) -> dict[str, np.ndarray]:
    """KITTI calib text as ``{key: float64 vector}``; empty values give empty vectors.

    Raises DatasetError naming the file on a line without ``key:``, a non-number, or a
    known key (P0..P3, R0_rect, Tr_*) with the wrong count of numbers.
    """
    path = Path(path)
    out: dict[str, np.ndarray] = {}
    for lineno, line in enumerate(read_text(path, "calib").splitlines(), 1):
        if not line.strip():
            continue
        key, sep, rest = line.partition(":")
        key = key.strip()
        if not sep or not key:
            raise DatasetError(f"{path}:{lineno}: malformed calib line (expected 'KEY: numbers')")
        try:
            values = np.array([float(v) for v in rest.split()], dtype=np.float64)
        except ValueError as exc:
            raise DatasetError(f"{path}:{lineno}: non-numeric value in calib key {key}") from exc
        expected = _CALIB_SIZES.get(key, 12 if key.startswith("Tr_") else None)
        if values.size and expected is not None and values.size != expected:
            raise DatasetError(
                f"{path}:{lineno}: calib key {key} has {values.size} numbers, expected {expected}"
            )
        if not np.all(np.isfinite(values)):
            raise DatasetError(f"{path}:{lineno}: non-finite value in calib key {key}")
        out[key] = values
    return out


def read_extrinsic(path: str | Path, key: str = "Tr_velo_to_cam") -> np.ndarray:
    """4x4 sensor-to-camera transform T_cam_sensor from a KITTI calib file.

    In VoD, ``Tr_velo_to_cam`` of ``radar/`` calib files is T_cam_radar and that of
    ``lidar/`` ones is T_cam_lidar. A missing key, a wrong count or a non-rigid matrix
    raises DatasetError naming the file.
    """
    calib = read_calib(path)
    if key not in calib:
        raise DatasetError(f"{path}: calib key {key} missing")
    values = calib[key]
    if values.size != 12:
        raise DatasetError(f"{path}: calib key {key} has {values.size} numbers, expected 12")
    T = np.eye(4)
    T[:3] = values.reshape(3, 4)
    if not is_valid_pose(T):
        raise DatasetError(f"{path}: calib key {key} is not a rigid transform")
    return T


def parse_pose(path: Path, key: str) -> tuple[np.ndarray | None, str]:
    """(T, "") or (None, reason); never raises for bad content."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, "missing"
    except (OSError, UnicodeDecodeError) as exc:
        return None, f"unreadable ({exc})"
    if not text.strip():
        return None, "empty"
    entries: dict[str, object] = {}
    try:  # VoD: one JSON object per line, so a plain json.load of the file fails
        for line in text.splitlines():
            if line.strip():
                obj = json.loads(line)
                if not isinstance(obj, dict):
                    return None, "a line is not a JSON object"
                entries.update(obj)
    except json.JSONDecodeError:
        try:  # tolerate one (pretty-printed) JSON object holding all keys
            obj = json.loads(text)
        except json.JSONDecodeError as exc:
            return None, f"invalid JSON ({exc.msg}, line {exc.lineno})"
        if not isinstance(obj, dict):
            return None, "not a JSON object"
        entries = obj
    if key not in entries:
        return None, f"no {key!r} entry"
    try:
        T = np.asarray(entries[key], dtype=np.float64).reshape(4, 4)
    except (TypeError, ValueError):
        return None, f"{key!r} is not 16 numbers"
    if not is_valid_pose(T):
        return None, f"{key!r} is not a rigid transform"
    return T, ""


def read_pose(path: str | Path, key: str = "odomToCamera") -> np.ndarray | None:
    """4x4 world-from-camera pose (``key`` maps camera points INTO odom/map/UTM), or None.

    A missing, empty, broken or non-rigid file gives None and one logged warning; never raises.
    """
    path = Path(path)
    T, reason = parse_pose(path, key)
    if T is None:
        logger.warning("%s: pose %s; frame has no pose", path, reason)
    return T


def rotation_angle_deg(R: np.ndarray) -> float:
    c = (np.trace(R) - 1.0) / 2.0
    return math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))
