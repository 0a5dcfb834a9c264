"""Offline enhancement of a rosbag2: the input copied unchanged plus the node's output topic.

Each radar frame goes through ``RadarReplay`` (the node's FrameBuffer on the bag clock) and
the same ``Enhancer.enhance`` call the node makes; the result has the layout of the
``make_cloud`` message the node publishes, so a bag enhanced here and one recorded from the
node hold the same clouds for the frames both enhanced. The Enhancer re-seeds its sampler
with its ``seed`` on every call, so each frame's output depends only on its 5 frames and the
seed, not on what was enhanced before. The output bag is written inside a hidden temporary
folder beside OUT and renamed into place only when complete.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.bags.messages import cloud_message, header_message
from radar_diffusion_ros.bags.reader import (
    RadarReplay,
    deserialize,
    iter_messages,
    open_bag,
    topic_connections,
    typestore,
)
from radar_diffusion_ros.bags.writing import AtomicBag, copy_connection
from radar_diffusion_ros.core.frame_buffer import Batch
from radar_diffusion_ros.errors import DatasetError, InputError
from radar_diffusion_ros.runtime.ingest import NodeConfig
from radar_diffusion_ros.topics import (
    CLOUD_TYPE,
    ENHANCED_FIELDS,
    ENHANCED_TOPIC,
    ODOM_TOPIC,
    ODOM_TYPE,
    RADAR_TOPIC,
)

__all__ = ["ENHANCED_TOPIC", "EnhanceBagSummary", "enhance_bag", "enhanced_message"]


@dataclass
class EnhanceBagSummary:
    """What was written: messages copied and enhanced, frames left out and why."""

    out: Path
    copied: int = 0
    radar_messages: int = 0
    enhanced: int = 0
    without_pose: int = 0  # newest frame had no odometry within the tolerance: not enhanced
    rejected: int = 0  # the Enhancer refused the input (InputError)
    superseded: int = 0  # replaced by a newer frame before odometry arrived
    skipped: dict[str, int] = field(default_factory=dict)  # radar messages, by reason
    odom_skipped: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def fps(self) -> float:
        return self.enhanced / max(self.seconds, 1e-9)


def enhanced_message(ts: Any, points: np.ndarray, batch: Batch) -> bytes:
    """CDR bytes of what the node publishes for ``batch``: the ``make_cloud`` layout (float32
    x, y, z, value, confidence, ``topics.ENHANCED_FIELDS``: ``points`` is
    ``EnhancedFrame.with_confidence()``; unorganised, little-endian) under the newest radar
    frame's stamp and the frame id the node uses. Serialised by rosbags, which zeroes CDR
    padding (rclpy leaves it uninitialised), so the same seed gives the same bytes."""
    info = batch.newest.token
    header = header_message(ts, info.stamp_ns, batch.newest.frame_id)
    msg = cloud_message(ts, header, points, ENHANCED_FIELDS)
    return bytes(ts.serialize_cdr(msg, CLOUD_TYPE))


def enhance_bag(
    enhancer: Any,
    bag: str | Path,
    out: str | Path,
    radar_topic: str = RADAR_TOPIC,
    odom_topic: str | None = ODOM_TOPIC,
    enhanced_topic: str = ENHANCED_TOPIC,
    storage: str = "mcap",
    options: NodeConfig | None = None,
    warmup_runs: int = 2,
    progress: bool = False,
) -> EnhanceBagSummary:
    """Copy ``bag`` to ``out`` and add ``enhanced_topic``: one PointCloud2 per radar frame
    that has a pose, received at the bag time the node would have had the frame ready.

    ``odom_topic`` None runs without odometry (static radar, like ``use_odometry: false``).
    Raises DatasetError naming the bag/topic for a bad input; ``out`` must not exist and is
    never left half-written.
    """
    from tqdm import tqdm

    bag = Path(bag)
    target = AtomicBag(out, storage)
    out = target.out
    options = options or NodeConfig(
        num_frames=int(enhancer.num_frames), use_odometry=odom_topic is not None
    )
    ts = typestore()
    summary = EnhanceBagSummary(out=out)
    reader = open_bag(bag)
    try:
        radar_conns = topic_connections(reader, radar_topic, CLOUD_TYPE, bag)
        odom_conns = topic_connections(reader, odom_topic, ODOM_TYPE, bag) if odom_topic else []
        if any(c.topic == enhanced_topic for c in reader.connections):
            raise DatasetError(f"{bag}: already has {enhanced_topic}; enhance the original bag")
        radar_ids = {c.id for c in radar_conns}
        odom_ids = {c.id for c in odom_conns}
        replay = RadarReplay(options, compensate=bool(getattr(enhancer, "uses_attributes", True)))
        enhancer.warm_up(warmup_runs)

        with target as writer:
            conns = {c.id: copy_connection(writer, c, ts) for c in reader.connections}
            enhanced_conn = writer.add_connection(enhanced_topic, CLOUD_TYPE, typestore=ts)
            total = sum(c.msgcount for c in radar_conns)
            bar = tqdm(total=total, desc="enhance-bag", unit="frame", disable=not progress)
            t_start = time.perf_counter()

            def emit(ready: list[tuple[int, Batch]]) -> None:
                for when, batch in ready:
                    if not batch.newest_has_pose:
                        summary.without_pose += 1
                        continue
                    try:
                        res = enhancer.enhance(batch.clouds, batch.poses, options.mount_height)
                    except InputError:
                        summary.rejected += 1
                        continue
                    msg = enhanced_message(ts, res.with_confidence(), batch)
                    writer.write(enhanced_conn, when, msg)
                    summary.enhanced += 1
                    fps = summary.enhanced / max(time.perf_counter() - t_start, 1e-9)
                    bar.set_postfix(fps=f"{fps:.2f}")

            for conn, t, raw in iter_messages(reader, reader.connections, bag):
                emit(replay.advance(t))
                writer.write(conns[conn.id], t, raw)
                summary.copied += 1
                if conn.id in radar_ids:
                    summary.radar_messages += 1
                    emit(replay.radar(t, deserialize(ts, raw, conn, t, bag)))
                    bar.update(1)
                elif conn.id in odom_ids:
                    emit(replay.odometry(t, deserialize(ts, raw, conn, t, bag)))
            emit(replay.finish())
            bar.close()
            summary.seconds = time.perf_counter() - t_start
            if summary.radar_messages == 0:  # inside: the partial bag is discarded
                raise DatasetError(f"{bag}: topic {radar_topic} has no messages")
    finally:
        reader.close()
    summary.superseded = replay.buffer.superseded
    summary.skipped = dict(replay.skipped)
    summary.odom_skipped = dict(replay.odom_skipped)
    return summary
