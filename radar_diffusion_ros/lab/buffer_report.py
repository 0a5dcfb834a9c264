"""Buffer realism report: what a 5-frame buffer sees, simulator next to real VoD radar.

The real reference is RaFlow's saved View-of-Delft clips
(:mod:`radar_diffusion_ros.datasets.raflow_clips`): radar only, no poses, and only the
points that project into the camera image. Their frame-to-frame motion is estimated here
with small_gicp (:func:`estimate_motions`); a simulated folder uses its ground-truth poses.
Because the real clips are cut to the camera image, each sim is reported twice: cut the
same way with its own camera calibration (the fair comparison) and in the full BEV box.
The command is ``radar-diffusion realism --buffer``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from radar_diffusion_ros.config import BEVConfig
from radar_diffusion_ros.core.buffer_realism import (
    BUFFER_KEYS,
    BUFFER_LABELS,
    BufferStats,
    aggregate_buffer_stats,
    buffer_frame_stats,
    compare_buffer,
)
from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.lab.realism_report import DEFAULT_BEV, parse_source, source_name

__all__ = [
    "VOD_IMAGE_SIZE",
    "buffer_markdown",
    "estimate_motions",
    "in_camera_image",
    "raflow_buffer_stats",
    "sim_buffer_stats",
]

VOD_IMAGE_SIZE = (1936, 1216)  # the VoD camera image CMFlow crops the radar to (w, h)


def in_camera_image(
    points: np.ndarray,
    P: np.ndarray,
    T_cam_radar: np.ndarray,
    size: tuple[int, int] = VOD_IMAGE_SIZE,
) -> np.ndarray:
    """Mask of radar-frame points in front of the camera that project into the image
    (0 < u <= w, 0 < v <= h), as CMFlow's ``filt_points_in_fov`` keeps them."""
    p = np.asarray(points, dtype=np.float64)[:, :3]
    cam = p @ T_cam_radar[:3, :3].T + T_cam_radar[:3, 3]
    uvw = np.column_stack([cam, np.ones(len(cam))]) @ np.asarray(P).reshape(3, 4).T
    front = uvw[:, 2] > 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = uvw[:, 0] / uvw[:, 2], uvw[:, 1] / uvw[:, 2]
    return front & (u > 0) & (u <= size[0]) & (v > 0) & (v <= size[1])


def estimate_motions(
    frames: Sequence[np.ndarray],
    init: Sequence[np.ndarray | None],
    max_dev_m: float = 1.0,
    max_dev_deg: float = 5.0,
) -> tuple[list[np.ndarray | None], dict[str, float]]:
    """T_prev_cur per frame by small_gicp GICP of the frame onto the previous one.

    2D (x, y; z = 0): the radar's elevation is too coarse for a useful 3D fit on ~200
    points. Voxel 0.1 m, correspondences within 0.5 m, initialised from ``init`` (where
    None, the frame starts a chain and stays None). Where registration raises, does not
    converge, or lands more than ``max_dev_m`` / ``max_dev_deg`` from ``init``, ``init`` is
    kept. Returns the motions and a summary: pairs, refined, kept, and the median
    translation / rotation change from ``init``.
    """
    from radar_diffusion_ros.core.registration import register, relative_errors

    out: list[np.ndarray | None] = []
    changes: list[tuple[float, float]] = []
    kept = 0
    for i, T0 in enumerate(init):
        if T0 is None or i == 0:
            out.append(None if T0 is None else np.asarray(T0, dtype=np.float64))
            continue
        try:
            T, info = register(
                np.asarray(frames[i])[:, :2],
                np.asarray(frames[i - 1])[:, :2],
                T0,
                registration_type="GICP",
                downsampling_resolution=0.1,
                max_correspondence_distance=0.5,
                max_iterations=50,
            )
        except InputError:
            T, info = None, {"converged": False}
        dev = relative_errors(T, T0) if T is not None else (math.inf, math.inf)
        if not info["converged"] or dev[0] > max_dev_m or dev[1] > max_dev_deg:
            kept += 1
            out.append(np.asarray(T0, dtype=np.float64))
        else:
            changes.append(dev)
            out.append(T)
    c = np.asarray(changes).reshape(-1, 2)
    summary = {
        "pairs": float(len(changes) + kept),
        "refined": float(len(changes)),
        "kept": float(kept),
        "median_change_m": float(np.median(c[:, 0])) if len(c) else math.nan,
        "median_change_deg": float(np.median(c[:, 1])) if len(c) else math.nan,
    }
    return out, summary


def _strided(
    frames: Sequence[np.ndarray], motions: Sequence[np.ndarray | None], stride: int
) -> list[tuple[list[np.ndarray], list[np.ndarray | None]]]:
    """Every ``stride``-th frame (one sequence per offset) with the motions composed over
    the skipped frames: a car ``stride`` times as fast, for speed-matched comparisons."""
    out = []
    for off in range(stride):
        idx = list(range(off, len(frames), stride))
        sub: list[np.ndarray | None] = [None]
        for a, b in itertools.pairwise(idx):
            T: np.ndarray | None = np.eye(4)
            for j in range(a + 1, b + 1):  # T_a_b = T_a_(a+1) ... T_(b-1)_b
                T = None if T is None or motions[j] is None else T @ motions[j]
            sub.append(T)
        out.append(([frames[i] for i in idx], sub))
    return out


def raflow_buffer_stats(
    root: str | Path,
    motion: str = "gicp",
    bev: BEVConfig = DEFAULT_BEV,
    radar_height: float | None = None,
    name: str | None = None,
    stride: int = 1,
) -> BufferStats:
    """Buffer statistics of every RaFlow clip under ``root`` (frames pooled over clips).

    ``motion``: ``gicp`` (small_gicp refinement initialised from ``pred_t``) or ``pred_t``
    (RaFlow's estimate as it is). ``radar_height``: VoD's mount (default
    ``VOD_RADAR_HEIGHT``) for a ground-referenced ``bev``. ``stride`` > 1: every
    stride-th frame only (the motion estimated frame to frame, then composed), as if
    the car drove ``stride`` times as fast: the real clips are slower than the simulator.
    """
    from radar_diffusion_ros.datasets.raflow_clips import read_raflow_clips
    from radar_diffusion_ros.datasets.vod_files import VOD_RADAR_HEIGHT

    if motion not in ("gicp", "pred_t"):
        raise InputError(f"buffer stats: motion must be 'gicp' or 'pred_t', got {motion!r}")
    if stride < 1:
        raise InputError(f"buffer stats: stride must be >= 1, got {stride}")
    h = VOD_RADAR_HEIGHT if radar_height is None else float(radar_height)
    clips = read_raflow_clips(root)
    rows: list[dict[str, float]] = []
    kept = refined = 0.0
    changes: list[float] = []
    for clip in clips:
        motions = clip.pred_motions
        if motion == "gicp":
            motions, s = estimate_motions(clip.frames, motions)
            kept, refined = kept + s["kept"], refined + s["refined"]
            changes.append(s["median_change_m"])
        for frames, sub in _strided(clip.frames, motions, stride):
            rows += buffer_frame_stats(frames, sub, bev, h)
    if motion == "gicp":
        how = (
            f"motion: small_gicp 2D GICP from pred_t, {refined:.0f} pairs refined "
            f"(median change {np.nanmedian(changes):.3f} m), {kept:.0f} kept pred_t"
        )
    else:
        how = "motion: RaFlow pred_t"
    label = name or f"RaFlow VoD ({motion}{f', stride {stride}' if stride > 1 else ''})"
    every = f", one frame in {stride}" if stride > 1 else ""
    note = f"{len(clips)} clips, {len(rows)} frames{every}, radar {h:.2f} m, {how}"
    return aggregate_buffer_stats(label, rows, note)


def sim_buffer_stats(
    source: str,
    camera_crop: bool = False,
    bev: BEVConfig = DEFAULT_BEV,
    name: str | None = None,
    image_size: tuple[int, int] = VOD_IMAGE_SIZE,
) -> BufferStats:
    """Buffer statistics of a View-of-Delft-layout folder (``[NAME=]PATH[#A:B]``), with
    the motion from its poses (``geometry.relative``), none across sequence breaks or
    missing poses. ``camera_crop``: first keep only the points that project into each
    frame's camera image (its calib's ``P2`` and T_cam_radar), as the real clips are cut.
    """
    from radar_diffusion_ros.core.geometry import relative
    from radar_diffusion_ros.datasets import open_dataset, split_source
    from radar_diffusion_ros.datasets.vod_files import read_calib, read_extrinsic

    path, frames = split_source(parse_source(source)[1])
    ds = open_dataset(path, frames=frames, with_lidar=False)
    clouds: list[np.ndarray] = []
    motions: list[np.ndarray | None] = []
    heights: list[float | None] = []
    prev = None
    for i in range(len(ds)):
        fr = ds[i]
        cloud = np.asarray(fr.radar, dtype=np.float64)[:, :3]
        if camera_crop:
            calib = Path(path) / "radar" / "training" / "calib" / f"{fr.frame_id}.txt"
            P = read_calib(calib).get("P2")
            if P is None or P.size != 12:
                raise InputError(f"{calib}: no P2 camera matrix for the camera crop")
            cloud = cloud[in_camera_image(cloud, P, read_extrinsic(calib), image_size)]
        linked = prev is not None and prev.sequence == fr.sequence
        linked = linked and fr.pose is not None and prev.pose is not None
        motions.append(relative(fr.pose, prev.pose) if linked else None)
        clouds.append(cloud)
        heights.append(fr.radar_height)
        prev = fr
    rows = buffer_frame_stats(clouds, motions, bev, heights)
    h = np.array([x for x in heights if x is not None], dtype=float)
    crop = "camera-cropped" if camera_crop else "full box"
    label = name or f"{source_name(source)} {crop}"
    mount = f"radar {h.mean():.2f} m" if len(h) else "radar height unknown"
    note = f"{len(rows)} frames, {mount}, motion: poses, {crop}"
    return aggregate_buffer_stats(label, rows, note)


def _fmt(key: str, v: float) -> str:
    if not math.isfinite(v):
        return "-"
    if key.startswith(("persist", "isolated")):
        return f"{100 * v:.1f} %"
    return f"{v:.0f}" if key == "n_box" else f"{v:.2f}"


def buffer_markdown(
    real: BufferStats,
    sims: Sequence[BufferStats],
    extra: Sequence[BufferStats] = (),
    tol: float = 0.2,
    command: str | None = None,
) -> str:
    """Markdown table: ``real`` (the reference), ``extra`` real variants (values only),
    and each sim with its relative deviation from ``real`` (ok within ``tol``)."""
    lines: list[str] = []
    if command:
        lines += [f"Made with `{command}`.", ""]
    lines += [f"- {s.name}: {s.note}" for s in (real, *extra, *sims)] + [""]
    head = ["statistic", f"**{real.name}**", *(e.name for e in extra)]
    for s in sims:
        head += [s.name, f"vs {real.name}"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    comps = [compare_buffer(s, real, tol) for s in sims]
    for k_i, k in enumerate(BUFFER_KEYS):
        cells = [BUFFER_LABELS[k], f"**{_fmt(k, real.values[k])}**"]
        cells += [_fmt(k, e.values[k]) for e in extra]
        for c in (cs[k_i] for cs in comps):
            dev = "-" if not math.isfinite(c.deviation) else f"{100 * c.deviation:+.0f} %"
            cells += [_fmt(k, c.value), f"{dev} {'ok' if c.passed else 'OUT'}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    for s, cs in zip(sims, comps, strict=True):
        out = [BUFFER_LABELS[c.key] for c in cs if not c.passed]
        lines.append(
            f"{s.name}: {len(cs) - len(out)}/{len(cs)} within +-{100 * tol:.0f} %"
            + (f"; outside: {', '.join(out)}." if out else ".")
        )
    return "\n".join(lines) + "\n"
