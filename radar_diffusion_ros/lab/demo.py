"""The demo pipeline: a simulated drive through the ROS 2 node, scored against LiDAR.

simulate -> vod2bag -> the enhancer node in its own process (loopback, own domain) -> play
the bag into it -> record its output -> score the recorded clouds against LiDAR with the
drive bag's frames (``BagDataset(drive, enhanced_bag=recorded)``, as ``evaluate --bag``
does) -> BEV and top-down pictures -> ``report.md``. ``radar-diffusion demo`` parses its
arguments, calls :func:`run_demo` and prints.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.errors import InputError, ModelError
from radar_diffusion_ros.io_utils import atomic_write_text
from radar_diffusion_ros.topics import (
    DIAGNOSTICS_TOPIC,
    ENHANCED_FIELDS,
    ENHANCED_TOPIC,
    RADAR_TOPIC,
)

__all__ = ["DemoResult", "DemoSettings", "run_demo", "write_report"]


@dataclass(frozen=True)
class DemoSettings:
    """What ``radar-diffusion demo`` runs: ``sim_seed`` picks the simulated drive (a seed
    never used in training), ``seed`` is the node's sampling seed."""

    out: Path = Path("demo_output")
    frames: int = 150
    sim_seed: int = 7
    model: Path | None = None
    steps: int = 0
    seed: int = 0
    rate: float = 1.0
    domain_id: int | None = None
    # Real datasets (PATH or PATH#A:B) to score offline with the same model beside raw radar
    # and the classical rows; empty: none (e.g. when no real data is on the machine).
    real: tuple[str, ...] = ()


@dataclass
class DemoResult:
    """The scored rows, what the node reported, and the seconds of each stage."""

    settings: DemoSettings
    model_path: Path
    config: Any
    domain_id: int
    rows: list[dict[str, Any]] = field(default_factory=list)
    real_rows: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    diagnostics: dict[str, str] = field(default_factory=dict)
    played: int = 0  # radar messages played into the node
    recorded: int = 0  # enhanced clouds recorded from it
    frames_in: int = 0  # radar frames of the drive
    left_out: int = 0  # of those, frames the node gave no cloud (not scored)
    pictures: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)


def _clean(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


def latencies(recorded: Path, radar: str, enhanced: str) -> dict[str, float]:
    """Per frame id, ms from the radar message reaching the recorder to its enhanced cloud
    reaching it (both stamped on receipt by the same process): end to end through DDS."""
    from rosbags.highlevel import AnyReader

    from radar_diffusion_ros.bags.dataset import frame_name

    seen: dict[str, dict[tuple[int, int], int]] = {radar: {}, enhanced: {}}
    with AnyReader([recorded]) as reader:
        conns = [c for c in reader.connections if c.topic in seen]
        for conn, t, raw in reader.messages(connections=conns):
            s = reader.deserialize(raw, conn.msgtype).header.stamp
            seen[conn.topic].setdefault((s.sec, s.nanosec), t)
    return {
        frame_name(*k): (t - seen[radar][k]) / 1e6
        for k, t in seen[enhanced].items()
        if k in seen[radar]
    }


def _pictures(ds: Any, cfg: Any, out: Path, radar_height: float | None = None) -> list[str]:
    """BEV comparisons and top-down renders of four frames spread over the drive."""
    from radar_diffusion_ros.core.bev import rasterise
    from radar_diffusion_ros.runtime.pipeline import lidar_bev, lidar_reference, radar_bev
    from radar_diffusion_ros.runtime.pipeline import radar_input_points as radar_points
    from radar_diffusion_ros.viz import bev_panel, render_top_down, write_png

    bev = cfg.bev.in_radar_frame(radar_height)
    n, pictures = len(ds), []
    for i in sorted({n // 4, n // 2, (3 * n) // 4, n - 1}):
        frame, enhanced = ds[i], ds.enhanced(i)
        if frame.pose is None or frame.lidar is None or enhanced is None:
            continue
        hist = ds.history(i, cfg.bev.num_frames)
        clouds, poses = [ds.radar(j) for j in hist], [ds.pose(j) for j in hist]
        lidar = lidar_reference(frame.lidar, frame.T_radar_lidar, bev, cfg.ground)
        panels = [
            ("radar, 5 frames", radar_bev(clouds, poses, bev)),
            ("enhanced (node)", rasterise(enhanced[:, :3], bev)),
            ("LiDAR", lidar_bev(frame.lidar, frame.T_radar_lidar, bev, cfg.ground)),
        ]
        renders = [
            ("radar, 5 frames", radar_points(clouds, poses, bev)),
            ("enhanced (node)", enhanced),
            ("LiDAR", lidar),
        ]
        name = frame.frame_id.replace(".", "_")
        pictures.append(write_png(out / f"bev_{name}.png", bev_panel(panels)).name)
        pictures.append(write_png(out / f"topdown_{name}.png", render_top_down(renders)).name)
    return pictures


def score_real(
    model_path: Path, sources: tuple[str, ...], seed: int = 0
) -> dict[str, list[dict[str, Any]]]:
    """Per-frame rows of raw radar, the classical rows and the model on real dataset folders
    (``PATH`` or ``PATH#A:B``), offline, with the model's own window at each frame's mount."""
    from radar_diffusion_ros.datasets import open_dataset, split_source
    from radar_diffusion_ros.lab.evaluation import (
        classical_methods,
        evaluate_dataset,
        model_methods,
    )
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    enh = Enhancer.from_file(model_path, seed=seed)
    out = {}
    for source in sources:
        path, frames = split_source(source)
        ds = open_dataset(path, frames=frames)
        methods = {**classical_methods(), **model_methods(enh, "model")}
        out[source] = evaluate_dataset(ds, enh.config, methods)
    return out


def run_demo(settings: DemoSettings, log: Callable[[str], None] = lambda _line: None) -> DemoResult:
    """Run the whole demo into ``settings.out`` (see the module docstring); ``log`` gets
    one line per stage. SIGINT and SIGTERM unwind as KeyboardInterrupt while it runs, so
    the node is stopped and no half-written bag is left."""
    from radar_diffusion_ros.bags.dataset import BagDataset
    from radar_diffusion_ros.bags.reader import last_diagnostics
    from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag
    from radar_diffusion_ros.datasets.vod import VoDDataset
    from radar_diffusion_ros.lab.evaluation import (
        classical_methods,
        evaluate_dataset,
        write_cdf_plot,
        write_csv,
    )
    from radar_diffusion_ros.lab.simulator import SensorRandomisation, SimConfig, simulate
    from radar_diffusion_ros.ros.live import enhance_live
    from radar_diffusion_ros.ros.play import require_rclpy
    from radar_diffusion_ros.runtime.enhancer import default_model_path
    from radar_diffusion_ros.runtime.export import load_model
    from radar_diffusion_ros.runtime.ingest import NodeConfig

    s = settings
    require_rclpy()  # before minutes of simulation, not after
    if s.frames < 2:
        raise InputError(f"--frames must be >= 2, got {s.frames}")
    model_path = Path(s.model) if s.model else default_model_path()
    if not model_path.is_file():
        raise ModelError(f"{model_path}: no model file (the demo runs the node on a model)")
    cfg = load_model(model_path).config
    domain = s.domain_id if s.domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "42"))
    out = Path(s.out)
    out.mkdir(parents=True, exist_ok=True)
    sim, drive, recorded = out / "sim", out / "drive", out / "recorded"
    for path in (sim, drive, recorded):
        _clean(path)
    old = {g: signal.signal(g, signal.default_int_handler) for g in (signal.SIGINT, signal.SIGTERM)}
    timings: dict[str, float] = {}
    t_all = time.monotonic()
    try:
        log(f"[1/5] simulating {s.frames} frames (simulator seed {s.sim_seed}) -> {sim}")
        t = time.monotonic()
        # One car: a View-of-Delft-like rig (low radar, 64-beam LiDAR), its mount height
        # handed to the node as radar_height.
        sim_cfg = SimConfig(sensors=dataclasses.replace(SensorRandomisation(), astyx_share=0.0))
        simulate(sim, frames=s.frames, seed=s.sim_seed, config=sim_cfg)
        log(f"[2/5] vod2bag -> {drive}")
        sim_ds = VoDDataset(sim)
        radar_height = sim_ds.radar_height(0)
        convert_vod_to_bag(sim_ds, drive)
        timings["simulate + vod2bag"] = time.monotonic() - t

        params = {
            "model_path": str(model_path.resolve()),
            "sampling_steps": int(s.steps),
            "seed": int(s.seed),
            "radar_height": float(radar_height),
        }
        log(
            f"[3/5] enhancer node ({model_path.name}, ROS_DOMAIN_ID {domain}, loopback); "
            f"playing {drive.name} at up to {s.rate:g}x, recording {ENHANCED_TOPIC}"
        )
        live = enhance_live(
            drive,
            recorded,
            params,
            domain,
            out / "node.log",
            rate=s.rate,
            record_topics=(RADAR_TOPIC, ENHANCED_TOPIC, DIAGNOSTICS_TOPIC),
            pace=True,
            progress=True,
        )
        timings["node start-up (import, load, warm-up)"] = live.seconds["node_start"]
        timings["play + record"] = live.seconds["play"] + live.seconds["drain"]
        diag = last_diagnostics(recorded)
        latency = latencies(recorded, RADAR_TOPIC, ENHANCED_TOPIC)

        log("[4/5] evaluating the node's clouds against ground-removed LiDAR")
        t = time.monotonic()
        label = f"enhanced (node, {diag.get('sampling_steps', '?')} steps)"
        with BagDataset(
            drive,
            enhanced_topic=ENHANCED_TOPIC,
            enhanced_bag=recorded,
            options=NodeConfig(num_frames=cfg.bev.num_frames, radar_height=radar_height),
            progress=True,
        ) as ds:
            index = {fid: i for i, fid in enumerate(ds.frame_ids)}
            empty = np.zeros((0, len(ENHANCED_FIELDS)), np.float32)

            def node_cloud(s: Any) -> np.ndarray:
                pts = ds.enhanced(index[s.frame_id])
                return empty if pts is None else pts

            rows = evaluate_dataset(ds, cfg, {**classical_methods(), label: node_cloud})
            # Like `evaluate --bag`: frames the node gave no cloud (dropped) are left out.
            keep = {fid for fid, i in index.items() if ds.enhanced(i) is not None}
            left_out = len({r["frame"] for r in rows} - keep)
            rows = [r for r in rows if r["frame"] in keep]
            if not rows:
                raise InputError(f"{recorded}: the node enhanced no frame (see {out}/node.log)")
            for r in rows:
                if r["method"] == label:
                    r["latency_ms"] = latency.get(r["frame"], float("nan"))
            write_csv(rows, out / "per_frame.csv")
            write_cdf_plot(rows, out / "cdf_2d.png")
            timings["evaluate"] = time.monotonic() - t

            log("[5/5] pictures and report")
            t = time.monotonic()
            pictures = _pictures(ds, cfg, out, radar_height)
            frames_in = len(ds)
        timings["pictures"] = time.monotonic() - t
        real_rows = {}
        if s.real:
            log(f"[+] scoring {model_path.name} on real frames: {', '.join(s.real)}")
            t = time.monotonic()
            real_rows = score_real(model_path, s.real, s.seed)
            timings["real frames (offline)"] = time.monotonic() - t
    finally:
        for signum, handler in old.items():
            signal.signal(signum, handler)
    timings["total"] = time.monotonic() - t_all
    result = DemoResult(settings=s, model_path=model_path, config=cfg, domain_id=domain)
    result.rows, result.diagnostics, result.pictures, result.timings = rows, diag, pictures, timings
    result.real_rows = real_rows
    result.played = live.played.get(RADAR_TOPIC, 0)
    result.recorded = live.recorded.get(ENHANCED_TOPIC, 0)
    result.frames_in, result.left_out = frames_in, left_out
    write_report(result)
    return result


def _real_section(r: DemoResult) -> list[str]:
    from radar_diffusion_ros.lab.evaluation import summary_table

    if not r.real_rows:
        return [
            "Real frames: none given (`demo --real PATH[#A:B]`, e.g. Astyx HiRes2019 frames "
            "300-399, a validation block; `make demo` adds it when data/astyx exists).",
            "",
        ]
    lines = []
    for source, rows in r.real_rows.items():
        lines += [
            f"Real frames, `{source}`: the same model offline (`Enhancer`, single radar "
            "frames at each dataset's own mount height) beside raw radar and the classical "
            "rows, against the dataset's ground-removed LiDAR:",
            "",
            summary_table(rows),
            "",
        ]
    return lines


def write_report(result: DemoResult) -> Path:
    """``report.md`` in the demo's folder: the metrics table, counters, stage times and
    pictures."""
    from radar_diffusion_ros.lab.evaluation import summary_table

    r, s, cfg, diag = result, result.settings, result.config, result.diagnostics
    lines = [
        "# radar_diffusion_ros demo",
        "",
        f"A simulated drive of {s.frames} frames (simulator seed {s.sim_seed}, never used in "
        f"training) was written to the rosbag2 `drive/`; its radar and odometry were "
        f"played into the `radar_enhancer` node, running as its own process on "
        f"`{r.model_path.name}` ({cfg.model.kind}, preset {cfg.model.preset}, "
        f"{diag.get('sampling_steps', '?')} sampling steps, sampling seed {s.seed}), over DDS "
        f"on loopback (ROS_DOMAIN_ID {r.domain_id}); its `{ENHANCED_TOPIC}` was recorded to "
        "`recorded/` and scored like `evaluate --bag`, frame by frame against the drive's "
        "LiDAR.",
        "",
        "Reference: LiDAR with the ground removed (Patchwork++), in the radar frame, cropped to "
        "the +-60 deg FOV and the 30 x 30 m BEV box. Distances in metres; lower is better. "
        "Latency: a radar message reaching the recorder to its enhanced cloud reaching it "
        "(end to end through DDS and the node).",
        "",
        summary_table(r.rows),
        "",
        f"Radar frames played: {r.played}; enhanced clouds recorded: {r.recorded}; the node's "
        f"own counters: frames in {diag.get('frames_in', '?')}, out "
        f"{diag.get('frames_out', '?')}, dropped {diag.get('frames_dropped', '?')}, skipped "
        f"{diag.get('frames_skipped', '?')}, median latency "
        f"{diag.get('latency_ms_median', '?')} ms (its own clock: arrival to publish). "
        f"Scored: {r.frames_in - r.left_out} of the {r.frames_in} radar frames (those "
        "without a cloud from the node are left out).",
        "",
        *_real_section(r),
        "| stage | seconds |",
        "|---|---|",
        *(f"| {k} | {v:.1f} |" for k, v in r.timings.items()),
        "",
        "![CDF of per-frame CD and UCD](cdf_2d.png)",
        "",
        *(f"![{p}]({p})" for p in r.pictures),
    ]
    return atomic_write_text(Path(s.out) / "report.md", "\n".join(lines) + "\n")
