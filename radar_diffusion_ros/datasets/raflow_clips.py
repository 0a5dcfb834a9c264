"""Reader of RaFlow's saved View-of-Delft results (Toytiny/CMFlow): real radar sequences.

``checkpoints/raflow_cvpr/results/delft_N/K.json`` holds one scan pair each: ``pc1`` and
``pc2`` (3 x N lists: x, y, z in the VoD radar frame, x forward, y left, z up; only the
points that project into the camera image and lie within |z| <= 3 m, as CMFlow's
preprocessing keeps them) of consecutive frames, and ``pred_t``, the network's 4x4
estimate of the transform mapping ``pc1`` into the frame of ``pc2`` (not ground truth).
``K`` is a sample index over all clips; ``pc2`` of ``K`` is ``pc1`` of ``K + 1`` within a
clip, so a clip folder is one radar sequence without LiDAR or poses. VoD's terms apply:
use these for statistics only.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from radar_diffusion_ros.core.geometry import invert, is_valid_pose
from radar_diffusion_ros.errors import DatasetError

__all__ = ["RaflowClip", "read_raflow_clip", "read_raflow_clips"]


@dataclass(frozen=True)
class RaflowClip:
    """One clip as a radar sequence.

    ``frames``: (N, 3) float64 per scan, radar frame. ``pred_motions[i]``: T_prev_cur of
    frame i from RaFlow's ``pred_t`` (inverted: it maps frame i into frame i-1), None for
    the first frame and after a break (a missing sample index, or a ``pc2`` that is not the
    next sample's ``pc1``); ``breaks`` counts those.
    """

    name: str
    frames: list[np.ndarray]
    pred_motions: list[np.ndarray | None]
    breaks: int


def _cloud(data: dict, key: str, path: Path) -> np.ndarray:
    try:
        a = np.asarray(data[key], dtype=np.float64)
    except KeyError:
        raise DatasetError(f"{path}: key {key!r} missing") from None
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{path}: {key} is not a numeric array: {exc}") from exc
    if a.ndim != 2 or a.shape[0] != 3:
        raise DatasetError(f"{path}: {key} must be 3 x N (rows x, y, z), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DatasetError(f"{path}: {key} has non-finite values")
    return np.ascontiguousarray(a.T)


def _pred_t(data: dict, path: Path) -> np.ndarray:
    """``pred_t`` as a 4x4 rigid transform; a 3-vector or 3x4 is accepted too."""
    try:
        a = np.asarray(data["pred_t"], dtype=np.float64)
    except KeyError:
        raise DatasetError(f"{path}: key 'pred_t' missing") from None
    except (TypeError, ValueError) as exc:
        raise DatasetError(f"{path}: pred_t is not a numeric array: {exc}") from exc
    T = np.eye(4)
    if a.shape == (3,):
        T[:3, 3] = a
    elif a.shape in ((3, 4), (4, 4)):
        T[: a.shape[0]] = a
    else:
        raise DatasetError(f"{path}: pred_t must be 4x4, 3x4 or a 3-vector, got {a.shape}")
    if not is_valid_pose(T, atol=1e-3):
        raise DatasetError(f"{path}: pred_t is not a finite rigid transform")
    return T


def _load(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: not valid JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object with pc1, pc2, pred_t")
    return data


def read_raflow_clip(folder: str | Path, atol: float = 1e-6) -> RaflowClip:
    """The sequence of one clip folder of ``K.json`` files (sorted by K)."""
    folder = Path(folder)
    files = sorted(
        (p for p in folder.glob("*.json") if p.stem.isdigit()), key=lambda p: int(p.stem)
    )
    if not files:
        raise DatasetError(f"{folder}: no K.json files (K a sample number)")
    frames: list[np.ndarray] = []
    motions: list[np.ndarray | None] = []
    breaks, last_k = 0, -2
    last_pc2: np.ndarray | None = None
    last_motion: np.ndarray | None = None
    for path in files:
        data = _load(path)
        pc1, pc2, T = _cloud(data, "pc1", path), _cloud(data, "pc2", path), _pred_t(data, path)
        k = int(path.stem)
        joined = (
            last_pc2 is not None
            and k == last_k + 1
            and last_pc2.shape == pc1.shape
            and np.allclose(last_pc2, pc1, atol=atol)
        )
        if not joined:
            if last_pc2 is not None:
                breaks += 1
                frames.append(last_pc2)  # the previous pair's second scan ends that chain
                motions.append(last_motion)
            frames.append(pc1)
            motions.append(None)
        else:
            frames.append(pc1)
            motions.append(last_motion)
        last_k, last_pc2, last_motion = k, pc2, invert(T)
    assert last_pc2 is not None  # files is not empty
    frames.append(last_pc2)
    motions.append(last_motion)
    return RaflowClip(folder.name, frames, motions, breaks)


def read_raflow_clips(root: str | Path) -> list[RaflowClip]:
    """Every clip under ``root``: ``root`` itself when it holds ``K.json`` files, else each
    sub-folder that does (sorted by name, ``delft_N`` by N)."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"{root}: RaFlow results folder not found")
    if any(p.stem.isdigit() for p in root.glob("*.json")):
        return [read_raflow_clip(root)]

    def order(p: Path) -> tuple[float, str]:
        tail = p.name.rsplit("_", 1)[-1]
        return (float(tail) if tail.isdigit() else math.inf, p.name)

    subs = sorted((p for p in root.iterdir() if p.is_dir() and any(p.glob("*.json"))), key=order)
    if not subs:
        raise DatasetError(f"{root}: no clip folders with K.json files")
    return [read_raflow_clip(p) for p in subs]
