"""The paper's experiments on any VoD-layout folder: Tables I-III and the steps frontier.

- Table I (2D, paper IV-B): FID_BEV, CD, MHD, UCD, UMHD of raw radar, the RadarHD baseline
  and ours against ground-removed LiDAR.
- Table II (registration, IV-D): scan pairs more than ``min_distance`` apart by ground truth,
  GICP (small_gicp) on raw 5-frame radar, enhanced clouds and LiDAR; recall and RTE/RRE.
- Table III (3D ablation, IV-C): any number of extra models (other objectives, input frames)
  scored in 3D beside ours.
- The frontier: CD/UCD and latency of ours against the number of sampling steps.

Every enhanced cloud is computed once per frame and reused by all tables; models may differ in
``num_frames``, so each gets the same 5-frame history and keeps its own last frames.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.core.bev import rasterise
from radar_diffusion_ros.core.geometry import relative, transform_points
from radar_diffusion_ros.core.metrics import cloud_metrics
from radar_diffusion_ros.core.registration import register, registration_summary, relative_errors
from radar_diffusion_ros.datasets.base import Dataset
from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.io_utils import atomic_write_text, save_figure
from radar_diffusion_ros.lab.evaluation import CLASSICAL, METRICS, classical_points
from radar_diffusion_ros.runtime.pipeline import in_bev_box, lidar_reference, radar_input_points

__all__ = ["SuiteResult", "registration_pairs", "run_paper_suite", "write_frontier_plot"]

HISTORY = 5  # frames handed to every model; each uses its own last num_frames of them


@dataclass
class SuiteResult:
    """Markdown tables and the raw numbers behind them."""

    table1: str
    table2: str
    table3: str
    frontier: str
    frontier_rows: list[dict[str, Any]]
    registration: dict[str, dict[str, float | int]]
    frames: int
    pairs: int
    default_steps: int
    extra: dict[str, Any] = field(default_factory=dict)


def _mean(values: Sequence[float]) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else math.nan


def _fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}" if math.isfinite(x) else "n/a"


def _sequence(dataset: Dataset, i: int) -> int:
    return int(dataset.sequence(i))


def registration_pairs(
    dataset: Dataset, sources: Sequence[int], min_distance: float = 1.0, max_lookahead: int = 50
) -> list[tuple[int, int]]:
    """(i, j) pairs: for each i, the first later frame j of the same sequence whose
    ground-truth position is more than ``min_distance`` metres away (paper IV-D)."""
    pairs = []
    for i in sources:
        Ti = dataset.pose(i)
        if Ti is None:
            continue
        for j in range(i + 1, min(len(dataset), i + 1 + max_lookahead)):
            if _sequence(dataset, j) != _sequence(dataset, i):
                break
            Tj = dataset.pose(j)
            if Tj is not None and np.linalg.norm(Tj[:3, 3] - Ti[:3, 3]) > min_distance:
                pairs.append((i, j))
                break
    return pairs


class _FrameCache:
    """Per-frame inputs, reference and every method's output, computed once."""

    def __init__(self, dataset: Dataset, models: dict[str, Any], ref_cfg: Any) -> None:
        self.dataset, self.models, self.cfg = dataset, models, ref_cfg
        self._cache: dict[int, dict[str, Any]] = {}

    def __call__(self, i: int) -> dict[str, Any]:
        if i in self._cache:
            return self._cache[i]
        ds, cfg = self.dataset, self.cfg
        frame = ds[i]
        hist = ds.history(i, HISTORY)
        clouds, poses = [ds.radar(j) for j in hist], [ds.pose(j) for j in hist]
        bev = cfg.bev.in_radar_frame(frame.radar_height)
        ref = lidar_reference(frame.lidar, frame.T_radar_lidar, bev, cfg.ground)
        raw = radar_input_points(clouds, poses, bev, attributes=False)
        raw = raw[in_bev_box(raw, bev)]
        entry: dict[str, Any] = {
            "clouds": clouds,
            "poses": poses,
            "ref": ref,
            "lidar_full": transform_points(frame.T_radar_lidar, frame.lidar[:, :3]),
            "ref_bev": rasterise(ref, bev),
            "points": {"radar": raw},
            "bev": {"radar": rasterise(raw, bev)},
            "latency": {},
            "radar_height": frame.radar_height,
        }
        for name, fn in CLASSICAL.items():
            pts = classical_points(fn, raw, bev)
            entry["points"][name], entry["bev"][name] = pts, rasterise(pts, bev)
        for name, enh in self.models.items():
            t0 = time.perf_counter()
            out = enh.enhance(clouds, poses, frame.radar_height)
            entry["latency"][name] = time.perf_counter() - t0
            entry["points"][name], entry["bev"][name] = out.points, out.bev
        self._cache[i] = entry
        return entry


def _metric_rows(cache: _FrameCache, idx: Sequence[int], dims: int) -> dict[str, dict[str, float]]:
    per: dict[str, dict[str, list[float]]] = {}
    for i in idx:
        e = cache(i)
        for name, pts in e["points"].items():
            m = cloud_metrics(pts[:, :3], e["ref"][:, :3], dims=dims)
            for k in METRICS:
                per.setdefault(name, {}).setdefault(k, []).append(m[k])
    return {name: {k: _mean(v) for k, v in d.items()} for name, d in per.items()}


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _register_all(
    cache: _FrameCache,
    pairs: Sequence[tuple[int, int]],
    methods: Sequence[str],
    registration_kw: dict[str, Any],
) -> dict[str, dict[str, float | int]]:
    errors: dict[str, list[tuple[float, float]]] = {m: [] for m in (*methods, "lidar")}
    for i, j in pairs:
        ei, ej = cache(i), cache(j)
        T_gt = relative(ej["poses"][-1], ei["poses"][-1])  # maps frame j into frame i
        for m in errors:
            src = ej["lidar_full"] if m == "lidar" else ej["points"][m]
            tgt = ei["lidar_full"] if m == "lidar" else ei["points"][m]
            try:
                T, _ = register(src[:, :3], tgt[:, :3], **registration_kw)
                errors[m].append(relative_errors(T, T_gt))
            except InputError:  # too few points to fit: a failed pair
                errors[m].append((math.nan, math.nan))
    return {m: registration_summary(e) for m, e in errors.items()}


def write_frontier_plot(rows: Sequence[dict[str, Any]], default_steps: int, path: Path) -> Path:
    """Quality (CD, UCD 2D) and latency against steps, log-scaled steps, default marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["steps"] for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    for key, style in (("cd_2d", "o-"), ("ucd_2d", "s-")):
        ax1.plot(steps, [r[key] for r in rows], style, label=f"ours {key.upper()[:-3]} 2D")
    for key, style in (("radar_cd_2d", "--"), ("radar_ucd_2d", ":")):
        if key in rows[0]:
            ax1.axhline(rows[0][key], color="grey", ls=style, label=f"raw radar {key[6:-3]}")
    ax2.plot(steps, [r["latency_ms"] for r in rows], "o-")
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.set_xlabel("sampling steps N")
        ax.axvline(default_steps, color="red", lw=0.8)
        ax.grid(alpha=0.3)
    ax1.set_ylabel("metres (lower is better)")
    ax1.legend(fontsize=8)
    ax2.set_ylabel("Enhancer.enhance latency, median ms")
    ax2.set_yscale("log")
    ax1.set_title(f"quality vs steps (red: default N={default_steps})", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
    return path


def run_paper_suite(
    dataset: Dataset,
    ours: Any,
    baseline: Any | None = None,
    ablations: dict[str, Any] | None = None,
    steps: Sequence[int] = (1, 2, 5, 10, 25, 50, 100),
    every: int = 1,
    limit: int | None = None,
    min_distance: float = 1.0,
    fid_weights: str | None = None,
    registration_kw: dict[str, Any] | None = None,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> SuiteResult:
    """Run every table on ``dataset`` frames ``0, every, 2 every, ...`` (at most ``limit``).

    ``ours`` and ``baseline`` are Enhancers; ``ablations`` maps a label to another Enhancer
    (Table III). ``steps`` is the frontier of ``ours``; Table I uses its default steps.
    """
    from tqdm import tqdm

    from radar_diffusion_ros.core.fid import fid_or_reason

    cfg = ours.config
    ours_label = f"ours ({ours.steps} steps)"
    models = {ours_label: ours}
    if baseline is not None:
        models["RadarHD baseline"] = baseline
    for label, enh in (ablations or {}).items():
        models[label] = enh
    cache = _FrameCache(dataset, models, cfg)
    idx = [
        i
        for i in range(0, len(dataset), every)
        if dataset.pose(i) is not None and dataset[i].lidar is not None
    ][:limit]
    if not idx:
        raise InputError("paper suite: no frame with a pose and LiDAR in the selection")
    for i in tqdm(idx, desc="suite: enhance", unit="frame", disable=not progress):
        cache(i)

    # Table I: 2D, like the paper's
    m2 = _metric_rows(cache, idx, dims=2)
    rows, fid_notes = [], set()
    for name in ("radar", *CLASSICAL, "RadarHD baseline", ours_label):
        if name not in m2:
            continue
        gen = [cache(i)["bev"][name] for i in idx]
        value, fid = fid_or_reason(gen, [cache(i)["ref_bev"] for i in idx], weights=fid_weights)
        if value is None:  # say why once, under the table, instead of in every cell
            fid_notes.add(f"FID_BEV {fid}.")
            fid = "n/a"
        rows.append([name, fid] + [_fmt(m2[name][k]) for k in METRICS])
    table1 = _table(["method", "FID_BEV", "CD", "MHD", "UCD", "UMHD"], rows)
    if fid_notes:
        table1 += "\n\n" + " ".join(sorted(fid_notes))

    # Table III: 3D ablation
    m3 = _metric_rows(cache, idx, dims=3)
    names3 = [ours_label, *(ablations or {})]
    rows3 = [[n, *(_fmt(m3[n][k]) for k in METRICS)] for n in names3]
    for k, name in enumerate(("radar", *CLASSICAL)):
        rows3.insert(k, [name, *(_fmt(m3[name][m]) for m in METRICS)])
    table3 = _table(["method (3D)", "CD", "MHD", "UCD", "UMHD"], rows3)

    # Table II: registration
    pairs = registration_pairs(dataset, idx, min_distance)
    log(f"registration: {len(pairs)} pairs more than {min_distance} m apart")
    reg_methods = ["radar", *CLASSICAL]
    reg_methods += [n for n in ("RadarHD baseline", ours_label) if n in models]
    for _i, j in tqdm(pairs, desc="suite: pairs", unit="pair", disable=not progress):
        cache(j)
    reg = _register_all(cache, pairs, reg_methods, registration_kw or {})
    rows2 = []
    for name, s in reg.items():
        rows2.append(
            [
                name,
                _fmt(100 * s["recall"], 1),
                f"{_fmt(s['rte_success'])} / {_fmt(s['rte_all'])}",
                f"{_fmt(s['rre_success'], 2)} / {_fmt(s['rre_all'], 2)}",
                f"{s['n_success']}/{s['n']} ({s['n_invalid']} too sparse)",
            ]
        )
    table2 = _table(
        ["cloud", "RR %", "RTE m (success / all)", "RRE deg (success / all)", "pairs"], rows2
    )

    # The frontier: quality and latency of ours against steps
    default = ours.steps
    frontier_rows = []
    for n in tqdm(list(steps), desc="suite: frontier", unit="N", disable=not progress):
        settings = ours.with_settings(steps=n)  # per call: the shared Enhancer is not changed
        cds, ucds, lat = [], [], []
        for i in idx:
            e = cache(i)
            t0 = time.perf_counter()
            pts = ours.enhance(e["clouds"], e["poses"], e["radar_height"], settings).points
            lat.append(time.perf_counter() - t0)
            m = cloud_metrics(pts[:, :3], e["ref"][:, :3], dims=2)
            cds.append(m["cd"])
            ucds.append(m["ucd"])
        frontier_rows.append(
            {
                "steps": n,
                "cd_2d": _mean(cds),
                "ucd_2d": _mean(ucds),
                "latency_ms": 1000 * float(np.median(lat)),
                "radar_cd_2d": m2["radar"]["cd"],
                "radar_ucd_2d": m2["radar"]["ucd"],
            }
        )
    frontier = _table(
        ["steps", "CD 2D", "UCD 2D", "latency ms (median)"],
        [
            [
                f"**{r['steps']}** (default)" if r["steps"] == default else str(r["steps"]),
                _fmt(r["cd_2d"]),
                _fmt(r["ucd_2d"]),
                f"{r['latency_ms']:.0f}",
            ]
            for r in frontier_rows
        ],
    )
    return SuiteResult(
        table1=table1,
        table2=table2,
        table3=table3,
        frontier=frontier,
        frontier_rows=frontier_rows,
        registration=reg,
        frames=len(idx),
        pairs=len(pairs),
        default_steps=default,
    )


def machine_description() -> str:
    """One line naming the CPU, its cores, the GPU, the torch build and threads (for reports)."""
    import torch

    from radar_diffusion_ros.machine import machine_info

    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    m = machine_info(device)
    gpu = f", GPU {m['cuda_device']}" if "cuda_device" in m else ", no GPU"
    return (
        f"{m['cpu_model']}, {m['logical_cores']} cores (affinity {m['cpu_affinity']}){gpu}; "
        f"torch {m['torch']}, {torch.get_num_threads()} threads"
    )


def write_results(
    result: SuiteResult, out: str | Path, dataset: str, command: str, models: dict[str, str]
) -> Path:
    """``out/results.md`` and ``out/frontier.png``: every table with the command that made it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_frontier_plot(result.frontier_rows, result.default_steps, out / "frontier.png")
    model_lines = "\n".join(f"- {k}: `{v}`" for k, v in models.items())
    text = f"""# Paper experiments on `{dataset}`

Made by `{command}`
on {machine_description()}.
{result.frames} frames; distances in metres; reference: LiDAR with the ground removed
(Patchwork++), in the radar frame, cropped to the radar FOV and the BEV box.

Models:
{model_lines}

## Table I: 2D metrics (paper Table I)

{result.table1}

## Table II: registration with GICP (small_gicp), pairs more than 1 m apart

Source frame j registered to target frame i from an identity initial guess; success when
RRE < 5 deg and RTE < 0.5 m; a cloud too sparse to fit counts as a failure. Radar and
enhanced clouds are FOV-cropped and ground-free; the LiDAR row uses the whole scan (ground
included), the upper bound.

{result.table2}

## Table III: 3D metrics, ablation (paper Table III)

{result.table3}

## Sampling steps frontier

![frontier](frontier.png)

{result.frontier}
"""
    return atomic_write_text(out / "results.md", text)
