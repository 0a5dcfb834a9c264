"""Write simulated frames in the View-of-Delft on-disk layout, atomically.

Layout (the real example frames are the format authority)::

    DIR/radar/training/{velodyne/NNNNN.bin, calib/NNNNN.txt, pose/NNNNN.json}
    DIR/lidar/training/{velodyne/NNNNN.bin, calib/NNNNN.txt, pose/NNNNN.json}
    DIR/{radar,lidar}/ImageSets/{train,val,test,full}.txt

Everything is written into a sibling ``DIR.tmp-*`` folder that is renamed to ``DIR`` only
when complete, so an interrupted run never leaves a dataset that looks valid.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np

from radar_diffusion_ros.errors import DatasetError
from radar_diffusion_ros.io_utils import replace_into

__all__ = ["VodWriter", "calib_text", "pose_text", "split_frames"]

SENSORS = ("radar", "lidar")
SPLITS = ("train", "val", "test", "full")


def _fmt(values: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values, dtype=np.float64).ravel())


def calib_text(
    P: np.ndarray,
    T_cam_sensor: np.ndarray,
    T_imu_to_sensor: np.ndarray | None,
    radar_height: float | None = None,
) -> str:
    """KITTI calib text: P0..P3 (3x4), R0_rect (3x3), Tr_velo_to_cam (sensor-to-camera 3x4),
    Tr_imu_to_velo, and (radar calibs of the simulator) ``radar_height: <m above ground>``."""
    lines = [f"P{i}: {_fmt(P[:3, :4])}" for i in range(4)]
    lines.append(f"R0_rect: {_fmt(np.eye(3))}")
    lines.append(f"Tr_velo_to_cam: {_fmt(T_cam_sensor[:3, :4])}")
    imu = "" if T_imu_to_sensor is None else _fmt(T_imu_to_sensor[:3, :4])
    lines.append(f"Tr_imu_to_velo: {imu}")
    if radar_height is not None:
        lines.append(f"radar_height: {float(radar_height)!r}")
    return "\n".join(lines) + "\n"


def pose_text(T_odom_cam: np.ndarray, T_map_cam: np.ndarray, T_utm_cam: np.ndarray) -> str:
    """Three lines, each a JSON object with a row-major 4x4 mapping camera points to the world."""
    rows = (
        ("odomToCamera", T_odom_cam),
        ("mapToCamera", T_map_cam),
        ("UTMToCamera", T_utm_cam),
    )
    return "\n".join(json.dumps({k: [float(v) for v in np.asarray(T).ravel()]}) for k, T in rows)


def split_frames(clip_sizes: list[int]) -> dict[str, list[int]]:
    """Frame indices per split, by clip as VoD does (contiguous chunks when clips are few).

    With 3 or more clips, whole clips go to val and test (the last ones); otherwise each
    clip is cut into 70/15/15 contiguous train/val/test parts.
    """
    out: dict[str, list[int]] = {s: [] for s in SPLITS}
    starts = np.concatenate([[0], np.cumsum(clip_sizes)]).astype(int)
    k = len(clip_sizes)
    if k >= 3:
        n_hold = max(1, round(0.15 * k))
        for c in range(k):
            ids = list(range(starts[c], starts[c + 1]))
            split = "test" if c >= k - n_hold else ("val" if c >= k - 2 * n_hold else "train")
            out[split] += ids
    else:
        for c in range(k):
            n = clip_sizes[c]
            n_train = max(1, int(np.floor(0.7 * n)))
            n_val = int(np.floor(0.15 * n))
            base = starts[c]
            out["train"] += list(range(base, base + n_train))
            out["val"] += list(range(base + n_train, base + n_train + n_val))
            out["test"] += list(range(base + n_train + n_val, base + n))
    out["full"] = list(range(int(starts[-1])))
    return out


class VodWriter:
    """Context manager: ``write_frame`` per frame, then the folder appears on clean exit."""

    def __init__(self, out_dir: str | Path, overwrite: bool = False) -> None:
        self.out_dir = Path(out_dir)
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise DatasetError(f"{self.out_dir}: exists and is not a directory")
        if self.out_dir.is_dir() and any(self.out_dir.iterdir()) and not overwrite:
            raise DatasetError(f"{self.out_dir}: directory is not empty (use overwrite)")
        self.out_dir.parent.mkdir(parents=True, exist_ok=True)
        self.tmp: Path | None = None

    def __enter__(self) -> VodWriter:
        self.tmp = Path(
            tempfile.mkdtemp(prefix=f"{self.out_dir.name}.tmp-", dir=self.out_dir.parent)
        )
        self.tmp.chmod(0o755)  # mkdtemp makes it private; the dataset is not
        for sensor in SENSORS:
            for sub in ("velodyne", "calib", "pose"):
                (self.tmp / sensor / "training" / sub).mkdir(parents=True)
            (self.tmp / sensor / "ImageSets").mkdir(parents=True)
        return self

    def write_frame(
        self,
        frame_id: str,
        radar: np.ndarray,
        lidar: np.ndarray,
        calib: dict[str, str],
        pose: str,
    ) -> None:
        """Write one frame: ``calib[sensor]`` text; the same pose text goes to both sensors."""
        assert self.tmp is not None, "use VodWriter as a context manager"
        radar = np.ascontiguousarray(radar, dtype=np.float32)
        lidar = np.ascontiguousarray(lidar, dtype=np.float32)
        if radar.ndim != 2 or radar.shape[1] != 7:
            raise DatasetError(f"frame {frame_id}: radar must be (N, 7), got {radar.shape}")
        if lidar.ndim != 2 or lidar.shape[1] != 4:
            raise DatasetError(f"frame {frame_id}: lidar must be (N, 4), got {lidar.shape}")
        for sensor, cloud in (("radar", radar), ("lidar", lidar)):
            base = self.tmp / sensor / "training"
            (base / "velodyne" / f"{frame_id}.bin").write_bytes(cloud.tobytes())
            (base / "calib" / f"{frame_id}.txt").write_text(calib[sensor])
            (base / "pose" / f"{frame_id}.json").write_text(pose)

    def write_splits(self, splits: dict[str, list[str]]) -> None:
        assert self.tmp is not None
        for sensor in SENSORS:
            for name, ids in splits.items():
                text = "".join(f"{i}\n" for i in ids)
                (self.tmp / sensor / "ImageSets" / f"{name}.txt").write_text(text)

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.tmp is not None
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        replace_into(self.tmp, self.out_dir)
