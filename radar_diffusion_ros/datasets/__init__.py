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
) -> Dataset:
    """The reader for ``root`` (detected), restricted to ``frames`` (``(A, B)`` or ``"A:B"``).

    ``radar_height`` overrides the dataset's mount height (m above the ground).
    """
    if isinstance(frames, str):
        frames = parse_frames(frames)
    kind = dataset_kind(root)
    if kind == "astyx":
        from radar_diffusion_ros.datasets.astyx import ASTYX_RADAR_HEIGHT, AstyxDataset

        if split is not None:
            raise InputError("Astyx HiRes2019 has no split files: select frames with --frames")
        height = ASTYX_RADAR_HEIGHT if radar_height is None else radar_height
        return AstyxDataset(root, frames=frames, with_lidar=with_lidar, radar_height=height)
    from radar_diffusion_ros.datasets.vod import VoDDataset

    return VoDDataset(
        root, split=split, frames=frames, with_lidar=with_lidar, radar_height=radar_height
    )
