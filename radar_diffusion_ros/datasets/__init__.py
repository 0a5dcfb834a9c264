"""Dataset readers behind one protocol (:class:`~radar_diffusion_ros.datasets.base.Dataset`).

:func:`open_dataset` picks the reader from the folder's layout, so every command takes a
View-of-Delft-layout folder (the simulator writes that layout too) or an Astyx HiRes2019
folder as it is, without a conversion step.
"""

from __future__ import annotations

from pathlib import Path

from radar_diffusion_ros.datasets.base import Dataset
from radar_diffusion_ros.errors import DatasetError, InputError

__all__ = ["dataset_kind", "open_dataset", "parse_frames", "split_source"]


def parse_frames(text: str | None) -> tuple[int, int] | None:
    """``"A:B"`` -> (A, B): frame numbers A..B-1 (either side may be empty). None -> None."""
    if text is None or text == "":
        return None
    lo, sep, hi = str(text).partition(":")
    try:
        if not sep:
            raise ValueError
        start = int(lo) if lo.strip() else 0
        stop = int(hi) if hi.strip() else 10**12
    except ValueError:
        raise InputError(
            f"frames must be START:STOP (frame numbers, end exclusive), got {text!r}"
        ) from None
    if start < 0 or stop <= start:
        raise InputError(f"frames {text!r}: need 0 <= START < STOP")
    return start, stop


def split_source(source: str) -> tuple[str, tuple[int, int] | None]:
    """A data-list entry ``PATH`` or ``PATH#A:B`` (a frame range) -> (PATH, frames)."""
    path, sep, frames = str(source).partition("#")
    return path, parse_frames(frames) if sep else None


def dataset_kind(root: str | Path) -> str:
    """``astyx`` or ``vod`` from the folder's layout; DatasetError when it is neither."""
    from radar_diffusion_ros.datasets.astyx import is_astyx_root

    p = Path(root)
    if not p.is_dir():
        raise DatasetError(f"{p}: dataset folder not found")
    if is_astyx_root(p):
        return "astyx"
    if (p / "radar").is_dir():
        return "vod"
    raise DatasetError(
        f"{p}: neither a View-of-Delft layout (radar/training/...) nor an Astyx HiRes2019 "
        "folder (dataset.json, radar_6455/)"
    )


def open_dataset(
    root: str | Path,
    frames: tuple[int, int] | str | None = None,
    split: str | None = None,
    with_lidar: bool = True,
    radar_height: float | None = None,
    drives: bool = False,
    num_frames: int = 5,
) -> Dataset:
    """The reader for ``root`` (detected), restricted to ``frames`` (``(A, B)`` or ``"A:B"``).

    ``radar_height`` overrides the dataset's mount height (m above the ground). ``drives``:
    Astyx HiRes2019 as the drives it was recorded from (runs, LiDAR-odometry poses and the
    histories of a ``num_frames`` buffer, :class:`~.astyx_drives.AstyxDrives`) instead of
    single snapshots.
    """
    if isinstance(frames, str):
        frames = parse_frames(frames)
    kind = dataset_kind(root)
    if kind == "astyx":
        from radar_diffusion_ros.datasets.astyx import ASTYX_RADAR_HEIGHT, AstyxDataset

        if split is not None:
            raise InputError("Astyx HiRes2019 has no split files: select frames with --frames")
        height = ASTYX_RADAR_HEIGHT if radar_height is None else radar_height
        if drives:
            from radar_diffusion_ros.datasets.astyx_drives import AstyxDrives

            return AstyxDrives(
                root, frames=frames, with_lidar=with_lidar, radar_height=height,
                num_frames=num_frames, progress=True,
            )  # fmt: skip
        return AstyxDataset(root, frames=frames, with_lidar=with_lidar, radar_height=height)
    if drives:
        raise InputError("drives are read from Astyx HiRes2019 folders; a View-of-Delft "
                         "layout has its own poses and sequences")  # fmt: skip
    from radar_diffusion_ros.datasets.vod import VoDDataset

    return VoDDataset(
        root, split=split, frames=frames, with_lidar=with_lidar, radar_height=radar_height
    )
