"""Reading rosbag2 files for the offline tools, and the node's input side replayed on a bag.

``RadarReplay`` feeds each message to the same ``ingest.Ingest`` the node's callbacks call
(parsing, checks, skip reasons, extrinsic, FrameBuffer), and takes batches as the node's
worker does, but on the bag's clock instead of wall time, so ``enhance-bag`` and
``evaluate --bag`` aggregate exactly the frames and poses the node would:

- a radar message's "arrival" is its bag receive time; it is taken as soon as odometry covers
  its stamp (or at once when it already does), as the node's worker does when notified;
- if no odometry covers it within ``odom_tolerance`` seconds of bag time, it is taken at
  that moment with the pose the buffer extrapolates (or alone, flagged, without one);
- the node never falls behind here (no frame is dropped for being slow): offline there is
  no deadline, so every radar frame is taken unless a newer one replaces it first.

Message conversions reuse the node's helpers on rosbags' messages (same field names), which
needs the ROS 2 Jazzy Python messages (the ``ros`` extra or an apt install).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from radar_diffusion_ros.core.frame_buffer import Batch
from radar_diffusion_ros.core.geometry import invert
from radar_diffusion_ros.errors import DatasetError
from radar_diffusion_ros.runtime.ingest import Ingest, NodeConfig
from radar_diffusion_ros.runtime.message_fields import pose_to_matrix, read_points
from radar_diffusion_ros.topics import CLOUD_TYPE, DIAGNOSTICS_TOPIC, ODOM_TYPE, TF_TYPE, XYZ

__all__ = [
    "CLOUD_TYPE",
    "ODOM_TYPE",
    "TF_TYPE",
    "FrameInfo",
    "RadarReplay",
    "cloud_points",
    "deserialize",
    "iter_messages",
    "last_diagnostics",
    "open_bag",
    "static_transform",
    "topic_connections",
    "typestore",
]


def typestore() -> Any:
    """The Jazzy typestore (the one vod2bag writes with)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def open_bag(path: str | Path) -> Any:
    """An open rosbags rosbag2 Reader; DatasetError naming ``path`` when it is not a bag."""
    from rosbags.rosbag2 import Reader

    path = Path(path)
    if not path.exists():
        raise DatasetError(f"{path}: no such bag")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # rosbags raises ReaderError, yaml and sqlite errors
        raise DatasetError(f"{path}: not a readable rosbag2: {exc}") from exc
    return reader


def topic_connections(reader: Any, topic: str, msgtype: str, path: str | Path) -> list[Any]:
    """Connections of ``topic``; DatasetError when it is absent or of another type."""
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
        raise DatasetError(f"{path}: topic {topic} not in the bag (topics: {have})")
    wrong = sorted({c.msgtype for c in conns if c.msgtype != msgtype})
    if wrong:
        raise DatasetError(f"{path}: topic {topic} has type {', '.join(wrong)}, expected {msgtype}")
    return conns


def iter_messages(
    reader: Any,
    connections: Sequence[Any],
    path: str | Path,
    start: int | None = None,
    stop: int | None = None,
) -> Iterator[tuple[Any, int, bytes]]:
    """(connection, receive time ns, raw CDR) in time order; storage failures become a
    DatasetError naming the bag (errors of the caller's own code pass through)."""
    it = reader.messages(connections=list(connections), start=start, stop=stop)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except Exception as exc:  # corrupt mcap chunk, broken sqlite page, ...
            raise DatasetError(f"{path}: cannot read messages: {exc}") from exc
        yield item


def deserialize(ts: Any, raw: bytes, conn: Any, t_ns: int, path: str | Path) -> Any:
    """CDR -> rosbags message; DatasetError naming the topic and time of a corrupt one."""
    try:
        return ts.deserialize_cdr(raw, conn.msgtype)
    except Exception as exc:
        raise DatasetError(
            f"{path}: corrupt {conn.msgtype} message on {conn.topic} at t={t_ns} ns: "
            f"{type(exc).__name__}: {exc}"
        ) from exc


def cloud_points(msg: Any, fields: Sequence[str]) -> np.ndarray:
    """(N, len(fields)) float32 of a PointCloud2; fields the cloud lacks are zero-filled
    (e.g. a LiDAR without reflectance), x, y, z are required; invalid points are dropped."""
    have = {f.name for f in msg.fields}
    present = [f for f in fields if f in have or f in XYZ]
    pts = read_points(msg, fields=present)
    if len(present) == len(fields):
        return pts
    out = np.zeros((pts.shape[0], len(fields)), dtype=np.float32)
    for k, name in enumerate(present):
        out[:, list(fields).index(name)] = pts[:, k]
    return out


def _transform_matrix(transform: Any) -> np.ndarray:
    """geometry_msgs/Transform -> 4x4, through the node's pose conversion (same checks)."""
    pose = SimpleNamespace(position=transform.translation, orientation=transform.rotation)
    return pose_to_matrix(pose)


def static_transform(
    tf_messages: Sequence[Any], target: str, source: str, path: str | Path
) -> np.ndarray:
    """T_target_source (maps ``source`` points into ``target``) from /tf_static messages:
    a direct parent -> child transform or its inverse; identity when the frames agree."""
    if target == source:
        return np.eye(4)
    for msg in tf_messages:
        for tr in msg.transforms:
            if tr.header.frame_id == target and tr.child_frame_id == source:
                return _transform_matrix(tr.transform)
            if tr.header.frame_id == source and tr.child_frame_id == target:
                return invert(_transform_matrix(tr.transform))
    raise DatasetError(f"{path}: /tf_static has no transform between {target!r} and {source!r}")


@dataclass(frozen=True)
class FrameInfo:
    """What the replay keeps of a radar message (the ``token`` of its RadarFrame)."""

    index: int  # order among the radar frames accepted into the buffer
    sec: int
    nanosec: int
    log_time: int  # bag receive time, ns

    @property
    def stamp_ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nanosec


class RadarReplay:
    """Radar and odometry messages in, the node's Batches out, on the bag clock.

    Call ``advance(t)`` before every message (any topic) at receive time ``t``, then
    ``radar``/``odometry`` for the ones of those topics, and ``finish()`` at the end; each
    returns the ``(ready time ns, Batch)`` pairs that became ready, oldest first.
    ``compensate`` as for :class:`Ingest` (False: no ego-motion fit of a raw Doppler).
    """

    def __init__(self, options: NodeConfig | None = None, compensate: bool = True) -> None:
        self.ingest = Ingest(options, compensate=compensate)
        self.options = self.ingest.config
        self.buffer = self.ingest.buffer
        self.skipped = self.ingest.skipped  # radar messages, by the node's reasons
        self.odom_skipped = self.ingest.odom_skipped
        self._t0: int | None = None
        self._arrival_ns = 0  # receive time of the pending (newest) frame

    @property
    def accepted(self) -> int:
        return self.ingest.accepted

    @property
    def nonfinite_points(self) -> int:
        return self.ingest.nonfinite_points

    def _clock(self, t_ns: int) -> float:
        """Seconds since the first message: the buffer's ``arrival`` clock (small numbers,
        so float seconds stay exact to the nanosecond)."""
        if self._t0 is None:
            self._t0 = int(t_ns)
        return (int(t_ns) - self._t0) * 1e-9

    def _deadline_ns(self) -> int | None:
        """Bag time (ns) at which the pending frame stops waiting for odometry: the buffer's
        wait (``FrameBuffer.deadline``) counted from its frame's receive time, in integer
        nanoseconds so no float rounding of the clock changes which frames are aggregated."""
        due = self.buffer.deadline()
        if due is None:
            return None
        frame, wait = due
        return int(frame.token.log_time) + round(wait * 1e9)

    def _ready(self, t_ns: int, final: bool = False) -> list[tuple[int, Batch]]:
        """The pending frame if it is ready at bag time ``t_ns``. Time-outs are decided here;
        ``take`` then gets +inf (timed out) or -inf (only if the pose is known)."""
        deadline = self._deadline_ns()
        if deadline is None:
            return []
        timed_out = final or t_ns >= deadline
        batch = self.buffer.take(math.inf if timed_out else -math.inf)
        if batch is None:
            return []
        when = max(deadline, self._arrival_ns) if timed_out else t_ns
        return [(int(when), batch)]

    def advance(self, t_ns: int) -> list[tuple[int, Batch]]:
        """Bag time moved to ``t_ns``: a pending frame whose odometry wait ran out is taken."""
        self._clock(t_ns)
        deadline = self._deadline_ns()
        if deadline is not None and t_ns >= deadline:
            return self._ready(t_ns)
        return []

    def radar(self, t_ns: int, msg: Any) -> list[tuple[int, Batch]]:
        """A radar PointCloud2 received at ``t_ns`` (what the node's radar callback does)."""
        stamp = msg.header.stamp
        info = FrameInfo(self.accepted, int(stamp.sec), int(stamp.nanosec), int(t_ns))
        if not self.ingest.radar(msg, self._clock(t_ns), info).accepted:
            return []
        self._arrival_ns = int(t_ns)
        return self._ready(t_ns)

    def odometry(self, t_ns: int, msg: Any) -> list[tuple[int, Batch]]:
        """A nav_msgs/Odometry received at ``t_ns`` (the node's odometry callback)."""
        if not self.ingest.odometry(msg, self._clock(t_ns)).accepted:
            return []
        return self._ready(t_ns)

    def finish(self) -> list[tuple[int, Batch]]:
        """End of the bag: a frame still waiting for odometry is taken as if timed out."""
        deadline = self._deadline_ns()
        return [] if deadline is None else self._ready(deadline, final=True)


def last_diagnostics(bag: str | Path, name_prefix: str = "radar_enhancer") -> dict[str, str]:
    """Key-values of the last /diagnostics status of the node in a recorded bag ({} if none)."""
    from rosbags.highlevel import AnyReader

    values: dict[str, str] = {}
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic == DIAGNOSTICS_TOPIC]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            for status in msg.status:
                if status.name.startswith(name_prefix):
                    values = {kv.key: kv.value for kv in status.values}
    return values
