"""Held-out evaluation: raw multi-frame radar and enhanced clouds against ground-removed LiDAR.

The reference of every frame is the LiDAR scan with its ground removed, moved into the radar
frame and cropped to the FOV and the BEV box; raw radar is cropped the same way, so both are
judged on the region a BEV can represent.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.config import BEVConfig, Config
from radar_diffusion_ros.core.classical import dilate, outlier_filter_dilate
from radar_diffusion_ros.core.metrics import cloud_metrics, metrics_from_distances, nn_distances
from radar_diffusion_ros.datasets.base import Dataset
from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.io_utils import atomic_path, save_figure
from radar_diffusion_ros.runtime.pipeline import in_bev_box, lidar_reference, radar_input_points

__all__ = [
    "CLASSICAL",
    "METRICS",
    "ConfidenceRecorder",
    "Sample",
    "classical_methods",
    "classical_points",
    "evaluate_dataset",
    "frames_to_score",
    "model_methods",
    "newest_alone",
    "reference_config",
    "summary_table",
    "write_cdf_plot",
    "write_csv",
    "write_reliability",
    "write_tradeoff_plot",
]

METRICS = ("cd", "mhd", "ucd", "umhd")


@dataclass(frozen=True)
class Sample:
    """What a method gets for one frame: the radar history (oldest first) with world poses,
    the radar's height above the ground, the evaluation window in the radar frame, and the raw
    radar of the history as the ``radar`` row scores it (moved into the newest frame, cropped
    to the FOV and box)."""

    frame_id: str
    clouds: list[np.ndarray]
    poses: list[np.ndarray]
    radar_height: float | None
    bev: BEVConfig
    radar: np.ndarray


# A method maps a Sample to points in the radar frame (or to (points, seconds) when it reuses
# an earlier computation and knows its true cost).
Method = Callable[[Sample], "np.ndarray | tuple[np.ndarray, float]"]

# The classical rows (name -> points from the raw radar, see core.classical): the 3 x 3
# dilation (0.25 m) of the real-data comparison; radius outlier removal (1 m, >= 1 neighbour)
# before it; and a wider 5 x 5 dilation at 0.2 m, which scores better than the 3 x 3 one on
# real radar (so a learned model is held to the stronger of the two).
CLASSICAL: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "dilation 3x3": dilate,
    "outlier removal + dilation": lambda p: outlier_filter_dilate(p, radius=1.0, min_neighbours=1),
    "dilation 5x5": lambda p: dilate(p, spacing=0.2, size=5),
}


def classical_points(fn: Callable[[np.ndarray], np.ndarray], raw: np.ndarray, bev: BEVConfig):
    """One classical row: ``fn`` of the raw radar, cropped to the box like the raw radar."""
    pts = fn(raw)
    return pts[in_bev_box(pts, bev)]


def classical_methods() -> dict[str, Method]:
    """The classical rows as evaluation methods (:func:`classical_points` of each frame)."""

    def method(fn: Callable[[np.ndarray], np.ndarray]) -> Method:
        return lambda s: classical_points(fn, s.radar, s.bev)

    return {name: method(fn) for name, fn in CLASSICAL.items()}


def reference_config(path: str | Path | None) -> Config:
    """The config whose BEV window scores every row: the model's at ``path``, else the
    default model's, else the defaults (no model file at all)."""
    from radar_diffusion_ros.errors import ModelError
    from radar_diffusion_ros.runtime.enhancer import default_model_path
    from radar_diffusion_ros.runtime.export import load_model

    try:
        return load_model(path or default_model_path()).config
    except ModelError:
        if path is not None:
            raise
        return Config()


def model_methods(
    enh: Any,
    name: str,
    steps: Sequence[int] | None = None,
    thresholds: Sequence[float] | None = None,
    occupancy_thresholds: Sequence[float] | None = None,
    far_factors: Sequence[float] | None = None,
    radar_floors: Sequence[float] | None = None,
    far_ranges: Sequence[tuple[float, float]] | None = None,
    threshold_scales: Sequence[float] | None = None,
    evidence_radii: Sequence[float] | None = None,
    keep_radii: Sequence[float] | None = None,
) -> dict[str, Method]:
    """One method per (steps, grey threshold, occupancy threshold, far factor, radar floor)
    of one Enhancer (defaults: its own). Sampling depends on none of the decode settings:
    each frame is sampled once per step count and decoded at every combination
    (evaluate_dataset calls the methods in order); the settings go per call, the Enhancer is
    not changed. ``far_factors``: ``inference.occupancy_far_factor_by_mount`` as one factor
    at every mount; ``radar_floors``: ``inference.keep_radar_far_min``; ``far_ranges``:
    ``inference.occupancy_far_range``; ``threshold_scales``: the model's own occupancy
    threshold at each frame's mount and history times each factor, so two models can be set
    side by side at equal point counts without leaving their operating points' shape (models
    with an occupancy output; not with ``occupancy_thresholds``); ``evidence_radii``:
    ``inference.evidence_radius``; ``keep_radii``: ``inference.keep_radar_radius`` (models
    with ``keep_radar``). For models with
    an occupancy output the points have a fifth column, the raw occupancy probability of
    their pixel (what :class:`ConfidenceRecorder` fits the confidence calibration on)."""
    from radar_diffusion_ros.core.bev import decode
    from radar_diffusion_ros.runtime.enhancer import check_occupancy_threshold_scale

    thresholds = list(thresholds or [enh.threshold])
    has_occ = enh.config.model.has_occupancy
    occ_thresholds = list(occupancy_thresholds or [enh.occupancy_threshold]) if has_occ else [0]
    if occupancy_thresholds and threshold_scales:
        raise InputError("give occupancy thresholds or threshold scales, not both")
    for f in threshold_scales or ():  # InputError outside the node parameter's range
        check_occupancy_threshold_scale(f)
    scales = list(threshold_scales or [None]) if has_occ else [None]
    # the Enhancer's own setting, so a sweep scores exactly what the node's
    # occupancy_threshold_scale publishes
    scaled = {f: enh.with_settings(occupancy_threshold_scale=f) for f in scales if f is not None}
    points = list(
        itertools.product(
            far_factors or [None],
            radar_floors or [None],
            far_ranges or [None],
            evidence_radii or [None],
            keep_radii or [None],
        )
    )
    points = points if has_occ else [(None,) * 5]
    last: dict[int, tuple[str, Any, float]] = {}
    methods: dict[str, Method] = {}
    for n, thr, othr, scale, (far, floor, ramp, radius, keep) in itertools.product(
        steps or [enh.steps], thresholds, occ_thresholds, scales, points
    ):
        inference = _operating_point(enh.config.inference, far, floor, ramp, radius, keep)

        def model(
            s: Sample,
            n: int = n,
            thr: float = thr,
            othr: float = othr,
            scale: float | None = scale,
            inf: Any = inference,
        ) -> Any:
            if last.get(n, ("",))[0] != s.frame_id:
                settings = enh.with_settings(steps=n)
                t0 = time.perf_counter()
                res = enh.enhance(s.clouds, s.poses, s.radar_height, settings)
                last[n] = (s.frame_id, res, time.perf_counter() - t0)
            _, res, seconds = last[n]
            t0 = time.perf_counter()
            if has_occ and (othr is not None or inf is not None or scale is not None):
                frames = min(len(s.clouds), enh.num_frames)
                at = None if scale is None else scaled[scale]
                p = enh.occupancy_threshold_for(s.radar_height, at, frames)
                p = p if othr is None else othr  # never with a scale (refused above)
                out = enh.compose(
                    res.height, res.occupancy, p, res.radar_bev, s.radar_height, inf, frames
                )
            else:  # enhance() already decoded at the model's own operating point
                out = res.bev_float
            extra = res.occupancy if has_occ else None
            pts = decode(out, enh.bev_geometry(s.radar_height), thr, extra=extra)
            return pts, seconds + time.perf_counter() - t0

        label = name if enh.max_steps == 1 else f"{name} {n} steps"
        if len(thresholds) > 1:
            label += f" thr {thr:g}"
        if len(occ_thresholds) > 1:
            label += " p per mount" if othr is None else f" p {othr:g}"
        if threshold_scales and has_occ:
            label += f" p x{scale:g}"
        if far_factors and has_occ:
            label += f" far {far:g}"
        if radar_floors and has_occ:
            label += f" floor {floor:g}"
        if far_ranges and has_occ:
            label += f" ramp {ramp[0]:g}-{ramp[1]:g} m"
        if evidence_radii and has_occ:
            label += f" evidence {radius:g} m"
        if keep_radii and has_occ:
            label += f" keep {keep:g} m"
        methods[label] = model
    return methods


def newest_alone(methods: dict[str, Method]) -> dict[str, Method]:
    """Each method fed the newest frame of the buffer alone (``<label>, newest frame
    alone``): what the same model makes of a frame without its history."""

    def alone(method: Method) -> Method:
        def call(s: Sample) -> Any:
            one = dataclasses.replace(s, frame_id=s.frame_id + "#1", clouds=s.clouds[-1:],
                                      poses=s.poses[-1:])  # fmt: skip
            return method(one)

        return call

    return {f"{label}, newest frame alone": alone(m) for label, m in methods.items()}


def _operating_point(
    inference: Any,
    far: float | None,
    floor: float | None,
    ramp: tuple[float, float] | None,
    radius: float | None = None,
    keep: float | None = None,
) -> Any:
    """``inference`` with one far factor at every mount, another radar floor, another far
    range, another evidence radius and/or another keep radius (above 0 it turns ``keep_radar``
    on); None where none is given (the model's own)."""
    changes: dict[str, Any] = {}
    if keep is not None:
        changes["keep_radar_radius"] = float(keep)
        if keep > 0:
            changes["keep_radar"] = True
    if radius is not None:
        changes["evidence_radius"] = float(radius)
    if ramp is not None:
        changes["occupancy_far_range"] = (float(ramp[0]), float(ramp[1]))
    if far is not None:
        changes["occupancy_far_factor_by_mount"] = ((0.0, float(far)),)
    if floor is not None:
        changes["keep_radar_far_min"] = float(floor)
    if not changes:
        return None
    swept = dataclasses.replace(inference, **changes)
    swept.validate()  # ConfigError on a factor below 1, a floor outside [0, 1), ...
    return swept


def frames_to_score(count: int, every: int = 1, limit: int | None = None) -> list[int]:
    """The indices :func:`evaluate_dataset` visits in a dataset of ``count`` frames: every
    ``every``-th, at most ``limit`` (frames without a pose or LiDAR are then skipped)."""
    return list(range(0, count, every))[:limit]


def evaluate_dataset(
    dataset: Dataset,
    cfg: Config,
    methods: dict[str, Method],
    limit: int | None = None,
    every: int = 1,
    progress: bool = True,
    observe: Callable[[str, str, np.ndarray, np.ndarray, np.ndarray], None] | None = None,
    attributes: bool = True,
) -> list[dict[str, Any]]:
    """Per-frame rows: for every method and dims 2/3, the four metrics and the latency.

    The window of every frame is ``cfg.bev`` at the frame's radar height (ground-referenced
    configs), so every row of a frame is scored against the same reference. ``observe``, if
    given, sees every (frame id, method, points, reference, 2D distance of each point to the
    reference) scored (e.g. a :class:`ConfidenceRecorder`). ``attributes`` False feeds the
    methods x, y, z only, as a radar driver without RCS and Doppler fields would.
    """
    from tqdm import tqdm

    rows: list[dict[str, Any]] = []
    idx = frames_to_score(len(dataset), every, limit)
    for i in tqdm(idx, desc="evaluate", unit="frame", disable=not progress):
        frame = dataset[i]
        if frame.pose is None or frame.lidar is None:
            continue
        bev = cfg.bev.in_radar_frame(frame.radar_height)
        hist = dataset.history(i, cfg.bev.num_frames)
        clouds, poses = [dataset.radar(j) for j in hist], [dataset.pose(j) for j in hist]
        if not attributes:
            clouds = [np.asarray(c)[:, :3] for c in clouds]
        ref = lidar_reference(frame.lidar, frame.T_radar_lidar, bev, cfg.ground)
        raw = radar_input_points(clouds, poses, bev, attributes=False)
        raw = raw[in_bev_box(raw, bev)]
        sample = Sample(frame.frame_id, clouds, poses, frame.radar_height, bev, raw)
        outputs = {"radar": (raw, 0.0)}
        for name, method in methods.items():
            t0 = time.perf_counter()
            pts = method(sample)
            seconds = time.perf_counter() - t0
            if isinstance(pts, tuple):  # (points, seconds): a method that reuses a result
                pts, seconds = pts
            outputs[name] = (pts, seconds)
        for name, (pts, seconds) in outputs.items():
            row: dict[str, Any] = {
                "frame": frame.frame_id,
                "sequence": frame.sequence,
                "fill": len(hist),  # frames in the buffer
                "method": name,
                "points": len(pts),
                "latency_ms": seconds * 1000.0,
                "ref_points": len(ref),
            }
            # 2D: the two nearest-neighbour queries once, for the metrics and the observer
            d_pr = nn_distances(pts[:, :3], ref[:, :3], dims=2)
            m = metrics_from_distances(d_pr, nn_distances(ref[:, :3], pts[:, :3], dims=2))
            row.update({f"{k}_2d": m[k] for k in METRICS})
            m = cloud_metrics(pts[:, :3], ref[:, :3], dims=3)
            row.update({f"{k}_3d": m[k] for k in METRICS})
            if observe is not None:
                observe(frame.frame_id, name, pts, ref, d_pr)
            rows.append(row)
    return rows


def _mean(values: Sequence[float]) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else math.nan


def summary_table(rows: list[dict[str, Any]], dims: Sequence[int] = (2, 3)) -> str:
    """Markdown table: per method, mean metrics over the scored frames, points, latency."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    head = ["method"] + [f"{k.upper()} {d}D" for d in dims for k in METRICS]
    head += ["points", "latency ms (median)", "frames", "unscored"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in methods:
        rs = [r for r in rows if r["method"] == m]
        cells = [m] + [f"{_mean([r[f'{k}_{d}d'] for r in rs]):.3f}" for d in dims for k in METRICS]
        cells.append(f"{_mean([r['points'] for r in rs]):.0f}")
        lat = np.median([r["latency_ms"] for r in rs]) if rs else math.nan
        # Frames with an empty cloud have NaN metrics (core.metrics policy): counted, not averaged.
        unscored = sum(not math.isfinite(r["cd_2d"]) for r in rs)
        timed = m != "radar" and m not in CLASSICAL
        cells += [f"{lat:.1f}" if timed else "-", str(len(rs)), str(unscored)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(rows: list[dict[str, Any]], path: str | Path) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["frame"])
        writer.writeheader()
        writer.writerows(rows)
    return path


def write_cdf_plot(rows: list[dict[str, Any]], path: str | Path, dims: int = 2) -> Path:
    """Per-frame CDFs of CD and UCD for every method (lower and further left is better)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key in zip(axes, ("cd", "ucd"), strict=True):
        for m in dict.fromkeys(r["method"] for r in rows):
            v = np.sort([r[f"{key}_{dims}d"] for r in rows if r["method"] == m])
            v = v[np.isfinite(v)]
            ax.plot(v, np.arange(1, len(v) + 1) / max(len(v), 1), label=m)
        ax.set_xlabel(f"{key.upper()} {dims}D per frame (m)")
        ax.set_ylabel("fraction of frames")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    return path


# Where a model row's label names a decode setting of a sweep (model_methods' labels)
_SWEEP_MARKS = (" thr ", " p ", " far ", " floor ", " ramp ", " evidence ", " keep ")


def _settings(label: str) -> tuple[str, list[str]]:
    """A model row's label split into the model and step count and its swept settings."""
    cuts = sorted(i for k in _SWEEP_MARKS if (i := label.find(k)) > 0)
    if not cuts:
        return label, []
    ends = [*cuts[1:], len(label)]
    return label[: cuts[0]], [label[a:b].strip() for a, b in zip(cuts, ends, strict=True)]


def sweep_groups(methods: list[str]) -> dict[str, list[tuple[str, str]]]:
    """Model rows grouped by the model and step count they decode, in order: ``{group:
    [(method, the setting it sweeps, e.g. "p x2.5"), ...]}``. Where rows sweep several
    settings (e.g. threshold scales and keep radii), each line runs along the first setting
    that varies and the others name its group ("model 1 steps keep 0.5 m"); a row without a
    swept setting is a group of one with an empty setting."""
    parsed = {m: _settings(m) for m in methods if m.startswith("model")}
    by_model: dict[str, list[str]] = {}
    for m, (model, _) in parsed.items():
        by_model.setdefault(model, []).append(m)
    groups: dict[str, list[tuple[str, str]]] = {}
    for model, rows in by_model.items():
        lists = [parsed[m][1] for m in rows]
        width = min(len(x) for x in lists)
        varying = [i for i in range(width) if len({x[i] for x in lists}) > 1]
        for m, settings in zip(rows, lists, strict=True):
            if not varying:  # one row, or rows that differ in nothing swept
                groups.setdefault(model, []).append((m, " ".join(settings)))
                continue
            i = varying[0]
            rest = " ".join(x for j, x in enumerate(settings) if j != i)
            groups.setdefault(f"{model} {rest}".strip(), []).append((m, settings[i]))
    return groups


def write_tradeoff_plot(rows: list[dict[str, Any]], path: str | Path, dims: int = 2) -> Path:
    """Every method's mean (UCD, CD) as a point, lower left is better: raw radar and the
    classical rows as markers, each model's sweep (threshold scales, thresholds, evidence
    radii, ...) as a line through its settings, each labelled: where a model sits against
    the rows it must beat, and what its knobs trade."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def mean(m: str, key: str) -> float:
        return _mean([r[f"{key}_{dims}d"] for r in rows if r["method"] == m])

    methods = list(dict.fromkeys(r["method"] for r in rows))
    at = {m: (mean(m, "ucd"), mean(m, "cd")) for m in methods}
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for m in methods:
        if not m.startswith("model"):
            ax.plot(*at[m], "s", color="grey", ms=6)
            ax.annotate(m, at[m], fontsize=7, xytext=(4, 3), textcoords="offset points")
    for group, members in sweep_groups(methods).items():
        xs, ys = zip(*(at[m] for m, _ in members), strict=True)
        (line,) = ax.plot(xs, ys, "o-", ms=4, label=group)
        for (_, tag), x, y in zip(members, xs, ys, strict=True):
            if tag:
                ax.annotate(tag, (x, y), fontsize=7, color=line.get_color(), xytext=(4, -9),
                            textcoords="offset points")  # fmt: skip
    ax.margins(0.15)  # room for the labels of the outermost points
    ax.set_xlabel(f"UCD {dims}D, mean (m): LiDAR to cloud, coverage")
    ax.set_ylabel(f"CD {dims}D, mean (m)")
    ax.grid(alpha=0.3)
    if any(m.startswith("model") for m in methods):
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, Path(path))


class ConfidenceRecorder:
    """The data of the confidence calibration, gathered while ``evaluate_dataset`` scores.

    ``methods`` maps a method label (a model with an occupancy output, whose points carry
    their raw occupancy probability in a fifth column, :func:`model_methods`) to the model's
    inference config (its ``confidence_radius`` and its current ``confidence_calibration``).
    For each frame and such method it keeps each predicted point's raw probability and
    whether a reference LiDAR point lies within ``confidence_radius`` m of it in 2D, from
    the nearest-neighbour distances the 2D metrics already computed.
    """

    def __init__(self, methods: dict[str, Any]) -> None:
        self.methods = dict(methods)
        self._data: dict[str, list[tuple[str, np.ndarray, np.ndarray]]] = {m: [] for m in methods}

    def __call__(
        self,
        frame_id: str,
        method: str,
        points: np.ndarray,
        ref: np.ndarray,
        d_pred_ref: np.ndarray | None = None,
    ) -> None:
        """Record one scored cloud; ``d_pred_ref``: each point's 2D distance to the nearest
        reference point, if the caller has it already (as ``evaluate_dataset`` does)."""
        inference = self.methods.get(method)
        if inference is None or points.ndim != 2 or points.shape[1] < 5:
            return
        if d_pred_ref is None:
            d_pred_ref = nn_distances(points[:, :3], ref[:, :3], dims=2)
        hit = np.asarray(d_pred_ref) < inference.confidence_radius  # inf (no LiDAR): no hit
        self._data[method].append((frame_id, points[:, 4].astype(np.float64), hit))

    def samples(
        self, method: str, frames: set[str] | None = None
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """(raw probabilities, hits, frame count) of ``method`` over ``frames`` (default:
        all recorded)."""
        kept = [(p, h) for f, p, h in self._data.get(method, []) if frames is None or f in frames]
        if not kept:
            return np.zeros(0), np.zeros(0, bool), 0
        raw, hit = (np.concatenate(c) for c in zip(*kept, strict=True))
        return raw, hit, len(kept)


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None  # JSON has no NaN


def _slug(label: str) -> str:
    """A method label as a file name part (``model 2 steps p 0.3`` -> ``model_2_steps_p_0.3``)."""
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in label.strip()) or "model"


def write_reliability(
    recorder: ConfidenceRecorder, out: str | Path, frames: set[str] | None = None, bins: int = 10
) -> list[Path]:
    """For every recorded method: ``reliability_<label>.csv`` (per confidence bin: its range,
    the mean published confidence, the observed hit rate, the count), the fitted
    ``confidence_calibration_<label>.json`` (for ``export --confidence-calibration``) and
    one ``reliability.png`` for all of them. The published confidence is the raw probability
    through the model's own table (the identity if it has none); the fit is always on the
    raw probability, so it replaces that table. ``frames``: only these frames (those the
    evaluation kept). Returns the files written (none without a recorded method)."""
    import json

    from radar_diffusion_ros.core.confidence import (
        calibrate,
        calibration_error,
        fit_calibration,
        reliability,
    )
    from radar_diffusion_ros.io_utils import atomic_write_text

    out = Path(out)
    written: list[Path] = []
    curves: dict[str, Any] = {}
    for method, inference in recorder.methods.items():
        raw, hit, n_frames = recorder.samples(method, frames)
        published = calibrate(raw, inference.confidence_calibration)
        table = reliability(published, hit, bins)
        fit = fit_calibration(raw, hit)
        calibrated = reliability(calibrate(raw, fit.table), hit, bins)
        slug = _slug(method)
        path = out / f"reliability_{slug}.csv"
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["bin_low", "bin_high", "mean_confidence", "hit_rate", "count"])
            for b in table:
                w.writerow([f"{b.low:.2f}", f"{b.high:.2f}", f"{b.mean_confidence:.4f}",
                            f"{b.hit_rate:.4f}", b.count])  # fmt: skip
        written.append(path)
        doc = {
            "method": method,
            "radius_m": inference.confidence_radius,
            "points": int(raw.size),
            "frames": n_frames,
            "confidence_calibration": [list(r) for r in fit.table],
            "calibration_error_published": _finite(calibration_error(table)),
            "calibration_error_fitted_in_sample": _finite(calibration_error(calibrated)),
            "meaning": "rows [raw occupancy p, calibrated p]: P(a reference LiDAR point within "
            "radius_m (2D) of the point); embed with radar-diffusion export "
            "--confidence-calibration FILE",
        }
        path = out / f"confidence_calibration_{slug}.json"
        atomic_write_text(path, json.dumps(doc, indent=2) + "\n")
        written.append(path)
        curves[method] = (table, inference.confidence_radius)
    if curves:
        written.append(_reliability_plot(curves, out / "reliability.png"))
    return written


def _reliability_plot(curves: dict[str, Any], path: Path) -> Path:
    """Observed hit rate against the mean published confidence, one line per method, with
    the diagonal of a calibrated confidence."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.8, 4.2))
    ax.plot([0, 1], [0, 1], color="grey", lw=0.8, ls="--", label="calibrated")
    for method, (table, radius) in curves.items():
        x = [b.mean_confidence for b in table]
        y = [b.hit_rate for b in table]
        ax.plot(x, y, marker="o", ms=3, label=f"{method} (r {radius:g} m)")
    ax.set_xlabel("mean published confidence per bin")
    ax.set_ylabel("share with LiDAR within r (2D)")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
    return path
