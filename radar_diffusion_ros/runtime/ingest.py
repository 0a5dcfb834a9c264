"""The enhancer's input side, once: radar and odometry messages in, a pose-aligned buffer out.

``Ingest`` is what the ``radar_enhancer`` node does with each message it receives, and what
``enhance-bag`` / ``evaluate --bag`` do with each message of a bag (``bags.reader
.RadarReplay``), so both aggregate the same frames with the same poses by construction:

- a radar PointCloud2 is parsed (at most ``max_points``), points with a NaN/Inf coordinate
  are dropped and counted, an empty cloud or a repeated stamp is skipped with a reason;
  its RCS and Doppler are read from the first of ``rcs_fields`` / ``doppler_fields`` it has
  (a raw radial velocity is ego-motion-compensated here, once per scan, with the velocity
  fitted from its static points), so each buffered cloud is in the View-of-Delft layout
  x, y, z, RCS, v_r, v_r_compensated (NaN: unknown);
- an odometry message is checked against ``odom_frame``/``base_frame``, its pose converted
  (zero quaternions and NaNs skipped with a reason) and composed with the radar extrinsic
  ``radar_to_base``, giving T_odom_radar;
- both go into one ``FrameBuffer``; when to ``take`` a batch is the caller's clock (wall time
  in the node, bag time offline).

Pure: no rclpy and no threads. The message conversions work on rclpy messages and on
rosbags' deserialised ones alike (same field names). ``NodeConfig`` is the typed form of the
node parameters that shape the input, with the node's defaults.
"""

from __future__ import annotations

import contextlib
import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from radar_diffusion_ros.core.attributes import compensate_doppler, ego_velocity_from_doppler
from radar_diffusion_ros.core.frame_buffer import FrameBuffer
from radar_diffusion_ros.core.geometry import pose_from_xyzrpy
from radar_diffusion_ros.errors import ConfigError, InputError
from radar_diffusion_ros.runtime.message_fields import (
    MessageError,
    pose_to_matrix,
    read_radar_points,
    stamp_to_sec,
)
from radar_diffusion_ros.topics import DOPPLER_FIELD_NAMES, RCS_FIELD_NAMES

__all__ = ["Ingest", "IngestResult", "NodeConfig"]


@dataclass(frozen=True)
class NodeConfig:
    """The node parameters that decide which frames and poses are aggregated (the ROS
    parameters of the same names; these defaults are the node's)."""

    num_frames: int = 5
    odom_tolerance: float = 0.1
    max_frame_age: float = 1.0
    use_odometry: bool = True
    max_points: int = 200000
    radar_frame: str = ""
    odom_frame: str = ""
    base_frame: str = ""
    radar_to_base: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # The radar's height above the ground (m), for models with a ground-referenced BEV
    # window (bev.z_reference: ground); 0: the mount the model was made for (bev.radar_height).
    radar_height: float = 0.0
    # PointCloud2 fields read as RCS and as Doppler, the first one present (common driver
    # names); a name with "compensated" in it is taken as already ego-motion-compensated.
    rcs_fields: tuple[str, ...] = RCS_FIELD_NAMES
    doppler_fields: tuple[str, ...] = DOPPLER_FIELD_NAMES
    # The radar's unambiguous radial-velocity interval (m/s) when its Doppler wraps around
    # (e.g. 10.39 for the Astyx 6455); 0: it does not.
    doppler_ambiguity: float = 0.0

    def __post_init__(self) -> None:
        for key in ("odom_tolerance", "max_frame_age"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"parameter {key} must be a finite number >= 0, got {value}")
        if self.max_frame_age <= 0:
            raise ConfigError(f"parameter max_frame_age must be > 0, got {self.max_frame_age}")
        if self.max_points < 1:
            raise ConfigError(f"parameter max_points must be >= 1, got {self.max_points}")
        if self.num_frames < 1:
            raise ConfigError(f"parameter num_frames must be >= 1, got {self.num_frames}")
        if not (math.isfinite(self.doppler_ambiguity) and self.doppler_ambiguity >= 0):
            raise ConfigError(
                f"parameter doppler_ambiguity must be a finite number >= 0 (m/s), "
                f"got {self.doppler_ambiguity}"
            )
        for key in ("rcs_fields", "doppler_fields"):
            names = tuple(str(n) for n in getattr(self, key))
            if not all(names):
                raise ConfigError(f"parameter {key} has an empty field name: {list(names)}")
            object.__setattr__(self, key, names)
        if not (math.isfinite(self.radar_height) and self.radar_height >= 0):
            raise ConfigError(
                f"parameter radar_height must be a finite number >= 0 (m), got {self.radar_height}"
            )
        vals = tuple(float(v) for v in self.radar_to_base)
        if len(vals) != 6 or not all(math.isfinite(v) for v in vals):
            raise ConfigError(
                f"parameter radar_to_base must be 6 finite numbers (x y z roll pitch yaw), "
                f"got {list(self.radar_to_base)}"
            )
        object.__setattr__(self, "radar_to_base", vals)

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> NodeConfig:
        """The fields present in ``params`` (e.g. every node parameter); others default."""
        return cls(**{f.name: params[f.name] for f in fields(cls) if f.name in params})

    @property
    def mount_height(self) -> float | None:
        """``radar_height`` as the Enhancer takes it (None: the model's own mount)."""
        return float(self.radar_height) if self.radar_height > 0 else None

    @property
    def T_base_radar(self) -> np.ndarray:
        """4x4 pose of the radar in the base frame (``radar_to_base``)."""
        return pose_from_xyzrpy(*self.radar_to_base)


@dataclass(frozen=True)
class IngestResult:
    """What became of one message: accepted, or skipped with a ``reason`` (the diagnostics
    key) and a ``message`` for the log; ``reset`` when its stamp went backwards and the
    buffer was cleared."""

    accepted: bool
    reason: str = ""
    message: str = ""
    reset: bool = False


_IGNORED = IngestResult(False)


class Ingest:
    """Parse, check and buffer radar and odometry messages (see the module docstring).

    ``lock`` (any context manager, e.g. the node's ``threading.Condition``) is held while the
    buffer and the counters change, never while a cloud is parsed. ``compensate`` False
    leaves a raw Doppler uncompensated (no ego-motion fit): for models that do not read it.
    """

    def __init__(
        self, config: NodeConfig | None = None, lock: Any = None, compensate: bool = True
    ) -> None:
        self.config = c = config or NodeConfig()
        self.compensate = compensate
        self.T_base_radar = c.T_base_radar
        self.buffer = FrameBuffer(
            num_frames=c.num_frames,
            odom_tolerance=c.odom_tolerance,
            max_age=c.max_frame_age,
            use_odometry=c.use_odometry,
        )
        self.lock = lock if lock is not None else contextlib.nullcontext()
        self.radar_in = 0
        self.odom_in = 0
        self.accepted = 0  # radar frames that went into the buffer
        self.skipped: Counter[str] = Counter()  # radar messages, by reason
        self.odom_skipped: Counter[str] = Counter()
        self.nonfinite_points = 0
        self.rcs_field = ""  # the fields the newest cloud's attributes came from ("": none)
        self.doppler_field = ""
        self.doppler_fit_failed = 0  # raw-Doppler scans whose ego velocity could not be fitted

    def _skip(self, counter: Counter[str], reason: str, message: str) -> IngestResult:
        with self.lock:
            counter[reason] += 1
        return IngestResult(False, reason, message)

    def radar(self, msg: Any, arrival: float, token: object = None) -> IngestResult:
        """A radar PointCloud2 received at ``arrival`` (the caller's clock, seconds);
        ``token`` is handed back with the frame in its Batch (default: the header)."""
        with self.lock:
            self.radar_in += 1
        c = self.config
        try:
            raw, rcs_name, doppler_name = read_radar_points(
                msg, c.rcs_fields, c.doppler_fields, max_points=c.max_points
            )
        except MessageError as exc:
            return self._skip(self.skipped, exc.reason, f"radar cloud: {exc}")
        except Exception as exc:  # never let a malformed message stop the caller
            return self._skip(self.skipped, "unreadable", f"radar cloud: {exc!r}")
        finite = np.isfinite(raw[:, :3]).all(axis=1)
        dropped = int((~finite).sum())
        if dropped:
            raw = raw[finite]
        pts, fit_failed = self._vod_layout(raw, doppler_name)
        stamp = stamp_to_sec(msg.header.stamp)
        frame_id = self.config.radar_frame or msg.header.frame_id
        with self.lock:
            self.nonfinite_points += dropped
            self.rcs_field, self.doppler_field = rcs_name, doppler_name
            self.doppler_fit_failed += fit_failed
            if pts.shape[0] == 0:
                self.skipped["empty"] += 1
                return IngestResult(False, "empty", "radar cloud has no finite points")
            try:
                reset = self.buffer.add_radar(
                    stamp, pts, arrival, frame_id, msg.header if token is None else token
                )
            except InputError as exc:
                self.skipped["repeated_stamp"] += 1
                return IngestResult(False, "repeated_stamp", f"radar cloud: {exc}")
            self.accepted += 1
        return IngestResult(True, reset=bool(reset))

    def _vod_layout(self, raw: np.ndarray, doppler_name: str) -> tuple[np.ndarray, int]:
        """(N, 5) x, y, z, RCS, v -> (N, 6) x, y, z, RCS, v_r, v_r_compensated, and 1 when a
        raw Doppler's ego velocity could not be fitted (its compensated column stays NaN)."""
        raw[:, 3:][~np.isfinite(raw[:, 3:])] = np.nan  # an Inf attribute is unknown too
        pts = np.full((len(raw), 6), np.nan, np.float32)
        pts[:, :4] = raw[:, :4]
        if not doppler_name or len(raw) == 0:
            return pts, 0
        if "compensated" in doppler_name:
            pts[:, 5] = raw[:, 4]
            return pts, 0
        pts[:, 4] = raw[:, 4]
        if not self.compensate:
            return pts, 0
        amb = self.config.doppler_ambiguity
        ego = ego_velocity_from_doppler(raw[:, :3], raw[:, 4], amb)
        if ego is None:
            return pts, 1
        pts[:, 5] = compensate_doppler(raw[:, :3], raw[:, 4], ego, amb)
        return pts, 0

    def odometry(self, msg: Any, arrival: float | None = None) -> IngestResult:
        """A nav_msgs/Odometry of the base frame received at ``arrival`` (the caller's clock,
        as for radar; it lets the buffer learn the odometry's latency and notice an outage);
        ignored with ``use_odometry`` false."""
        c = self.config
        if not c.use_odometry:
            return _IGNORED
        with self.lock:
            self.odom_in += 1
        if c.odom_frame and msg.header.frame_id != c.odom_frame:
            return self._skip(
                self.odom_skipped,
                "wrong_frame",
                f"odometry frame_id {msg.header.frame_id!r}, expected {c.odom_frame!r}",
            )
        if c.base_frame and msg.child_frame_id != c.base_frame:
            return self._skip(
                self.odom_skipped,
                "wrong_child_frame",
                f"odometry child_frame_id {msg.child_frame_id!r}, expected {c.base_frame!r}",
            )
        try:
            T_odom_base = pose_to_matrix(msg.pose.pose)
        except MessageError as exc:
            return self._skip(self.odom_skipped, exc.reason, str(exc))
        stamp = stamp_to_sec(msg.header.stamp)
        with self.lock:
            try:
                reset = self.buffer.add_odometry(stamp, T_odom_base @ self.T_base_radar, arrival)
            except InputError as exc:
                self.odom_skipped["invalid"] += 1
                return IngestResult(False, "invalid", f"odometry: {exc}")
        return IngestResult(True, reset=bool(reset))
