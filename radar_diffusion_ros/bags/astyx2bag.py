"""Astyx HiRes2019's real drives as a rosbag2: the runs of :class:`AstyxDrives`, real stamps.

Each frame is stamped ``BASE_STAMP_NS`` plus its VLP-16 stamp (seconds past the hour), so
the steps of a run keep their recorded intervals (0.1-1 s). Runs are written in frame order,
each odometry in its own world (the run's first frame, as ``AstyxDrives.pose``): the node
never joins two runs as long as they lie more than its ``max_frame_age`` apart. That is not
always so in the data: a run cut at a refused step (registration, speed, Doppler) can begin
0.1 s after the previous one (Astyx 309-310, then 311), and the numbering is not always in
time order (379 lies 355 s before 378). Such a run is moved later, with every run after it,
to begin ``SEQUENCE_GAP_NS`` after the previous run's last frame; the summary says which and
by how much. Within a run nothing moves, so the node's buffer holds what ``AstyxDrives.history``
says (``evaluate --dataset ... --drives``).

``/radar/points`` carries x, y, z, RCS (the 6455's magnitude) and v_r, the raw radial
velocity folded at ``ASTYX_DOPPLER_AMBIGUITY``: no compensated field, so the node fits the
ego-motion itself, as it would on the live sensor; replay with its parameter
``doppler_ambiguity:=10.3936`` (128 x 0.0812 m/s), without which the fit sees wrapped
velocities as movers, and ``radar_height:=1.55`` (the Astyx mount). ``/odom`` precedes each
cloud at its stamp (mcap keeps that order), so the node knows the pose when the cloud comes.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from radar_diffusion_ros.bags.drive_topics import DriveWriter
from radar_diffusion_ros.bags.reader import typestore
from radar_diffusion_ros.bags.vod2bag import BASE_STAMP_NS, SEQUENCE_GAP_NS
from radar_diffusion_ros.bags.writing import AtomicBag
from radar_diffusion_ros.datasets.astyx import ASTYX_DOPPLER_AMBIGUITY
from radar_diffusion_ros.errors import DatasetError, InputError
from radar_diffusion_ros.topics import XYZ

__all__ = [
    "ASTYX_DOPPLER_AMBIGUITY",
    "ASTYX_RADAR_FIELDS",
    "AstyxConversion",
    "convert_astyx_to_bag",
    "drive_plan",
    "drive_runs",
    "place_runs",
]

# The node reads "RCS" as RCS and "v_r" (no "compensated" in it) as a raw Doppler.
ASTYX_RADAR_FIELDS = (*XYZ, "RCS", "v_r")
# A run closer than max_frame_age plus this to the previous one is moved: the node's float
# seconds near 1.6e9 s resolve 0.24 us, so a gap a hair over max_frame_age is no gap to it.
_MARGIN_NS = 1_000_000


@dataclass
class AstyxConversion:
    """What a conversion wrote: its runs (Astyx number of each first frame), each frame's
    stamp (ns) by Astyx number, and each run's shift from its real stamps (s, 0: none)."""

    out: Path
    runs: list[int]
    frames: int = 0
    messages: dict[str, int] = field(default_factory=dict)
    stamps: dict[int, int] = field(default_factory=dict)
    offsets: list[float] = field(default_factory=list)


def drive_runs(dataset: Any, run: int | None = None) -> list[list[int]]:
    """The runs of 2+ frames (indices) of ``dataset``; with ``run``, only the one whose first
    Astyx frame is number ``run``. InputError when there is none."""
    runs = [r for r in dataset.runs() if len(r) > 1]
    firsts = [dataset.numbers[r[0]] for r in runs]
    lo, hi = dataset.numbers[0], dataset.numbers[-1]
    if not runs:
        raise InputError(
            f"{dataset.root}: frames {lo}-{hi} hold no run of 2 or more frames (every frame "
            "is a snapshot of its own); select other frames"
        )
    if run is None:
        return runs
    if run not in firsts:
        raise InputError(
            f"--run {run}: no run of 2+ frames starts at frame {run} in frames {lo}-{hi}; "
            f"runs start at {', '.join(map(str, firsts))}"
        )
    return [runs[firsts.index(run)]]


def place_runs(
    stamps: Sequence[Sequence[float]], max_frame_age: float
) -> tuple[list[list[int]], list[float]]:
    """Header stamps (ns) of runs of frames stamped ``stamps`` (s, increasing within a run):
    ``BASE_STAMP_NS`` + the stamp, each run (with those after it) moved later where it would
    begin within ``max_frame_age`` of the previous run's end; and each run's shift (s)."""
    limit = round(max_frame_age * 1e9) + _MARGIN_NS
    out: list[list[int]] = []
    offsets: list[float] = []
    offset = 0
    for k, run in enumerate(stamps):
        ns = [BASE_STAMP_NS + round(float(t) * 1e9) for t in run]
        if any(b <= a for a, b in itertools.pairwise(ns)):
            raise DatasetError(f"run {k}: its frames' stamps do not increase ({list(run)})")
        if out and ns[0] + offset - out[-1][-1] <= limit:
            offset = out[-1][-1] + SEQUENCE_GAP_NS - ns[0]
        out.append([t + offset for t in ns])
        offsets.append(offset * 1e-9)
    return out, offsets


def drive_plan(
    dataset: Any, run: int | None = None
) -> tuple[list[list[int]], list[list[int]], list[float]]:
    """What a conversion of ``dataset`` (and ``run``) writes: its runs (indices), their
    frames' stamps (ns) and each run's shift (s); also what names a bag's frames later."""
    runs = drive_runs(dataset, run)
    stamps, offsets = place_runs(
        [[dataset.stamp(i) for i in r] for r in runs], dataset.settings.max_frame_age
    )
    return runs, stamps, offsets


def convert_astyx_to_bag(
    dataset: Any,
    out: str | Path,
    storage: str = "mcap",
    run: int | None = None,
    progress: bool = False,
) -> AstyxConversion:
    """Write the runs of 2+ frames of ``dataset`` (an :class:`AstyxDrives`; with ``run`` the
    one starting at that Astyx frame) to a rosbag2 at ``out``, which must not exist and
    appears only once complete. Raises InputError or DatasetError with the reason."""
    from tqdm import tqdm

    bag = AtomicBag(out, storage)
    runs, stamps, offsets = drive_plan(dataset, run)
    summary = AstyxConversion(
        out=bag.out, runs=[dataset.numbers[r[0]] for r in runs], offsets=offsets
    )
    ts = typestore()
    bar = tqdm(total=sum(map(len, runs)), desc="astyx2bag", unit="frame", disable=not progress)
    with bag as writer, bar:
        drive = DriveWriter(writer, ts)
        summary.messages = drive.messages
        for r, ns in zip(runs, stamps, strict=True):
            for i, stamp in zip(r, ns, strict=True):
                where = f"{dataset!r}: frame {dataset.numbers[i]}"
                drive.extrinsic(stamps[0][0], dataset.T_radar_lidar(i), where)
                radar = dataset.radar(i)[:, : len(ASTYX_RADAR_FIELDS)]
                pose = dataset.pose(i)
                drive.frame(stamp, radar, ASTYX_RADAR_FIELDS, dataset.lidar(i), pose, True)
                summary.stamps[dataset.numbers[i]] = stamp
                summary.frames += 1
                bar.update(1)
    return summary
