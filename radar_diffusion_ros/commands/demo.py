"""`radar-diffusion demo`: the main job, live: a simulated drive through the ROS 2 node.

simulate -> vod2bag -> the enhancer node in its own process (loopback, own domain) -> play
the bag into it -> record its output -> evaluate the recorded clouds against LiDAR ->
demo_output/report.md with the metrics, BEV comparisons and top-down renders.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="simulate a drive, run it through the ROS 2 enhancer node, report metrics and "
        "pictures",
        description="Simulates a short urban drive (a seed never used in training), writes it "
        "to a rosbag2, starts the enhancer node as its own process (DDS on loopback), plays "
        "the bag's radar and odometry into it, records the node's /radar/enhanced_points and "
        "scores them against ground-removed LiDAR like `evaluate --bag`. Writes report.md, "
        "per_frame.csv, BEV comparison PNGs, top-down renders and a CDF plot into --out.",
    )
    p.add_argument("--out", default="demo_output", help="output folder")
    p.add_argument("--frames", type=int, default=150, help="frames to simulate (10 Hz)")
    p.add_argument("--seed", type=int, default=7, help="simulator seed (held out of training)")
    p.add_argument("--model", default=None, help="exported model (default: the shipped one)")
    p.add_argument("--steps", type=int, default=0, help="sampling steps (0: the model's)")
    p.add_argument("--sample-seed", type=int, default=0, help="the node's sampling seed")
    p.add_argument(
        "--rate",
        type=float,
        default=1.0,
        help="playback speed bound; each radar frame also waits for the previous output, so "
        "none is dropped however slow the machine (default 1.0)",
    )
    p.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID of the demo's DDS traffic (default: $ROS_DOMAIN_ID, else 42)",
    )
    p.set_defaults(func=run)


def _clean(path: Path) -> None:
    import shutil

    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


def _latencies(recorded: Path, radar: str, enhanced: str) -> dict[str, float]:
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


def run(args: argparse.Namespace) -> int:
    import signal
    import time

    import numpy as np

    from radar_diffusion_ros.bags.dataset import BagDataset
    from radar_diffusion_ros.bags.live import (
        ENHANCED_TOPIC,
        enhance_live,
        last_diagnostics,
        with_topics,
    )
    from radar_diffusion_ros.bags.play import require_rclpy
    from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag
    from radar_diffusion_ros.core.bev import rasterise
    from radar_diffusion_ros.datasets.simulator import simulate
    from radar_diffusion_ros.datasets.vod import VoDDataset
    from radar_diffusion_ros.enhancer import default_model_path
    from radar_diffusion_ros.errors import InputError, ModelError
    from radar_diffusion_ros.evaluation import (
        evaluate_dataset,
        summary_table,
        write_cdf_plot,
        write_csv,
    )
    from radar_diffusion_ros.export import load_model
    from radar_diffusion_ros.ingest import NodeConfig
    from radar_diffusion_ros.io_utils import atomic_write_text
    from radar_diffusion_ros.pipeline import lidar_bev, lidar_reference, radar_bev
    from radar_diffusion_ros.pipeline import radar_input_points as radar_points
    from radar_diffusion_ros.viz import bev_panel, render_top_down, write_png

    require_rclpy()  # before minutes of simulation, not after
    if args.frames < 2:
        raise InputError(f"--frames must be >= 2, got {args.frames}")
    model_path = Path(args.model) if args.model else default_model_path()
    if not model_path.is_file():
        raise ModelError(f"{model_path}: no model file (the demo runs the node on a model)")
    cfg = load_model(model_path).config
    domain = args.domain_id if args.domain_id is not None else int(os.environ.get(
        "ROS_DOMAIN_ID", "42"
    ))  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sim, drive, recorded = out / "sim", out / "drive", out / "recorded"
    scored = out / f".scored-{os.getpid()}"  # drive + recorded clouds; removed at the end
    for path in (sim, drive, recorded, scored):
        _clean(path)
    # SIGINT and SIGTERM unwind as KeyboardInterrupt (also where a launcher left SIGINT
    # ignored), so the node is stopped and no half-written bag is left.
    old = {s: signal.signal(s, signal.default_int_handler) for s in (signal.SIGINT, signal.SIGTERM)}
    timings: dict[str, float] = {}
    t_all = time.monotonic()
    try:
        print(f"[1/5] simulating {args.frames} frames (seed {args.seed}) -> {sim}")
        t = time.monotonic()
        simulate(sim, frames=args.frames, seed=args.seed)
        print(f"[2/5] vod2bag -> {drive}")
        convert_vod_to_bag(VoDDataset(sim), drive)
        timings["simulate + vod2bag"] = time.monotonic() - t

        params = {
            "model_path": str(model_path.resolve()),
            "sampling_steps": int(args.steps),
            "seed": int(args.sample_seed),
        }
        print(
            f"[3/5] enhancer node ({model_path.name}, ROS_DOMAIN_ID {domain}, loopback); "
            f"playing {drive.name} at up to {args.rate:g}x, recording {ENHANCED_TOPIC}"
        )
        live = enhance_live(
            drive,
            recorded,
            params,
            domain,
            out / "node.log",
            rate=args.rate,
            record_topics=("/radar/points", ENHANCED_TOPIC, "/diagnostics"),
            pace=True,
            progress=True,
        )
        timings["node start-up (import, load, warm-up)"] = live.seconds["node_start"]
        timings["play + record"] = live.seconds["play"] + live.seconds["drain"]
        diag = last_diagnostics(recorded)
        latency = _latencies(recorded, "/radar/points", ENHANCED_TOPIC)
        with_topics(drive, recorded, scored)

        print("[4/5] evaluating the node's clouds against ground-removed LiDAR")
        t = time.monotonic()
        options = NodeConfig(num_frames=cfg.bev.num_frames)
        label = f"enhanced (node, {diag.get('sampling_steps', '?')} steps)"
        with BagDataset(
            scored, enhanced_topic=ENHANCED_TOPIC, options=options, progress=True
        ) as ds:
            index = {fid: i for i, fid in enumerate(ds.frame_ids)}
            empty = np.zeros((0, 4), np.float32)

            def node_cloud(fid: str, _clouds: Any, _poses: Any) -> np.ndarray:
                pts = ds.enhanced(index[fid])
                return empty if pts is None else pts

            rows = evaluate_dataset(ds, cfg, {label: node_cloud})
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

            print("[5/5] pictures and report")
            t = time.monotonic()
            n, pictures = len(ds), []
            for i in sorted({n // 4, n // 2, (3 * n) // 4, n - 1}):
                frame, enhanced = ds[i], ds.enhanced(i)
                if frame.pose is None or frame.lidar is None or enhanced is None:
                    continue
                hist = ds.history(i, cfg.bev.num_frames)
                clouds, poses = [ds.radar(j) for j in hist], [ds.pose(j) for j in hist]
                lidar = lidar_reference(frame.lidar, frame.T_radar_lidar, cfg.bev, cfg.ground)
                panels = [
                    ("radar, 5 frames", radar_bev(clouds, poses, cfg.bev)),
                    ("enhanced (node)", rasterise(enhanced[:, :3], cfg.bev)),
                    ("LiDAR", lidar_bev(frame.lidar, frame.T_radar_lidar, cfg.bev, cfg.ground)),
                ]
                renders = [
                    ("radar, 5 frames", radar_points(clouds, poses, cfg.bev)),
                    ("enhanced (node)", enhanced),
                    ("LiDAR", lidar),
                ]
                name = frame.frame_id.replace(".", "_")
                pictures.append(write_png(out / f"bev_{name}.png", bev_panel(panels)).name)
                pictures.append(
                    write_png(out / f"topdown_{name}.png", render_top_down(renders)).name
                )
            frames_in = len(ds)
        timings["pictures"] = time.monotonic() - t
    finally:
        for signum, handler in old.items():
            signal.signal(signum, handler)
        _clean(scored)
    timings["total"] = time.monotonic() - t_all

    table = summary_table(rows)
    played = live.played.get("/radar/points", 0)
    got = live.recorded.get(ENHANCED_TOPIC, 0)
    lines = [
        "# radar_diffusion_ros demo",
        "",
        f"A simulated drive of {args.frames} frames (seed {args.seed}, never used in "
        f"training) was written to the rosbag2 `{drive.name}/`; its radar and odometry were "
        f"played into the `radar_enhancer` node, running as its own process on "
        f"`{model_path.name}` ({cfg.model.kind}, preset {cfg.model.preset}, "
        f"{diag.get('sampling_steps', '?')} sampling steps, seed {args.sample_seed}), over DDS "
        f"on loopback (ROS_DOMAIN_ID {domain}); its `{ENHANCED_TOPIC}` was recorded to "
        f"`{recorded.name}/` and scored like `evaluate --bag` on the drive plus the recorded "
        "clouds (the layout `enhance-bag` writes).",
        "",
        "Reference: LiDAR with the ground removed (Patchwork++), in the radar frame, cropped to "
        "the +-60 deg FOV and the 30 x 30 m BEV box. Distances in metres; lower is better. "
        "Latency: a radar message reaching the recorder to its enhanced cloud reaching it "
        "(end to end through DDS and the node).",
        "",
        table,
        "",
        f"Radar frames played: {played}; enhanced clouds recorded: {got}; the node's own "
        f"counters: frames in {diag.get('frames_in', '?')}, out {diag.get('frames_out', '?')}, "
        f"dropped {diag.get('frames_dropped', '?')}, skipped {diag.get('frames_skipped', '?')}, "
        f"median latency {diag.get('latency_ms_median', '?')} ms (its own clock: arrival to "
        f"publish). Scored: {frames_in - left_out} of the {frames_in} radar frames (those "
        "without a cloud from the node are left out).",
        "",
        "| stage | seconds |",
        "|---|---|",
        *(f"| {k} | {v:.1f} |" for k, v in timings.items()),
        "",
        "![CDF of per-frame CD and UCD](cdf_2d.png)",
        "",
        *(f"![{p}]({p})" for p in pictures),
    ]
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    print(table)
    print(f"{got} of {played} radar frames enhanced by the node; {timings['total']:.0f} s in all")
    print(f"wrote {out}/report.md")
    return 0
