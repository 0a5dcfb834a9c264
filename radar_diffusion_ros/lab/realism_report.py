"""Realism report: single-frame raw-radar-vs-LiDAR statistics of datasets, side by side.

:func:`dataset_stats` runs :mod:`radar_diffusion_ros.core.realism` over a dataset folder
(any layout :func:`~radar_diffusion_ros.datasets.open_dataset` reads, ``PATH#A:B`` for a
frame range) in the ground-referenced BEV window; :func:`report_markdown` puts simulated
sources next to real ones with the relative deviation and the 20 % band tests;
:func:`write_report` writes the markdown and a PNG of the range and height histograms
atomically. The command is ``radar-diffusion realism``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from radar_diffusion_ros.config import BEVConfig, GroundConfig
from radar_diffusion_ros.core.realism import (
    HEIGHT_BINS,
    RANGE_BINS,
    STAT_KEYS,
    STAT_LABELS,
    RealismStats,
    aggregate_stats,
    compare,
    frame_stats,
)
from radar_diffusion_ros.io_utils import atomic_write_text, save_figure

__all__ = [
    "DEFAULT_BEV",
    "dataset_stats",
    "matching_refs",
    "parse_source",
    "report_markdown",
    "source_name",
    "write_report",
]

# The ground-referenced window of the mount-aware models (issue 10).
DEFAULT_BEV = BEVConfig(z_reference="ground", z_range=(-0.3, 2.2), gamma=-0.3, radar_height=0.47)


def parse_source(source: str) -> tuple[str | None, str]:
    """``NAME=PATH[#A:B]`` -> (NAME, PATH[#A:B]); without a name (no ``=`` before the
    first ``/``) -> (None, source)."""
    head, sep, rest = str(source).partition("=")
    if sep and head and "/" not in head and rest:
        return head, rest
    return None, str(source)


def source_name(source: str) -> str:
    """A short name for ``[NAME=]PATH[#A:B]``: NAME, or the folder name plus the range."""
    name, source = parse_source(source)
    if name:
        return name
    path, sep, frames = source.partition("#")
    name = Path(path.rstrip("/")).name or path
    return f"{name} {frames}" if sep else name


def dataset_stats(
    source: str,
    name: str | None = None,
    bev: BEVConfig = DEFAULT_BEV,
    ground: GroundConfig | None = None,
    every: int = 1,
    limit: int | None = None,
    progress: bool = True,
    split_mount: float | None = None,
) -> list[RealismStats]:
    """Aggregated statistics of the dataset ``source`` (``[NAME=]PATH[#A:B]``).

    Each frame's radar cloud alone (no aggregation) and its ground-removed LiDAR reference,
    both cropped to ``bev`` at the frame's radar height. Frames without LiDAR are skipped.
    Returns ``[all frames]``, and with ``split_mount`` also the frames whose radar sits
    below and at or above that height (m), as ``NAME radar<H`` and ``NAME radar>=H``.
    """
    from tqdm import tqdm

    from radar_diffusion_ros.core.attributes import radar_attributes
    from radar_diffusion_ros.datasets import open_dataset, split_source
    from radar_diffusion_ros.runtime.pipeline import in_bev_box, lidar_reference

    ground = ground or GroundConfig()
    label = name or source_name(source)
    path, frames = split_source(parse_source(source)[1])
    ds = open_dataset(path, frames=frames)
    idx = list(range(0, len(ds), max(int(every), 1)))[:limit]
    rows, heights = [], []
    for i in tqdm(idx, desc=f"realism {label}", unit="frame", disable=not progress):
        frame = ds[i]
        if frame.lidar is None:
            continue
        height = frame.radar_height if frame.radar_height is not None else bev.radar_height
        b = bev.in_radar_frame(height)
        ref = lidar_reference(frame.lidar, frame.T_radar_lidar, b, ground)
        cloud = np.asarray(frame.radar, dtype=np.float32)
        inside = in_bev_box(cloud[:, :3], b)
        radar, attrs = cloud[inside, :3], radar_attributes(cloud)[inside]
        rows.append(frame_stats(radar, ref, height if bev.z_reference == "ground" else 0.0, attrs))
        heights.append(height)
    h = np.asarray(heights, dtype=float)
    out = [aggregate_stats(label, rows, float(h.mean()) if len(h) else math.nan)]
    if split_mount is not None:
        for below in (True, False):
            sel = h < split_mount if below else h >= split_mount
            if sel.any():
                tag = f"radar<{split_mount:g}" if below else f"radar>={split_mount:g}"
                sub = [r for r, s in zip(rows, sel, strict=True) if s]
                stats = aggregate_stats(f"{label} {tag}", sub, float(h[sel].mean()))
                stats.mount_below = below
                out.append(stats)
    return out


def matching_refs(
    sim: RealismStats, real: Sequence[RealismStats], split_mount: float | None
) -> list[RealismStats]:
    """The references a simulated source is compared with: all of them, or for a mount
    subset (``sim.mount_below`` set), those on its side of ``split_mount`` (by their mean
    radar height)."""
    if split_mount is None or sim.mount_below is None:
        return list(real)
    same = [
        r
        for r in real
        if math.isfinite(r.radar_height) and (r.radar_height < split_mount) == sim.mount_below
    ]
    return same or list(real)


def _fmt(key: str, v: float) -> str:
    if not math.isfinite(v):
        return "-"
    if key.startswith(("radar_in", "lidar_in")):
        return f"{100 * v:.1f} %"
    if key.startswith("n_"):
        return f"{v:.0f}"
    return f"{v:.3f}"


def _dev(d: float, ok: bool) -> str:
    if not math.isfinite(d):
        return "-"
    return f"{100 * d:+.0f} % {'ok' if ok else 'OUT'}"


def report_markdown(
    real: Sequence[RealismStats],
    sims: Sequence[RealismStats],
    tol: float = 0.2,
    command: str | None = None,
    split_mount: float | None = None,
) -> str:
    """Markdown: per simulated source a table of every statistic for the real references
    and the sim, the sim's relative deviation from each reference (ok within ``tol``), and
    the bracket test (between the references, widened by ``tol``). With ``split_mount``,
    mount subsets of a sim are compared with the references on their side only."""
    lines: list[str] = []
    if command:
        lines += [f"Made with `{command}`.", ""]
    srcs = ", ".join(f"{s.name}: {s.n_frames} frames ({s.n_scored} scored)" for s in (*real, *sims))
    lines += [f"Sources: {srcs}.", ""]
    all_real = real
    for sim in sims:
        real = matching_refs(sim, all_real, split_mount)
        comps = compare(sim, real, tol)
        head = ["statistic", *(r.name for r in real), f"**{sim.name}**"]
        head += [f"vs {r.name}" for r in real]
        if len(real) > 1:
            head.append("bracket")
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        n_ok = 0
        for c in comps:
            cells = [STAT_LABELS[c.key], *(_fmt(c.key, c.refs[r.name]) for r in real)]
            cells.append(f"**{_fmt(c.key, c.value)}**")
            cells += [_dev(c.deviation[r.name], c.passed[r.name]) for r in real]
            if len(real) > 1:
                lo, hi = c.bracket
                cells.append(
                    f"{'ok' if c.in_bracket else 'OUT'} [{_fmt(c.key, lo)}, {_fmt(c.key, hi)}]"
                )
            n_ok += c.in_bracket
            lines.append("| " + " | ".join(cells) + " |")
        lines += [
            "",
            f"{sim.name}: {n_ok}/{len(STAT_KEYS)} statistics inside the "
            f"{'bracket of the references' if len(real) > 1 else 'band'} (+-{100 * tol:.0f} %).",
            "",
        ]
    return "\n".join(lines)


def write_histograms(stats: Sequence[RealismStats], path: str | Path) -> Path:
    """PNG: radar range and height-above-ground densities of every source (atomic)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for ax, bins, attr, xlabel in (
        (axes[0], RANGE_BINS, "range_hist", "radar range sqrt(x^2+y^2) in the box (m)"),
        (axes[1], HEIGHT_BINS, "height_hist", "radar height above ground (m)"),
    ):
        for s in stats:
            ax.stairs(getattr(s, attr), bins, label=s.name)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("share of points per bin")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, dpi=90)


def write_report(
    real: Sequence[RealismStats],
    sims: Sequence[RealismStats],
    out: str | Path,
    tol: float = 0.2,
    command: str | None = None,
    split_mount: float | None = None,
) -> tuple[Path, Path]:
    """Write ``out`` (markdown, with a link to the figure) and ``out`` with suffix .png."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    png = out.with_suffix(".png")
    write_histograms([*real, *sims], png)
    text = report_markdown(real, sims, tol, command, split_mount)
    text += f"\n![range and height histograms]({png.name})\n"
    atomic_write_text(out, text)
    return out, png
