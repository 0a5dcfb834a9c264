"""`radar-diffusion demo`: the main job on embedded default data, into demo_output/."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="simulate a drive, enhance it with the shipped model, report metrics and pictures",
        description="Simulates a short urban drive (a seed never used in training), builds "
        "the 5-frame radar BEVs and the LiDAR BEVs, enhances the radar with the shipped model "
        "and writes BEV comparison PNGs, top-down renders and a metrics report.",
    )
    p.add_argument("--out", default="demo_output", help="output folder")
    p.add_argument("--frames", type=int, default=30, help="frames to simulate")
    p.add_argument("--seed", type=int, default=7, help="simulator seed (held out of training)")
    p.add_argument("--model", default=None, help="exported model (default: the shipped one)")
    p.add_argument("--steps", type=int, default=None, help="sampling steps (default: model's)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import shutil
    from pathlib import Path

    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.datasets.simulator import simulate
    from radar_diffusion_ros.datasets.vod import VoDDataset
    from radar_diffusion_ros.enhancer import Enhancer, default_model_path
    from radar_diffusion_ros.evaluation import (
        evaluate_dataset,
        summary_table,
        write_cdf_plot,
        write_csv,
    )
    from radar_diffusion_ros.pipeline import (
        lidar_bev,
        lidar_reference,
        radar_bev,
        radar_input_points,
    )
    from radar_diffusion_ros.viz import bev_panel, render_top_down, write_png

    out = Path(args.out)
    sim = out / "sim"
    if sim.exists():
        shutil.rmtree(sim)
    out.mkdir(parents=True, exist_ok=True)
    print(f"[1/4] simulating {args.frames} frames (seed {args.seed}) -> {sim}")
    simulate(sim, frames=args.frames, seed=args.seed)
    ds = VoDDataset(sim)

    model_path = Path(args.model) if args.model else default_model_path()
    enh = Enhancer.from_file(model_path, steps=args.steps) if model_path.is_file() else None
    cfg = enh.config if enh else Config()
    methods = {}
    if enh is not None:
        methods[f"enhanced ({enh.steps} steps)"] = lambda _f, c, p: enh.enhance(c, p).points
        print(f"[2/4] enhancing with {model_path.name}, {enh.steps} sampling steps")
    else:
        print(f"[2/4] no model at {model_path}: raw radar vs LiDAR only")
    rows = evaluate_dataset(ds, cfg, methods)
    write_csv(rows, out / "per_frame.csv")
    write_cdf_plot(rows, out / "cdf_2d.png")

    print("[3/4] pictures")
    pictures = []
    for i in sorted({len(ds) // 4, len(ds) // 2, (3 * len(ds)) // 4, len(ds) - 1}):
        frame = ds[i]
        hist = ds.history(i, cfg.bev.num_frames)
        clouds, poses = [ds.radar(j) for j in hist], [ds.pose(j) for j in hist]
        panels = [("radar, 5 frames", radar_bev(clouds, poses, cfg.bev))]
        renders = [("radar, 5 frames", radar_input_points(clouds, poses, cfg.bev))]
        if enh is not None:
            res = enh.enhance(clouds, poses)
            panels.append(("enhanced", res.bev))
            renders.append(("enhanced", res.points))
        panels.append(("LiDAR", lidar_bev(frame.lidar, frame.T_radar_lidar, cfg.bev, cfg.ground)))
        renders.append(
            ("LiDAR", lidar_reference(frame.lidar, frame.T_radar_lidar, cfg.bev, cfg.ground))
        )
        bev_png = write_png(out / f"bev_{frame.frame_id}.png", bev_panel(panels))
        top_png = write_png(out / f"topdown_{frame.frame_id}.png", render_top_down(renders))
        pictures += [bev_png.name, top_png.name]

    print("[4/4] report")
    table = summary_table(rows)
    model_line = (
        f"Model: `{model_path}` ({enh.config.model.kind}, preset {enh.config.model.preset}, "
        f"{enh.steps} steps, seed {enh.seed})."
        if enh
        else "No model was found, so only raw radar is scored."
    )
    report = [
        "# radar_diffusion_ros demo",
        "",
        f"Simulated drive: {len(ds)} frames, seed {args.seed}. {model_line}",
        "Reference: LiDAR with the ground removed (Patchwork++), in the radar frame, cropped to "
        "the +-60 deg FOV and the 30 x 30 m BEV box. Distances in metres; lower is better.",
        "",
        table,
        "",
        "![CDF of per-frame CD and UCD](cdf_2d.png)",
        "",
    ] + [f"![{p}]({p})" for p in pictures]
    (out / "report.md").write_text("\n".join(report) + "\n")
    print(table)
    print(f"wrote {out}/report.md")
    return 0
