"""A rosbag2 as a Dataset (datasets/base.py), so the folder evaluation runs on bags unchanged.

Frames are the radar messages the node would accept, in order. The history of a frame is
exactly the batch the node's frame buffer hands out for it (``RadarReplay``), not a
sequence rule of our own, so "raw 5-frame radar" here is what ``enhance-bag`` and the node
fed the model. LiDAR is matched to each radar frame by header stamp (nearest within a
tolerance) and read lazily; the LiDAR -> radar extrinsic comes from /tf_static. Clouds of an
enhanced topic are matched by exact stamp (the node stamps its output with the radar stamp).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.bags.reader import (
    FrameInfo,
    RadarReplay,
    cloud_points,
    deserialize,
    iter_messages,
    open_bag,
    static_transform,
    topic_connections,
    typestore,
)
from radar_diffusion_ros.core.frame_buffer import Batch
from radar_diffusion_ros.datasets.base import Frame, check_index
from radar_diffusion_ros.errors import DatasetError
from radar_diffusion_ros.runtime.ingest import NodeConfig
from radar_diffusion_ros.topics import (
    CLOUD_TYPE,
    ENHANCED_FIELDS,
    LIDAR_FIELDS,
    LIDAR_TOPIC,
    ODOM_TOPIC,
    ODOM_TYPE,
    RADAR_TOPIC,
    TF_STATIC_TOPIC,
    TF_TYPE,
)

__all__ = ["BagDataset", "frame_name"]


def frame_name(sec: int, nanosec: int) -> str:
    """Frame id of a bag frame: its header stamp, ``sec.nanosec`` (sorts like time)."""
    return f"{sec}.{nanosec:09d}"


class BagDataset:
    """Radar frames of a bag with the node's histories, matched LiDAR and enhanced clouds.

    ``dataset[i].pose`` is None for frames the node would not enhance (no odometry within
    its tolerance, or replaced by a newer frame first), so the evaluation skips them;
    ``pose(j)`` is the pose a history used for frame j. Use as a context manager (or call
    ``close``): LiDAR clouds are read from the open bag when a frame is requested.
    ``enhanced_topic`` is read from ``bag``, or from ``enhanced_bag`` when given (e.g. a
    recording of the live node, scored against the bag it was fed).
    """

    def __init__(
        self,
        bag: str | Path,
        radar_topic: str = RADAR_TOPIC,
        lidar_topic: str | None = LIDAR_TOPIC,
        odom_topic: str | None = ODOM_TOPIC,
        enhanced_topic: str | None = None,
        enhanced_bag: str | Path | None = None,
        options: NodeConfig | None = None,
        lidar_tolerance: float = 0.05,
        progress: bool = False,
    ) -> None:
        from tqdm import tqdm

        self.path = Path(bag)
        self.options = options or NodeConfig(use_odometry=odom_topic is not None)
        self._ts = typestore()
        self._reader = open_bag(self.path)
        try:
            r, path = self._reader, self.path
            radar = topic_connections(r, radar_topic, CLOUD_TYPE, path)
            odom = topic_connections(r, odom_topic, ODOM_TYPE, path) if odom_topic else []
            lidar = topic_connections(r, lidar_topic, CLOUD_TYPE, path) if lidar_topic else []
            own_enhanced = enhanced_topic and enhanced_bag is None
            enhanced = (
                topic_connections(r, enhanced_topic, CLOUD_TYPE, path) if own_enhanced else []
            )
            tf = [c for c in r.connections if c.topic == TF_STATIC_TOPIC and c.msgtype == TF_TYPE]
            kind = {
                c.id: k
                for k, cs in (
                    ("radar", radar),
                    ("odom", odom),
                    ("lidar", lidar),
                    ("enhanced", enhanced),
                    ("tf", tf),
                )
                for c in cs
            }

            replay = RadarReplay(self.options)
            self._infos: list[FrameInfo] = []
            self._frame_ids: list[str] = []
            self._clouds: list[np.ndarray] = []
            self._radar_frames: list[str] = []
            self._poses: list[np.ndarray | None] = []
            self._taken: list[bool] = []
            self._history: dict[int, list[int]] = {}
            self.pose_conflicts = 0  # frames given different poses by different batches
            self._by_stamp: dict[float, int] = {}
            lidar_index: list[tuple[int, int, Any, str]] = []  # stamp ns, log time, conn, frame
            tf_msgs: list[Any] = []
            self._enhanced: dict[int, np.ndarray] = {}

            def take(ready: list[tuple[int, Batch]]) -> None:
                for _, batch in ready:
                    self._add_batch(batch)

            conns = radar + odom + lidar + enhanced + tf
            total = sum(c.msgcount for c in radar)
            bar = tqdm(total=total, desc="read bag", unit="frame", disable=not progress)
            for conn, t, raw in iter_messages(r, conns, path):
                take(replay.advance(t))
                msg = deserialize(self._ts, raw, conn, t, path)
                k = kind[conn.id]
                if k == "radar":
                    before = replay.accepted
                    ready = replay.radar(t, msg)
                    if replay.accepted > before:
                        self._add_frame(replay.buffer.frames[-1])
                    take(ready)
                    bar.update(1)
                elif k == "odom":
                    take(replay.odometry(t, msg))
                elif k == "lidar":
                    s = msg.header.stamp
                    lidar_index.append((s.sec * 10**9 + s.nanosec, t, conn, msg.header.frame_id))
                elif k == "enhanced":
                    self._add_enhanced(msg)
                else:
                    tf_msgs.append(msg)
            take(replay.finish())
            bar.close()
            if not self._infos:
                raise DatasetError(f"{path}: no usable radar frame on {radar_topic}")
            if enhanced_topic and enhanced_bag is not None:
                self._read_enhanced(Path(enhanced_bag), enhanced_topic)
            self._match_lidar(lidar_index, tf_msgs, lidar_tolerance)
            breaks = [k > 0 and k - 1 not in self._history.get(k, []) for k in range(len(self))]
            self._sequences = np.cumsum(breaks, dtype=np.int64)
        except BaseException:
            self._reader.close()
            raise

    # -- construction ---------------------------------------------------------------------

    def _add_enhanced(self, msg: Any) -> None:
        s = msg.header.stamp
        pts = cloud_points(msg, ENHANCED_FIELDS)
        if "confidence" not in {f.name for f in msg.fields}:  # an older bag (x, y, z, value)
            pts[:, ENHANCED_FIELDS.index("confidence")] = np.nan  # unknown, not zero
        self._enhanced[s.sec * 10**9 + s.nanosec] = pts

    def _read_enhanced(self, bag: Path, topic: str) -> None:
        """The clouds of ``topic`` in another bag (a recording of the node), by stamp."""
        reader = open_bag(bag)
        try:
            conns = topic_connections(reader, topic, CLOUD_TYPE, bag)
            for conn, t, raw in iter_messages(reader, conns, bag):
                self._add_enhanced(deserialize(self._ts, raw, conn, t, bag))
        finally:
            reader.close()

    def _add_frame(self, frame: Any) -> None:
        info: FrameInfo = frame.token
        self._infos.append(info)
        self._frame_ids.append(frame_name(info.sec, info.nanosec))
        self._clouds.append(frame.points)
        self._radar_frames.append(frame.frame_id)
        self._poses.append(None)
        self._taken.append(False)
        # Stamps are unique among the frames a buffer holds (it resets when time goes back).
        self._by_stamp[frame.stamp] = info.index

    def _add_batch(self, batch: Batch) -> None:
        i = batch.newest.token.index
        if not batch.newest_has_pose:
            return
        hist = [self._by_stamp[s] for s in batch.stamps]
        for j, pose in zip(hist, batch.poses, strict=True):
            if self._poses[j] is None:
                self._poses[j] = pose
            elif not np.array_equal(self._poses[j], pose):
                self.pose_conflicts += 1
        self._history[i] = hist
        self._taken[i] = True

    def _match_lidar(
        self, index: list[tuple[int, int, Any, str]], tf_msgs: list[Any], tolerance: float
    ) -> None:
        """Nearest LiDAR scan by header stamp for every frame, and its extrinsic."""
        self._lidar: list[tuple[int, int, Any] | None] = [None] * len(self._infos)
        self._T: list[np.ndarray] = [np.eye(4)] * len(self._infos)
        if not index:
            return
        index.sort(key=lambda e: e[0])
        stamps = np.array([e[0] for e in index], dtype=np.int64)
        tol = round(tolerance * 1e9)
        extrinsics: dict[tuple[str, str], np.ndarray] = {}
        for i, info in enumerate(self._infos):
            s = info.stamp_ns
            k = int(np.searchsorted(stamps, s))
            near = [c for c in (k - 1, k) if 0 <= c < len(stamps)]
            best = min(near, key=lambda c: abs(int(stamps[c]) - s))
            if abs(int(stamps[best]) - s) > tol:
                continue
            stamp, log_time, conn, lidar_frame = index[best]
            key = (self._radar_frames[i], lidar_frame)
            if key not in extrinsics:
                extrinsics[key] = static_transform(tf_msgs, *key, self.path)
            self._lidar[i] = (stamp, log_time, conn)
            self._T[i] = extrinsics[key]

    # -- Dataset protocol -----------------------------------------------------------------

    def __len__(self) -> int:
        return len(self._infos)

    def _check(self, index: int) -> int:
        return check_index(index, len(self._infos), "bag of radar frames")

    def __getitem__(self, index: int) -> Frame:
        i = self._check(index)
        usable = self._taken[i]
        return Frame(
            frame_id=self._frame_ids[i],
            radar=self._clouds[i],
            lidar=self.lidar(i) if usable and self._lidar[i] is not None else None,
            T_radar_lidar=self._T[i].copy(),
            pose=self._poses[i] if usable else None,
            sequence=self.sequence(i),
            radar_height=self.options.mount_height,
        )

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self[i]

    def radar(self, index: int) -> np.ndarray:
        """(N, 3) float32: the finite x, y, z the node reads from the message."""
        return self._clouds[self._check(index)]

    def pose(self, index: int) -> np.ndarray | None:
        return self._poses[self._check(index)]

    def history(self, index: int, num_frames: int) -> list[int]:
        """The frames the node's buffer aggregated for ``index`` (oldest first), the last
        ``num_frames`` of them; ``[index]`` for a frame the node would not enhance."""
        i = self._check(index)
        if num_frames < 1:
            raise DatasetError(f"history: num_frames must be >= 1, got {num_frames}")
        return self._history.get(i, [i])[-num_frames:]

    def sequence(self, index: int) -> int:
        """Segment id: a new one starts at each frame not aggregated with its predecessor."""
        return int(self._sequences[self._check(index)])

    # -- bag extras -----------------------------------------------------------------------

    @property
    def frame_ids(self) -> list[str]:
        return list(self._frame_ids)

    @property
    def has_enhanced(self) -> bool:
        return bool(self._enhanced)

    def enhanced(self, index: int) -> np.ndarray | None:
        """(K, 5) x, y, z, value, confidence (``topics.ENHANCED_FIELDS``) of the enhanced
        cloud stamped like frame ``index``, or None. Clouds of older bags, which have only
        x, y, z, value, read with confidence NaN (unknown)."""
        return self._enhanced.get(self._infos[self._check(index)].stamp_ns)

    def lidar(self, index: int) -> np.ndarray | None:
        """(M, 4) x, y, z, reflectance of the matched LiDAR scan (its own frame), or None."""
        entry = self._lidar[self._check(index)]
        if entry is None:
            return None
        stamp, log_time, conn = entry
        for c, t, raw in iter_messages(self._reader, [conn], self.path, log_time, log_time + 1):
            msg = deserialize(self._ts, raw, c, t, self.path)
            s = msg.header.stamp
            if s.sec * 10**9 + s.nanosec == stamp:
                return cloud_points(msg, LIDAR_FIELDS)
        raise DatasetError(f"{self.path}: LiDAR message at t={log_time} ns vanished on re-read")

    def close(self) -> None:
        self._reader.close()

    def __enter__(self) -> BagDataset:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
