"""A recording of the live node and the bag it was fed, as one bag that `evaluate --bag` scores.

A recording holds what came over DDS: the node's clouds and whatever was played. /tf_static
cannot be played where tf2_msgs has no Python messages (the ``ros`` extra installs none), and
the LiDAR, odometry and radar are the fed bag's anyway, so :func:`merge_recording` copies the
fed bag unchanged and adds the recorded topics, each message received at its header stamp:
the node stamps a cloud with its radar frame's stamp, while the recording's receive times are
wall-clock times of the replay, on another clock than the bag's.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from radar_diffusion_ros.bags.reader import deserialize, iter_messages, open_bag, typestore
from radar_diffusion_ros.bags.writing import AtomicBag, copy_connection
from radar_diffusion_ros.errors import DatasetError
from radar_diffusion_ros.topics import ENHANCED_TOPIC

__all__ = ["merge_recording"]


def merge_recording(
    bag: str | Path,
    recording: str | Path,
    out: str | Path,
    topics: Sequence[str] = (ENHANCED_TOPIC,),
    storage: str = "mcap",
) -> Path:
    """Write ``bag`` plus ``topics`` of ``recording`` (messages with a header) to ``out``,
    which must not exist and appears only once complete. DatasetError when the recording
    lacks a topic or the bag has one already."""
    bag, recording = Path(bag), Path(recording)
    target = AtomicBag(out, storage)
    ts = typestore()
    src = open_bag(bag)
    try:
        rec = open_bag(recording)
        try:
            added = [c for c in rec.connections if c.topic in topics]
            missing = sorted(set(topics) - {c.topic for c in added})
            if missing:
                raise DatasetError(f"{recording}: no topic {', '.join(missing)}")
            clash = sorted({c.topic for c in src.connections} & set(topics))
            if clash:
                raise DatasetError(f"{bag}: already has {', '.join(clash)}")
            with target as writer:
                copied = {c.id: copy_connection(writer, c, ts) for c in src.connections}
                recorded = {c.id: copy_connection(writer, c, ts) for c in added}
                for c, t, raw in iter_messages(src, src.connections, bag):
                    writer.write(copied[c.id], t, raw)
                for c, t, raw in iter_messages(rec, added, recording):
                    header = getattr(deserialize(ts, raw, c, t, recording), "header", None)
                    if header is None:
                        raise DatasetError(f"{recording}: {c.topic} has no header to stamp by")
                    when = header.stamp.sec * 1_000_000_000 + header.stamp.nanosec
                    writer.write(recorded[c.id], when, raw)
        finally:
            rec.close()
    finally:
        src.close()
    return target.out
