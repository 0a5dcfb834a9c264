"""Astyx HiRes2019 as the real drives it was recorded from: runs, poses and histories.

Column 6 of ``lidar_vlp16/NNNNNN.txt`` is the VLP-16's timestamp (microseconds past the hour;
a scan spans 0.1 s), so each frame has a stamp (its scan's median) and neighbours are often
0.1-0.5 s apart. No odometry ships; each step between neighbouring frames is registered from
the LiDAR and checked by the radar's Doppler (:mod:`core.drive_odometry`). A run continues
while steps are at most ``max_frame_age`` apart (the node's parameter, 1 s by default), move
no faster than the View-of-Delft reader's pose-jump rule allows and the radar agrees with
them; runs never cross the reserved block's edge (frame 400) nor the selected frames' edges.

A frame's history is what the node's own buffer (:class:`core.frame_buffer.FrameBuffer`,
``num_frames`` and ``max_age``) would hold when the frame arrives in its run, so offline
figures and a replayed bag see the same frames. Frames keep their Astyx numbers; ``sequence``
is the number of a run's first frame.

The steps are cached beside the data (``<root>/.radar_diffusion/``, written atomically, never
part of the repository) under a key of the estimation settings, so the LiDAR is registered once.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from radar_diffusion_ros.core.drive_odometry import DriveStep, estimate_step, split_runs
from radar_diffusion_ros.core.frame_buffer import FrameBuffer
from radar_diffusion_ros.core.geometry import transform_points
from radar_diffusion_ros.datasets.astyx import (
    ASTYX_DOPPLER_AMBIGUITY,
    ASTYX_RADAR_HEIGHT,
    LIDAR_DIR,
    AstyxDataset,
)
from radar_diffusion_ros.errors import DatasetError

__all__ = [
    "ASTYX_DOPPLER_SIGN",
    "ASTYX_RESERVED_START",
    "AstyxDrives",
    "DriveSettings",
    "read_astyx_stamp",
]

ASTYX_RESERVED_START = 400  # frames 400-545: the reserved test block; no run crosses into it
# The 6455 reports an approaching target as positive: on every good step of 0-299 the
# LiDAR-odometry velocity matches the scan's Doppler with this sign and not the other.
ASTYX_DOPPLER_SIGN = -1.0
_HOUR = 3600.0
_CACHE_VERSION = 1


def read_astyx_stamp(path: str | Path) -> float:
    """Seconds past the hour of one LiDAR scan: the median of its points' timestamps."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8") as f:
            f.readline()
            us = [line.split()[5] for line in f if line.strip()]
        stamp = float(np.median(np.asarray(us, dtype=np.float64))) * 1e-6
    except (OSError, UnicodeDecodeError, IndexError, ValueError) as exc:
        raise DatasetError(f"{path}: cannot read the LiDAR timestamps (column 6): {exc}") from exc
    if not math.isfinite(stamp):
        raise DatasetError(f"{path}: no LiDAR timestamps")
    return stamp


@dataclass(frozen=True)
class DriveSettings:
    """How the drives are cut and registered (the cache key)."""

    max_frame_age: float = 1.0  # s: the node's parameter; a longer step splits a run
    min_agreement: float = 0.5  # share of radar targets that must agree with a step
    max_speed: float = 30.0  # m/s (View-of-Delft's 3 m per 0.1 s frame)
    downsampling: float = 0.25  # m: GICP voxel size
    max_correspondence: float = 1.0  # m

    def key(self) -> str:
        text = json.dumps({"v": _CACHE_VERSION, **asdict(self)}, sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:12]


class AstyxDrives(AstyxDataset):
    """Astyx frames with stamps, run ids, poses from LiDAR odometry and node-like histories.

    ``frames``: ``(start, stop)`` (stop exclusive) or None for all. ``num_frames``: the buffer
    length the histories are cut to (the node's ``num_frames``). ``cache``: read and write
    the steps beside the data. ``progress``: a progress bar while registering.
    """

    def __init__(
        self,
        root: str | Path,
        frames: tuple[int, int] | None = None,
        with_lidar: bool = True,
        radar_height: float = ASTYX_RADAR_HEIGHT,
        num_frames: int = 5,
        settings: DriveSettings | None = None,
        cache: bool = True,
        progress: bool = False,
    ) -> None:
        super().__init__(root, frames=frames, with_lidar=with_lidar, radar_height=radar_height)
        if num_frames < 1:
            raise DatasetError(f"num_frames must be >= 1, got {num_frames}")
        self.num_frames = int(num_frames)
        self.settings = settings or DriveSettings()
        self.numbers = [n for n, _ in self._entries]
        self.stamps = self._unwrapped(
            [read_astyx_stamp(self._file(i, LIDAR_DIR)) for i in range(len(self))]
        )
        self.steps = self._steps(cache, progress)
        s = self.settings
        runs = split_runs(
            self.stamps,
            self.steps,
            max_gap=s.max_frame_age,
            max_speed=s.max_speed,
            min_agreement=s.min_agreement,
        )
        for k in range(1, len(runs)):  # the reserved block and missing frames start runs
            if self._boundary(k):
                runs[k:] = [r + 1 for r in runs[k:]]
        self._run_of = runs
        self._poses = self._chain()
        self._histories = self._replay()

    # -- construction -------------------------------------------------------------------
    @staticmethod
    def _unwrapped(stamps: list[float]) -> list[float]:
        """Seconds past the hour, unwrapped across an hour boundary within a drive."""
        out, offset = [], 0.0
        for k, t in enumerate(stamps):
            if k and t + offset < out[-1] - _HOUR / 2:
                offset += _HOUR
            out.append(t + offset)
        return out

    def _boundary(self, k: int) -> bool:
        """Frames k-1 and k may never share a run: not neighbours, or across frame 400."""
        a, b = self.numbers[k - 1], self.numbers[k]
        return b != a + 1 or (a < ASTYX_RESERVED_START <= b)

    def _cache_path(self) -> Path:
        return self.root / ".radar_diffusion" / f"drive_steps_{self.settings.key()}.json"

    def _read_cache(self) -> dict[str, dict]:
        path = self._cache_path()
        if not path.is_file():
            return {}
        try:
            return dict(json.loads(path.read_text(encoding="utf-8"))["steps"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            warnings.warn(f"{path}: unreadable drive cache ignored ({exc})", stacklevel=2)
            return {}

    def _write_cache(self, steps: dict[str, dict]) -> None:
        path = self._cache_path()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp_", suffix=".json")
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump({"settings": asdict(self.settings), "steps": steps}, f)
            os.replace(tmp, path)  # atomic: a reader never sees half a cache
        except OSError as exc:
            warnings.warn(f"{path}: drive cache not written ({exc})", stacklevel=2)

    def _lidar_in_radar(self, index: int) -> np.ndarray:
        return transform_points(self.T_radar_lidar(index), self.lidar(index))[:, :3]

    def _steps(self, cache: bool, progress: bool) -> list[DriveStep | None]:
        """The step into every frame from its predecessor (None where none may exist)."""
        from tqdm import tqdm

        stored = self._read_cache() if cache else {}
        s, steps, fresh = self.settings, [None] * len(self), 0
        todo = [
            k
            for k in range(1, len(self))
            if not self._boundary(k) and 0 < self.stamps[k] - self.stamps[k - 1] <= s.max_frame_age
        ]
        previous: DriveStep | None = None
        for k in tqdm(todo, desc="drive odometry", unit="step", disable=not progress):
            key = str(self.numbers[k])
            if key in stored:
                steps[k] = _step_from_json(stored[key])
            else:
                dt = self.stamps[k] - self.stamps[k - 1]
                guess = None
                if previous is not None and steps[k - 1] is previous:  # constant velocity
                    guess = _scaled(previous, dt)
                try:
                    steps[k] = estimate_step(
                        self._lidar_in_radar(k - 1),
                        self._lidar_in_radar(k),
                        self.radar(k),
                        dt,
                        guess,
                        ambiguity=ASTYX_DOPPLER_AMBIGUITY,
                        sign=ASTYX_DOPPLER_SIGN,
                        min_agreement=s.min_agreement,
                        downsampling=s.downsampling,
                        max_correspondence=s.max_correspondence,
                    )
                except DatasetError:
                    raise
                except Exception as exc:  # a step that cannot be registered splits the run
                    warnings.warn(f"frame {key}: step not registered ({exc})", stacklevel=2)
                    continue
                stored[key] = _step_to_json(steps[k])
                fresh += 1
            previous = steps[k]
        if cache and fresh:
            self._write_cache(stored)
        return steps

    def _chain(self) -> list[np.ndarray]:
        """T_world_radar per frame, the world being the first frame of its run."""
        poses: list[np.ndarray] = []
        for k in range(len(self)):
            if k and self._run_of[k] == self._run_of[k - 1]:
                poses.append(poses[-1] @ self.steps[k].T_prev_cur)
            else:
                poses.append(np.eye(4))
        return poses

    def _replay(self) -> list[list[int]]:
        """Each frame's history as the node's buffer holds it: the run played through a
        :class:`FrameBuffer` with exact odometry at every frame's stamp."""
        histories: list[list[int]] = []
        buffer, run = None, None
        for k in range(len(self)):
            if self._run_of[k] != run:
                run = self._run_of[k]
                buffer = FrameBuffer(self.num_frames, max_age=self.settings.max_frame_age)
            t = self.stamps[k]
            buffer.add_odometry(t, self._poses[k], arrival=t)
            buffer.add_radar(t, np.zeros((0, 3), np.float32), arrival=t, token=k)
            batch = buffer.take(now=t)
            if batch is None or not batch.newest_has_pose:
                raise DatasetError(f"frame {self.numbers[k]}: the buffer did not take it")
            # the batch carries stamps; a run's stamps are unique, so they name its frames
            by_stamp = {f.stamp: f.token for f in buffer.frames}
            histories.append([int(by_stamp[st]) for st in batch.stamps])
        return histories

    # -- the Dataset protocol -------------------------------------------------------------
    def pose(self, index: int) -> np.ndarray:
        return self._poses[self._check(index)].copy()

    def sequence(self, index: int) -> int:
        """The Astyx number of the first frame of this frame's run."""
        index = self._check(index)
        first = index
        while first and self._run_of[first - 1] == self._run_of[index]:
            first -= 1
        return self.numbers[first]

    def history(self, index: int, num_frames: int) -> list[int]:
        """The frames the node's buffer would hold, at most ``num_frames`` (oldest first)."""
        hist = self._histories[self._check(index)]
        return hist[-max(1, int(num_frames)) :]

    def stamp(self, index: int) -> float:
        """Seconds (past the first hour of the recording) of frame ``index``."""
        return self.stamps[self._check(index)]

    def runs(self) -> list[list[int]]:
        """Indices of every run, in order (single frames are runs of one)."""
        out: list[list[int]] = []
        for k in range(len(self)):
            if k and self._run_of[k] == self._run_of[k - 1]:
                out[-1].append(k)
            else:
                out.append([k])
        return out

    def __repr__(self) -> str:
        multi = sum(len(r) > 1 for r in self.runs())
        return f"AstyxDrives({str(self.root)!r}, {len(self)} frames, {multi} runs of 2+)"


def _scaled(step: DriveStep, dt: float) -> np.ndarray:
    """The previous step's motion at the same velocity over ``dt`` (translation scaled,
    the rotation kept): a constant-velocity guess."""
    T = step.T_prev_cur.copy()
    T[:3, 3] *= dt / step.dt
    return T


def _step_to_json(step: DriveStep) -> dict:
    return {
        "T": step.T_prev_cur.tolist(),
        "dt": step.dt,
        "agreement": None if math.isnan(step.agreement) else step.agreement,
        "doppler_seeded": step.doppler_seeded,
        "converged": step.converged,
        "fitness": step.fitness,
    }


def _step_from_json(d: dict) -> DriveStep:
    agree = d["agreement"]
    return DriveStep(
        np.asarray(d["T"], dtype=np.float64),
        float(d["dt"]),
        math.nan if agree is None else float(agree),
        bool(d["doppler_seeded"]),
        bool(d["converged"]),
        float(d["fitness"]),
    )
