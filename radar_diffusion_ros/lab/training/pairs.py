"""BEV training pairs (radar input mu, LiDAR target x0) built once per dataset and cached.

The cache is one ``.npz`` per (dataset folder, BEV + ground config); its name carries a hash
of both, so changing the geometry never reuses stale pairs. It is written under a temporary
name and renamed, so an interrupted build leaves nothing that looks valid.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.bev import POINT_CHANNELS
from radar_diffusion_ros.datasets.base import Dataset
from radar_diffusion_ros.errors import DatasetError, InputError
from radar_diffusion_ros.io_utils import atomic_path
from radar_diffusion_ros.runtime.pipeline import lidar_bev, radar_inputs

__all__ = ["BEVPairs", "build_pairs", "load_or_build_pairs"]


class BEVPairs:
    """Stacked uint8 pairs: ``mu`` (N, H, W) radar BEVs and ``x0`` (N, H, W) LiDAR BEVs,
    ``radar_height`` (N,) the mount (m above the ground) each pair was rasterised for, and
    ``frames`` (N,) how many radar frames each ``mu`` aggregates (fewer than the buffer at the
    start of a clip, 1 for single-frame datasets; default 1), ``attrs`` (N, 4, H, W) uint8 the
    images of each ``mu``'s points, rows as ``core.bev.POINT_CHANNELS``
    (``runtime.pipeline.radar_inputs``; default zeros, unknown)."""

    def __init__(
        self,
        mu: np.ndarray,
        x0: np.ndarray,
        frame_ids: list[str],
        radar_height: np.ndarray | None = None,
        frames: np.ndarray | None = None,
        attrs: np.ndarray | None = None,
    ) -> None:
        if mu.shape != x0.shape or mu.ndim != 3 or len(frame_ids) != len(mu):
            raise DatasetError(f"inconsistent BEV pairs: mu {mu.shape}, x0 {x0.shape}")
        heights = np.zeros(len(mu)) if radar_height is None else np.asarray(radar_height)
        if heights.shape != (len(mu),):
            raise DatasetError(f"inconsistent BEV pairs: {heights.shape} mounts for {len(mu)}")
        counts = np.ones(len(mu)) if frames is None else np.asarray(frames)
        if counts.shape != (len(mu),) or (counts < 1).any():
            raise DatasetError(f"inconsistent BEV pairs: frame counts {counts} for {len(mu)}")
        rows = len(POINT_CHANNELS)
        if attrs is None:
            attrs = np.zeros((len(mu), rows, *mu.shape[1:]), np.uint8)
        if attrs.shape != (len(mu), rows, *mu.shape[1:]):
            raise DatasetError(f"inconsistent BEV pairs: attributes {attrs.shape}, mu {mu.shape}")
        self.mu, self.x0, self.frame_ids, self.attrs = mu, x0, frame_ids, attrs
        self.radar_height = heights.astype(np.float32)
        self.frames = counts.astype(np.int16)

    def __len__(self) -> int:
        return len(self.mu)

    @staticmethod
    def concat(parts: list[BEVPairs]) -> BEVPairs:
        return BEVPairs(
            np.concatenate([p.mu for p in parts]),
            np.concatenate([p.x0 for p in parts]),
            [f for p in parts for f in p.frame_ids],
            np.concatenate([p.radar_height for p in parts]),
            np.concatenate([p.frames for p in parts]),
            np.concatenate([p.attrs for p in parts]),
        )


def build_pairs(
    dataset: Dataset, cfg: Config, progress: bool = True, indices: list[int] | None = None
) -> BEVPairs:
    """Rasterise every frame (of ``indices``, default all) that has a LiDAR scan and a pose
    into a (mu, x0) pair."""
    from tqdm import tqdm

    mus, attrs, x0s, ids, mounts, counts = [], [], [], [], [], []
    todo = range(len(dataset)) if indices is None else indices
    for i in tqdm(todo, desc="BEV pairs", unit="frame", disable=not progress):
        hist = dataset.history(i, cfg.bev.num_frames)
        frame = dataset[i]
        if frame.lidar is None or frame.pose is None:
            continue
        clouds = [dataset.radar(j) for j in hist[:-1]] + [frame.radar]
        poses = [dataset.pose(j) for j in hist[:-1]] + [frame.pose]
        bev = cfg.bev.in_radar_frame(frame.radar_height)
        mu, attr = radar_inputs(clouds, poses, bev)
        mus.append(mu)
        attrs.append(attr)
        x0s.append(lidar_bev(frame.lidar, frame.T_radar_lidar, bev, cfg.ground))
        ids.append(frame.frame_id)
        mounts.append(cfg.bev.mount(frame.radar_height))
        counts.append(len(clouds))
    if not mus:
        raise DatasetError("no frame with both a LiDAR scan and a valid pose")
    return BEVPairs(
        np.stack(mus), np.stack(x0s), ids, np.array(mounts), np.array(counts), np.stack(attrs)
    )


def _cache_key(dataset: Dataset, source: str, cfg: Config) -> str:
    root = Path(getattr(dataset, "root", source))
    files = sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in (".bin", ".txt"))
    meta = {
        "bev": asdict(cfg.bev),
        "ground": asdict(cfg.ground),
        "source": source,
        "drives": getattr(getattr(dataset, "settings", None), "key", lambda: None)(),
        "frames": dataset.frame_ids if hasattr(dataset, "frame_ids") else len(dataset),
        "n": len(files),
        "mtime": max((f.stat().st_mtime_ns for f in files), default=0),
    }
    return hashlib.sha1(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:12]


def with_history(cfg: Config, frames: int, what: str) -> Config:
    """``cfg`` rasterising ``frames`` radar frames per sample, 1..``cfg.bev.num_frames``
    (InputError naming ``what`` otherwise)."""
    n = cfg.bev.num_frames
    if not 1 <= frames <= n:
        raise InputError(f"{what} must be 1..{n} (the model's bev.num_frames), got {frames}")
    return cfg if frames == n else replace(cfg, bev=replace(cfg.bev, num_frames=frames))


DRIVES = "drives"  # ``SOURCE@drives``: Astyx frames with 2+ in the node's buffer (real drives)


def split_history(source: str, cfg: Config) -> tuple[str, Config]:
    """``SOURCE@N`` -> (SOURCE, ``cfg`` with N radar frames per pair); no suffix (or
    ``@drives``, read by :func:`load_or_build_pairs`) -> ``cfg``."""
    spec, sep, n = source.rpartition("@")
    if not sep or "/" in n or n == DRIVES:  # an '@' inside the path itself is left alone
        return source, cfg
    what = f"{source}: the @N suffix"
    if not n.isdigit():
        raise InputError(f"{what} takes a frame count, got {n!r}")
    return spec, with_history(cfg, int(n), what)


def load_or_build_pairs(
    source: str | Path, cfg: Config, cache_dir: str | Path, split: str | None = None
) -> BEVPairs:
    """Pairs of a dataset folder (``PATH`` or ``PATH#A:B`` for frames A..B-1; a ``@N``
    suffix rasterises N radar frames per pair instead of ``bev.num_frames``, e.g. single
    snapshots with ``@1``; ``@drives``: an Astyx folder's frames with 2+ frames in the node's
    buffer, as the real drives hold them, ``datasets.astyx_drives``), from the cache when it
    matches, else built and cached."""
    from radar_diffusion_ros.datasets import open_dataset, split_source

    spec, cfg = split_history(str(source), cfg)
    drives = spec.endswith("@" + DRIVES)
    path, frames = split_source(spec.removesuffix("@" + DRIVES))
    dataset = open_dataset(path, frames=frames, split=split, drives=drives,
                           num_frames=cfg.bev.num_frames)  # fmt: skip
    # a drive's frames with a history: their single-frame pairs are the plain source's
    indices = None
    if drives:
        n = cfg.bev.num_frames
        indices = [i for i in range(len(dataset)) if len(dataset.history(i, n)) > 1]
    cache_dir = Path(cache_dir)
    key = _cache_key(dataset, str(source), cfg)
    tag = f"{frames[0]}-{frames[1]}" if frames else (split or "all")
    path_npz = cache_dir / f"{Path(path).resolve().name}-{tag}-{key}.npz"
    if path_npz.is_file():
        with np.load(path_npz) as z:
            # caches of earlier versions lack the images or some of their rows: built again
            if "attrs" in z and z["attrs"].shape[1] == len(POINT_CHANNELS):
                ids = [str(s) for s in z["frame_ids"]]
                return BEVPairs(z["mu"], z["x0"], ids, z["radar_height"], z["frames"], z["attrs"])
    pairs = build_pairs(dataset, cfg, indices=indices)
    with atomic_path(path_npz) as tmp:
        np.savez_compressed(
            tmp,
            mu=pairs.mu,
            x0=pairs.x0,
            frame_ids=np.array(pairs.frame_ids),
            radar_height=pairs.radar_height,
            frames=pairs.frames,
            attrs=pairs.attrs,
        )
    return pairs
