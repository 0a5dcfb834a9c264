"""Pose-aligned radar frame buffer for online enhancement (pure: no ROS, no threads).

The buffer keeps the last ``num_frames`` radar clouds and an odometry history. Each cloud
gets the odometry pose interpolated at its stamp (linear translation, SLERP rotation; never
across a gap in the odometry longer than ``max_age``). The newest cloud may wait for
odometry that has not reached its stamp yet, but only while that odometry can still come:

- the wait is ``odom_tolerance`` plus the odometry's observed latency (how long after a
  radar frame the odometry covering its stamp usually arrives: the odometry's delay relative
  to the radar's, plus one odometry period), and it is not restarted when a newer frame
  replaces the waiting one;
- when that latency is longer than a radar period plus the tolerance the wait is pointless
  (the next frame would replace the waiting one first), so the newest frame goes at once
  with its pose extrapolated, up to ``odom_tolerance`` plus the latency past the newest
  odometry;
- when odometry has gone silent (nothing for two odometry periods plus the tolerance, or
  never any and one frame already waited) a frame waits only a quarter radar period, then
  goes alone; the full buffer is back as soon as odometry covers new frames again.

Stamps going backwards (a bag loop) clear everything, since old poses then belong to another
trajectory.

Times: ``stamp`` arguments are message stamps in seconds; ``now``/``arrival`` are a
monotonic wall clock in seconds, supplied by the caller so the logic is testable.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from radar_diffusion_ros.core.geometry import interpolate_pose, is_valid_pose
from radar_diffusion_ros.errors import InputError

__all__ = ["Batch", "FrameBuffer", "OdometryHistory", "RadarFrame"]


class OdometryHistory:
    """Time-sorted odometry poses (T_world_sensor), trimmed to the last ``horizon`` seconds."""

    def __init__(
        self, horizon: float = 10.0, max_samples: int = 10000, max_gap: float = math.inf
    ) -> None:
        if horizon <= 0:
            raise InputError(f"odometry horizon must be positive, got {horizon}")
        if not max_gap > 0:
            raise InputError(f"odometry max_gap must be positive, got {max_gap}")
        self.horizon = float(horizon)
        self.max_samples = int(max_samples)
        self.max_gap = float(max_gap)  # no interpolation between samples further apart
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
        nearest samples with the rotation held. None when no usable sample is near enough,
        or the bracketing samples are more than ``max_gap`` apart."""
        s = self._stamps
        if not s:
            return None
        i = bisect.bisect_left(s, stamp)
        if i < len(s) and s[i] == stamp:
            return self._poses[i].copy()
        if 0 < i < len(s):
            if s[i] - s[i - 1] > self.max_gap:  # an outage: the path in between is unknown
                return None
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


class _Rate:
    """Median of the recent values of one timing (offsets, periods): robust to jitter."""

    def __init__(self, size: int = 9) -> None:  # ~2 s of 5 Hz odometry: adapts quickly
        self._values: deque[float] = deque(maxlen=size)
        self.value: float | None = None

    def add(self, v: float) -> None:
        self._values.append(v)
        self.value = float(np.median(self._values))

    def clear(self) -> None:
        self._values.clear()
        self.value = None


class FrameBuffer:
    """Last ``num_frames`` radar frames plus odometry; hands out the newest frame once.

    ``take(now)`` returns a Batch for the newest unprocessed frame when its pose is known,
    or when its odometry wait is over (see the module docstring; ``deadline()`` says when);
    otherwise None (call again later; ``wait_time(now)`` says how long). Frames older than
    ``max_age`` seconds (by stamp) before the newest are not aggregated. Frames replaced (or
    reset) before being taken are counted in ``superseded``; replaced ones still contribute
    to later aggregates.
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
        self.odometry = OdometryHistory(horizon=max(odom_horizon, 2 * max_age), max_gap=max_age)
        self._frames: deque[RadarFrame] = deque(maxlen=self.num_frames)
        self._pending = False  # the newest frame has not been taken yet
        self._anchor: RadarFrame | None = None  # the frame the running wait counts from
        self.resets = 0
        self.superseded = 0
        self._superseded_since_take = 0
        # Observed timing (arrival - stamp offsets, periods), for the odometry wait.
        self._radar_offset, self._radar_period = _Rate(), _Rate()
        self._odom_offset, self._odom_period, self._odom_gap = _Rate(), _Rate(), _Rate()
        self._last_radar_arrival: float | None = None
        self._last_odom_arrival: float | None = None
        self._waited_without_odometry = False  # a frame timed out with no odometry ever

    def __len__(self) -> int:
        return len(self._frames)

    @property
    def pending(self) -> bool:
        return self._pending

    @property
    def frames(self) -> list[RadarFrame]:
        return list(self._frames)

    @property
    def odom_latency(self) -> float:
        """Seconds after a radar frame's arrival by which the odometry covering its stamp
        usually arrives (0 until odometry with arrival times has been seen)."""
        o, r, p = self._odom_offset.value, self._radar_offset.value, self._odom_period.value
        if o is None or r is None or p is None:
            return 0.0
        # Clamped: a pose more than max_age past the odometry is a guess, not a latency.
        return min(max(0.0, o - r + p), self.max_age)

    @property
    def extrapolation_limit(self) -> float:
        """How far past the newest odometry the newest frame's pose may be extrapolated."""
        return self.odom_tolerance + self.odom_latency

    def _silent_from(self) -> float | None:
        """When odometry counts as silent: two odometry periods plus the tolerance after the
        last sample (-inf: none ever came and a frame already waited in vain; None: no
        odometry is expected, or none with arrival times has been seen)."""
        if not self.use_odometry:
            return None
        if self._last_odom_arrival is None:
            waited = len(self.odometry) == 0 and self._waited_without_odometry
            return -math.inf if waited else None
        gap = self._odom_gap.value or 0.0
        return self._last_odom_arrival + 2 * gap + self.odom_tolerance

    def odometry_silent(self, now: float) -> bool:
        """True when odometry is missing (:meth:`_silent_from`)."""
        silent_from = self._silent_from()
        return silent_from is not None and now > silent_from

    def reset(self) -> None:
        """Forget all frames and odometry."""
        self._clear_frames()
        self.odometry.clear()
        self._forget_odometry_timing()
        self.resets += 1

    def _forget_odometry_timing(self) -> None:
        for rate in (self._odom_offset, self._odom_period, self._odom_gap):
            rate.clear()
        self._last_odom_arrival = None
        self._waited_without_odometry = False

    def _clear_frames(self) -> None:
        if self._pending:  # an unprocessed frame is lost: count it like a superseded one
            self.superseded += 1
            self._superseded_since_take += 1
        self._frames.clear()
        self._pending = False
        self._anchor = None

    def add_odometry(self, stamp: float, pose: np.ndarray, arrival: float | None = None) -> bool:
        """Add T_world_radar at ``stamp``, received at ``arrival`` (the caller's clock; None:
        unknown, then its timing is not learned). Returns True when time went backwards:
        the history restarts, and frames from the old timeline (newer than this stamp by more
        than ``max_age``) are dropped. Raises InputError for a bad stamp or pose."""
        last = self.odometry.last_stamp
        result = self.odometry.add(stamp, pose)
        if arrival is not None and math.isfinite(arrival):
            if result == "ok" and last is not None:
                self._odom_period.add(stamp - last)
                if self._last_odom_arrival is not None:
                    self._odom_gap.add(max(0.0, arrival - self._last_odom_arrival))
            self._odom_offset.add(arrival - stamp)
            self._last_odom_arrival = float(arrival)
            self._waited_without_odometry = False
        if result != "backwards":
            return False
        self._forget_odometry_timing()  # offsets of the old timeline mean nothing now
        self._radar_offset.clear()
        if arrival is not None and math.isfinite(arrival):
            self._last_odom_arrival = float(arrival)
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
                self._radar_offset.clear()
                self._radar_period.clear()
                last_odom = self.odometry.last_stamp
                if last_odom is not None and last_odom > stamp + self.max_age:
                    self.odometry.clear()
                    self._forget_odometry_timing()
                self.resets += 1
                reset = True
        if self._pending:
            self.superseded += 1
            self._superseded_since_take += 1
        if self._last_radar_arrival is not None and not reset:
            self._radar_period.add(max(0.0, arrival - self._last_radar_arrival))
        self._last_radar_arrival = float(arrival)
        self._radar_offset.add(arrival - stamp)
        pose = None if self.use_odometry else np.eye(4)
        self._frames.append(RadarFrame(float(stamp), points, float(arrival), frame_id, pose, token))
        self._pending = True
        if self._anchor is None:  # a newer frame never restarts a running wait
            self._anchor = self._frames[-1]
        return reset

    def _pose(self, frame: RadarFrame, final: bool, tolerance: float) -> np.ndarray | None:
        """The frame's pose: cached once odometry covers its stamp; with ``final``, also
        extrapolated within ``tolerance`` (not cached, later odometry may do better)."""
        if frame.pose is not None:
            return frame.pose
        if self.odometry.covers(frame.stamp):
            frame.pose = self.odometry.pose_at(frame.stamp, tolerance)
            return frame.pose
        return self.odometry.pose_at(frame.stamp, tolerance) if final else None

    def _newest_known(self) -> bool:
        """The newest frame's pose is known without extrapolation."""
        return self._pose(self._frames[-1], final=False, tolerance=self.odom_tolerance) is not None

    def deadline(self) -> tuple[RadarFrame, float] | None:
        """``(frame, wait)``: the frame whose arrival the running odometry wait counts from,
        and the wait in seconds after it (the pending frame goes then, with or without a
        pose). None if nothing is pending."""
        if not self._pending:
            return None
        anchor = self._anchor or self._frames[-1]
        latency = self.odom_latency
        period = self._radar_period.value
        if period is not None and latency > period + self.odom_tolerance:
            wait = 0.0  # odometry never covers the newest frame before the next one comes
        else:
            wait = min(self.odom_tolerance + latency, self.max_age)
        # Odometry silent: wait only a quarter radar period (odometry that resumes together
        # with the radar, or is sent just after it), never a full tolerance per frame.
        grace = min(self.odom_tolerance, 0.25 * period) if period else self.odom_tolerance
        silent_from = self._silent_from()
        if silent_from is not None:  # odometry due by then, or it is silent
            wait = min(wait, max(grace, silent_from - anchor.arrival))
        return anchor, wait

    def wait_time(self, now: float) -> float | None:
        """Seconds until the pending frame stops waiting for odometry (0: ready now);
        None if nothing is pending."""
        due = self.deadline()
        if due is None:
            return None
        if self._newest_known():
            return 0.0
        anchor, wait = due
        return max(0.0, anchor.arrival + wait - now)

    def take(self, now: float) -> Batch | None:
        """The batch for the newest unprocessed frame, or None if nothing is ready yet."""
        due = self.deadline()
        if due is None:
            return None
        newest = self._frames[-1]
        anchor, wait = due
        timed_out = now >= anchor.arrival + wait
        limit = self.extrapolation_limit
        newest_pose = self._pose(newest, final=timed_out, tolerance=limit)
        if newest_pose is None and not timed_out:
            return None
        self._pending = False
        self._anchor = None
        superseded, self._superseded_since_take = self._superseded_since_take, 0
        waited = max(0.0, now - newest.arrival)
        if newest_pose is None:  # odometry missing: the newest frame goes alone
            if len(self.odometry) == 0:
                self._waited_without_odometry = True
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
            pose = self._pose(frame, final=True, tolerance=limit)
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
