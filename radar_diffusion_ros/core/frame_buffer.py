"""Pose-aligned radar frame buffer for online enhancement (pure: no ROS, no threads).

The buffer keeps the last ``num_frames`` radar clouds and an odometry history. Each cloud
gets the odometry pose interpolated at its stamp (linear translation, SLERP rotation). The
newest cloud may wait, up to ``odom_tolerance`` seconds of wall time, for odometry that has
not reached its stamp yet; after that the batch goes on with the frames that have poses (at
least the newest), which is flagged so the caller can warn. Stamps going backwards (a bag
loop) clear everything, since old poses then belong to another trajectory.

Times: ``stamp`` arguments are message stamps in seconds; ``now``/``arrival`` are a
monotonic wall clock in seconds, supplied by the caller so the logic is testable.
"""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass

import numpy as np

from radar_diffusion_ros.core.geometry import interpolate_pose, is_valid_pose
from radar_diffusion_ros.errors import InputError

__all__ = ["Batch", "FrameBuffer", "OdometryHistory", "RadarFrame"]


class OdometryHistory:
    """Time-sorted odometry poses (T_world_sensor), trimmed to the last ``horizon`` seconds."""

    def __init__(self, horizon: float = 10.0, max_samples: int = 10000) -> None:
        if horizon <= 0:
            raise InputError(f"odometry horizon must be positive, got {horizon}")
        self.horizon = float(horizon)
        self.max_samples = int(max_samples)
        self._stamps: list[float] = []
        self._poses: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._stamps)

    @property
    def last_stamp(self) -> float | None:
        return self._stamps[-1] if self._stamps else None

    @property
    def first_stamp(self) -> float | None:
        return self._stamps[0] if self._stamps else None

    def clear(self) -> None:
        self._stamps.clear()
        self._poses.clear()

    def add(self, stamp: float, pose: np.ndarray) -> str:
        """Append a sample. Returns ``"ok"``, ``"duplicate"`` (same stamp, replaced) or
        ``"backwards"`` (older than the last sample: history cleared, sample kept)."""
        pose = np.asarray(pose, dtype=np.float64)
        if not np.isfinite(stamp):
            raise InputError(f"odometry stamp is not finite: {stamp}")
        if not is_valid_pose(pose):
            raise InputError("odometry pose is not a finite rigid transform")
        result = "ok"
        if self._stamps and stamp < self._stamps[-1]:
            self.clear()
            result = "backwards"
        elif self._stamps and stamp == self._stamps[-1]:
            self._poses[-1] = pose
            return "duplicate"
        self._stamps.append(float(stamp))
        self._poses.append(pose)
        cut = bisect.bisect_left(self._stamps, stamp - self.horizon)
        cut = max(cut, len(self._stamps) - self.max_samples)
        if cut > 0:
            del self._stamps[:cut]
            del self._poses[:cut]
        return result

    def covers(self, stamp: float) -> bool:
        """True when a sample at or after ``stamp`` exists (interpolation, no extrapolation)."""
        return bool(self._stamps) and self._stamps[-1] >= stamp

    def pose_at(self, stamp: float, tolerance: float) -> np.ndarray | None:
        """Pose at ``stamp``: interpolated between the bracketing samples, or, within
        ``tolerance`` seconds outside the history, extrapolated (translation) from the two
        nearest samples with the rotation held. None when no usable sample is near enough."""
        s = self._stamps
        if not s:
            return None
        i = bisect.bisect_left(s, stamp)
        if i < len(s) and s[i] == stamp:
            return self._poses[i].copy()
        if 0 < i < len(s):
            return interpolate_pose(stamp, s[i - 1], self._poses[i - 1], s[i], self._poses[i])
        if i == len(s):  # after the newest sample
            if stamp - s[-1] > tolerance:
                return None
            if len(s) == 1:
                return self._poses[-1].copy()
            return interpolate_pose(stamp, s[-2], self._poses[-2], s[-1], self._poses[-1])
        # before the oldest sample
        if s[0] - stamp > tolerance:
            return None
        if len(s) == 1:
            return self._poses[0].copy()
        return interpolate_pose(stamp, s[0], self._poses[0], s[1], self._poses[1])


@dataclass
class RadarFrame:
    """One radar cloud in its own sensor frame, with its pose once known."""

    stamp: float
    points: np.ndarray
    arrival: float
    frame_id: str = ""
    pose: np.ndarray | None = None
    token: object = None  # opaque caller data (e.g. the ROS header), handed back in Batch


@dataclass(frozen=True)
class Batch:
    """Frames to aggregate, oldest first; the last one is the newest radar frame."""

    clouds: list[np.ndarray]
    poses: list[np.ndarray]
    stamps: list[float]
    newest: RadarFrame
    newest_has_pose: bool
    without_pose: int  # older frames left out because no pose was found
    superseded: int  # frames never taken (replaced by newer ones, or reset) since the last
    waited: float  # wall seconds the newest frame spent in the buffer


class FrameBuffer:
    """Last ``num_frames`` radar frames plus odometry; hands out the newest frame once.

    ``take(now)`` returns a Batch for the newest unprocessed frame when its pose is known,
    or when it has waited ``odom_tolerance`` seconds; otherwise None (call again later;
    ``wait_time(now)`` says how long). Frames older than ``max_age`` seconds (by stamp)
    before the newest are not aggregated. Frames replaced (or reset) before being taken are
    counted in ``superseded``; replaced ones still contribute to later aggregates.
    """

    def __init__(
        self,
        num_frames: int = 5,
        odom_tolerance: float = 0.1,
        max_age: float = 1.0,
        odom_horizon: float = 10.0,
        use_odometry: bool = True,
    ) -> None:
        if num_frames < 1:
            raise InputError(f"num_frames must be >= 1, got {num_frames}")
        if odom_tolerance < 0:
            raise InputError(f"odom_tolerance must be >= 0, got {odom_tolerance}")
        if max_age <= 0:
            raise InputError(f"max_age must be positive, got {max_age}")
        self.num_frames = int(num_frames)
        self.odom_tolerance = float(odom_tolerance)
        self.max_age = float(max_age)
        self.use_odometry = bool(use_odometry)
        self.odometry = OdometryHistory(horizon=max(odom_horizon, 2 * max_age))
        self._frames: deque[RadarFrame] = deque(maxlen=self.num_frames)
        self._pending = False  # the newest frame has not been taken yet
        self.resets = 0
        self.superseded = 0
        self._superseded_since_take = 0

    def __len__(self) -> int:
        return len(self._frames)

    @property
    def pending(self) -> bool:
        return self._pending

    @property
    def frames(self) -> list[RadarFrame]:
        return list(self._frames)

    def reset(self) -> None:
        """Forget all frames and odometry."""
        self._clear_frames()
        self.odometry.clear()
        self.resets += 1

    def _clear_frames(self) -> None:
        if self._pending:  # an unprocessed frame is lost: count it like a superseded one
            self.superseded += 1
            self._superseded_since_take += 1
        self._frames.clear()
        self._pending = False

    def add_odometry(self, stamp: float, pose: np.ndarray) -> bool:
        """Add T_world_radar at ``stamp``. Returns True when time went backwards: the
        history restarts, and frames from the old timeline (newer than this stamp by more
        than ``max_age``) are dropped. Raises InputError for a bad stamp or pose."""
        if self.odometry.add(stamp, pose) != "backwards":
            return False
        self.resets += 1
        if self._frames and self._frames[-1].stamp > stamp + self.max_age:
            self._clear_frames()
        elif self.use_odometry:  # the radar restarted first: poses from the old timeline
            for frame in self._frames:
                frame.pose = None
        return True

    def add_radar(
        self,
        stamp: float,
        points: np.ndarray,
        arrival: float,
        frame_id: str = "",
        token: object = None,
    ) -> bool:
        """Add a radar cloud. Returns True when its stamp is older than the newest frame's
        (time went backwards): frames are dropped, and odometry too when it belongs to the
        old timeline. Raises InputError for a repeated or non-finite stamp."""
        if not np.isfinite(stamp):
            raise InputError(f"radar stamp is not finite: {stamp}")
        reset = False
        if self._frames:
            newest = self._frames[-1].stamp
            if stamp == newest:
                raise InputError(f"radar stamp {stamp:.6f} repeats the previous frame's")
            if stamp < newest:
                self._clear_frames()
                last_odom = self.odometry.last_stamp
                if last_odom is not None and last_odom > stamp + self.max_age:
                    self.odometry.clear()
                self.resets += 1
                reset = True
        if self._pending:
            self.superseded += 1
            self._superseded_since_take += 1
        pose = None if self.use_odometry else np.eye(4)
        self._frames.append(RadarFrame(float(stamp), points, float(arrival), frame_id, pose, token))
        self._pending = True
        return reset

    def _pose(self, frame: RadarFrame, final: bool) -> np.ndarray | None:
        """The frame's pose: cached once odometry covers its stamp; with ``final``, also
        extrapolated within the tolerance (not cached, later odometry may do better)."""
        if frame.pose is not None:
            return frame.pose
        if self.odometry.covers(frame.stamp):
            frame.pose = self.odometry.pose_at(frame.stamp, self.odom_tolerance)
            return frame.pose
        return self.odometry.pose_at(frame.stamp, self.odom_tolerance) if final else None

    def wait_time(self, now: float) -> float | None:
        """Seconds until the pending frame stops waiting for odometry (0: ready now);
        None if nothing is pending."""
        if not self._pending:
            return None
        newest = self._frames[-1]
        if newest.pose is not None or self.odometry.covers(newest.stamp):
            return 0.0
        return max(0.0, newest.arrival + self.odom_tolerance - now)

    def take(self, now: float) -> Batch | None:
        """The batch for the newest unprocessed frame, or None if nothing is ready yet."""
        if not self._pending:
            return None
        newest = self._frames[-1]
        timed_out = now - newest.arrival >= self.odom_tolerance
        newest_pose = self._pose(newest, final=timed_out)
        if newest_pose is None and not timed_out:
            return None
        self._pending = False
        superseded, self._superseded_since_take = self._superseded_since_take, 0
        waited = max(0.0, now - newest.arrival)
        if newest_pose is None:  # odometry missing: the newest frame goes alone
            return Batch(
                [newest.points],
                [np.eye(4)],
                [newest.stamp],
                newest,
                newest_has_pose=False,
                without_pose=len(self._frames) - 1,
                superseded=superseded,
                waited=waited,
            )
        clouds, poses, stamps, without = [], [], [], 0
        for frame in list(self._frames)[:-1]:
            if newest.stamp - frame.stamp > self.max_age:
                continue
            pose = self._pose(frame, final=True)
            if pose is None:
                without += 1
                continue
            clouds.append(frame.points)
            poses.append(pose)
            stamps.append(frame.stamp)
        clouds.append(newest.points)
        poses.append(newest_pose)
        stamps.append(newest.stamp)
        return Batch(clouds, poses, stamps, newest, True, without, superseded, waited)
