"""View-of-Delft (or simulator output) to rosbag2, with rosbags and the Jazzy typestore.

VoD has no per-sensor timestamps, so frames are stamped at 10 Hz from their index in the
selection; each sequence break (``dataset.sequence`` changes) adds a gap of ``SEQUENCE_GAP_S``
so that a consumer differencing poses over time never sees invented motion across clips.
The bag is written under a hidden temporary name beside OUT and renamed only on success.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.bags.drive_topics import DriveWriter
from radar_diffusion_ros.bags.writing import AtomicBag
from radar_diffusion_ros.errors import DatasetError, InputError
from radar_diffusion_ros.topics import LIDAR_FIELDS, RADAR_FIELDS

__all__ = [
    "BASE_STAMP_NS",
    "FRAME_PERIOD_NS",
    "LIDAR_FIELDS",
    "RADAR_FIELDS",
    "SEQUENCE_GAP_NS",
    "ConversionSummary",
    "convert_vod_to_bag",
    "frame_stamps",
    "parse_frames",
]

FRAME_PERIOD_NS = 100_000_000  # 10 Hz
SEQUENCE_GAP_NS = 5_000_000_000  # added at each sequence break
BASE_STAMP_NS = 1_600_000_000 * 1_000_000_000  # fixed, so conversions are reproducible


@dataclass
class ConversionSummary:
    """What a conversion wrote (messages per topic) and which frames it skipped and why."""

    out: Path
    frames: int
    messages: dict[str, int] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)
    missing_pose: int = 0
    sequences: int = 0


def parse_frames(spec: str | None, n: int) -> range:
    """``A:B`` (Python slice semantics, either end optional) -> range of indices into n frames."""
    if spec is None:
        return range(n)
    a, sep, b = spec.partition(":")
    if not sep:
        raise InputError(f"--frames {spec!r}: expected A:B")
    try:
        start = int(a) if a.strip() else None
        stop = int(b) if b.strip() else None
    except ValueError as exc:
        raise InputError(f"--frames {spec!r}: A and B must be integers") from exc
    r = range(n)[slice(start, stop)]
    if not len(r):
        raise InputError(f"--frames {spec!r}: selects no frame of {n}")
    return r


def frame_stamps(sequences: np.ndarray) -> np.ndarray:
    """int64 ns stamps: 10 Hz by position, plus SEQUENCE_GAP_NS at each sequence change."""
    seq = np.asarray(sequences)
    breaks = np.concatenate([[0], np.cumsum(seq[1:] != seq[:-1])]).astype(np.int64)
    return (
        BASE_STAMP_NS
        + np.arange(seq.size, dtype=np.int64) * FRAME_PERIOD_NS
        + breaks * (SEQUENCE_GAP_NS)
    )


def convert_vod_to_bag(
    dataset: Any,
    out: str | Path,
    storage: str = "mcap",
    frames: range | None = None,
    skip_bad: bool = False,
    progress: bool = False,
    on_skip: Callable[[str], None] | None = None,
) -> ConversionSummary:
    """Write ``dataset`` (a VoDDataset) frames ``frames`` to a rosbag2 at ``out``.

    A frame whose files cannot be read raises the DatasetError naming the file, leaving no
    ``out``; with ``skip_bad`` it is left out (its stamp slot stays empty) and listed in the
    summary. ``out`` must not exist.
    """
    from rosbags.typesys import Stores, get_typestore
    from tqdm import tqdm

    bag = AtomicBag(out, storage)
    out = bag.out
    idx = range(len(dataset)) if frames is None else frames
    if not len(idx):
        raise InputError("no frames selected")
    ts = get_typestore(Stores.ROS2_JAZZY)
    seqs = np.array([dataset.sequence(i) for i in idx], dtype=np.int64)
    stamps = frame_stamps(seqs)
    summary = ConversionSummary(out=out, frames=0)
    summary.sequences = int(np.unique(seqs).size)
    with bag as writer:
        drive = DriveWriter(writer, ts)
        summary.messages = drive.messages
        bar = tqdm(idx, desc="vod2bag", unit="frame", disable=not progress)
        for k, i in enumerate(bar):
            try:
                radar = dataset.radar(i)
                lidar = dataset.lidar(i)
                T_radar_lidar = dataset.T_radar_lidar(i)
                pose = dataset.pose(i)
            except DatasetError as exc:
                if not skip_bad:
                    raise
                summary.skipped.append(str(exc))
                if on_skip is not None:
                    on_skip(str(exc))
                continue
            where = f"{dataset!r}: frame {dataset.frame_ids[i]}"
            drive.extrinsic(int(stamps[0]), T_radar_lidar, where)  # at the start: static
            drive.frame(int(stamps[k]), radar, RADAR_FIELDS, lidar, pose)
            if pose is None:
                summary.missing_pose += 1
            summary.frames += 1
        bar.close()
        if summary.frames == 0:  # raised inside: the partial bag is discarded
            raise DatasetError(f"{dataset.root}: every selected frame was bad; no bag written")
    return summary
