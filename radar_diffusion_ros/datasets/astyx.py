"""Astyx HiRes2019 reader: real 4D radar and VLP-16 LiDAR snapshots, in the dataset's layout.

Layout (as the dataset ships it)::

    root/dataset.json                      index: {"data": {"0": {"radar_6455": ..., ...}}}
    root/radar_6455/NNNNNN.txt             2 header lines, then X Y Z V_r Mag per target
    root/lidar_vlp16/NNNNNN.txt            1 header line, then X Y Z Reflectivity LaserID Timestamp
    root/calibration/NNNNNN.json           sensors[*].calib_data.T_to_ref_COS (into the radar)

The reference frame of the calibration is the radar's (its own transform is the identity), so
``T_to_ref_COS`` of the LiDAR is ``T_radar_lidar``. Frames are single snapshots without
odometry: every frame is a sequence of its own with the identity pose, so a history is the
frame alone. The dataset gives no mount height; the radar sits ``ASTYX_RADAR_HEIGHT`` above the
ground (the LiDAR's near ground returns lie that far below the radar: test/test_astyx.py checks
it on frame 0).

Radar columns follow the VoD convention of :class:`Frame`: x, y, z, RCS (here the target's
magnitude ``Mag``), v_r, v_r_compensated, time (0). Without odometry the ego-motion is fitted
from each scan's Doppler (``core.attributes``): the 6455's radial velocity wraps around its
unambiguous interval ``ASTYX_DOPPLER_AMBIGUITY`` (128 bins of 0.0812 m/s, read off the
data), and a scan whose static points do not agree leaves ``v_r_compensated`` NaN.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from radar_diffusion_ros.core.attributes import compensate_doppler, ego_velocity_from_doppler
from radar_diffusion_ros.datasets.base import IndexedFrames
from radar_diffusion_ros.errors import DatasetError

__all__ = [
    "ASTYX_DOPPLER_AMBIGUITY",
    "ASTYX_RADAR_HEIGHT",
    "AstyxDataset",
    "is_astyx_root",
    "load_astyx_lidar",
    "load_astyx_radar",
]

ASTYX_RADAR_HEIGHT = 1.55
ASTYX_DOPPLER_AMBIGUITY = 128 * 0.0812  # m/s: V_r is folded into [-5.2, 5.2)
RADAR_DIR, LIDAR_DIR, CALIB_DIR = "radar_6455", "lidar_vlp16", "calibration"
LIDAR_UID = "lidar_vlp16"


def is_astyx_root(path: str | Path) -> bool:
    """Whether ``path`` looks like an Astyx HiRes2019 folder."""
    p = Path(path)
    return (p / "dataset.json").is_file() or (p / RADAR_DIR).is_dir()


def _load_table(path: Path, skip: int, columns: int, what: str) -> np.ndarray:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read {what} file: {exc}") from exc
    body = text.splitlines()[skip:]
    rows = [line for line in body if line.strip()]
    if not rows:
        return np.zeros((0, columns), dtype=np.float64)
    try:
        data = np.loadtxt(rows, dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise DatasetError(f"{path}: malformed {what} file: {exc}") from exc
    if data.shape[1] != columns:
        raise DatasetError(f"{path}: {what} rows have {data.shape[1]} columns, expected {columns}")
    if not np.all(np.isfinite(data[:, :3])):
        raise DatasetError(f"{path}: non-finite coordinates in {what} file")
    return data


def load_astyx_radar(path: str | Path) -> np.ndarray:
    """(N, 7) float32 radar targets in VoD column order (see the module docstring)."""
    data = _load_table(Path(path), 2, 5, "radar")
    out = np.zeros((len(data), 7), dtype=np.float32)
    out[:, :3] = data[:, :3]
    out[:, 3] = data[:, 4]  # Mag
    out[:, 4] = data[:, 3]  # V_r
    out[:, 5] = np.nan
    ego = ego_velocity_from_doppler(out[:, :3], out[:, 4], ASTYX_DOPPLER_AMBIGUITY)
    if ego is not None:
        out[:, 5] = compensate_doppler(out[:, :3], out[:, 4], ego, ASTYX_DOPPLER_AMBIGUITY)
    return out


def load_astyx_lidar(path: str | Path) -> np.ndarray:
    """(M, 4) float32 LiDAR points x, y, z, reflectivity (LiDAR frame)."""
    data = _load_table(Path(path), 1, 6, "LiDAR")
    return np.ascontiguousarray(data[:, :4], dtype=np.float32)


def read_astyx_calibration(path: str | Path, sensor: str = LIDAR_UID) -> np.ndarray:
    """4x4 ``T_to_ref_COS`` of ``sensor``: its points into the radar frame."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        sensors = {s["sensor_uid"]: s for s in doc["sensors"]}
        T = np.asarray(sensors[sensor]["calib_data"]["T_to_ref_COS"], dtype=np.float64)
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read calibration file: {exc}") from exc
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise DatasetError(
            f"{path}: malformed calibration (need sensors[].calib_data.T_to_ref_COS of "
            f"{sensor!r}): {exc!r}"
        ) from exc
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise DatasetError(f"{path}: T_to_ref_COS of {sensor!r} is not a finite 4x4 matrix")
    if not np.allclose(T[3], [0, 0, 0, 1]) or not np.allclose(
        T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-3
    ):
        raise DatasetError(f"{path}: T_to_ref_COS of {sensor!r} is not a rigid transform")
    return T


class AstyxDataset(IndexedFrames):
    """Indexed Astyx HiRes2019 frames behind the :class:`Dataset` protocol.

    ``frames``: ``(start, stop)`` frame numbers, stop exclusive (e.g. ``(0, 400)``), or None
    for all. ``radar_height``: override of the mount height (m above the ground).
    """

    id_digits = 6

    def __init__(
        self,
        root: str | Path,
        frames: tuple[int, int] | None = None,
        with_lidar: bool = True,
        radar_height: float = ASTYX_RADAR_HEIGHT,
    ) -> None:
        self.root = Path(root)
        self.with_lidar = with_lidar
        if not math.isfinite(radar_height) or radar_height < 0:
            raise DatasetError(f"radar height must be >= 0 m, got {radar_height}")
        self._radar_height = float(radar_height)
        entries = self._index()
        if frames is not None:
            lo, hi = frames
            entries = [e for e in entries if lo <= e[0] < hi]
        if not entries:
            where = f" in frames {frames[0]}:{frames[1]}" if frames else ""
            raise DatasetError(f"{self.root}: no Astyx frames{where}")
        self._entries = entries
        self._ids = [f"{n:06d}" for n, _ in entries]
        self._index_of = {fid: k for k, fid in enumerate(self._ids)}

    def _index(self) -> list[tuple[int, dict[str, str]]]:
        """(frame number, {kind: relative path}) from dataset.json, else from the radar folder."""
        index_path = self.root / "dataset.json"
        if index_path.is_file():
            try:
                doc = json.loads(index_path.read_text(encoding="utf-8"))
                data = doc["data"]
                entries = sorted((int(k), dict(v)) for k, v in data.items())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise DatasetError(f"{index_path}: cannot read the dataset index: {exc}") from exc
            except (KeyError, TypeError, ValueError) as exc:
                raise DatasetError(
                    f"{index_path}: malformed dataset index (need data.<n>.radar_6455 ...): {exc!r}"
                ) from exc
            for n, e in entries:
                if RADAR_DIR not in e or CALIB_DIR not in e:
                    raise DatasetError(f"{index_path}: frame {n} lacks radar_6455 or calibration")
            return entries
        radar = self.root / RADAR_DIR
        if not radar.is_dir():
            raise DatasetError(
                f"{self.root}: not an Astyx folder (no dataset.json, no {RADAR_DIR}/)"
            )
        stems = sorted(int(p.stem) for p in radar.glob("*.txt") if p.stem.isdigit())
        return [
            (
                n,
                {
                    k: f"{k}/{n:06d}.{'json' if k == CALIB_DIR else 'txt'}"
                    for k in (RADAR_DIR, LIDAR_DIR, CALIB_DIR)
                },
            )
            for n in stems
        ]

    def _file(self, index: int, kind: str) -> Path:
        entry = self._entries[self._check(index)][1]
        if kind not in entry:
            raise DatasetError(f"{self.root}: frame {self._ids[index]} has no {kind} file")
        return self.root / entry[kind]

    def radar(self, index: int) -> np.ndarray:
        return load_astyx_radar(self._file(index, RADAR_DIR))

    def lidar(self, index: int) -> np.ndarray:
        return load_astyx_lidar(self._file(index, LIDAR_DIR))

    def T_radar_lidar(self, index: int) -> np.ndarray:
        return read_astyx_calibration(self._file(index, CALIB_DIR), LIDAR_UID)

    def pose(self, index: int) -> np.ndarray:
        """Identity: a snapshot is its own world frame (no odometry in the dataset)."""
        self._check(index)
        return np.eye(4)

    def radar_height(self, index: int) -> float:
        self._check(index)
        return self._radar_height

    def sequence(self, index: int) -> int:
        """Every snapshot is a sequence of its own: histories never mix frames."""
        return self._entries[self._check(index)][0]

    def history(self, index: int, num_frames: int) -> list[int]:
        return [self._check(index)]

    def __repr__(self) -> str:
        return f"AstyxDataset({str(self.root)!r}, {len(self)} frames)"
