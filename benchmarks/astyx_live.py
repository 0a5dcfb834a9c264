"""The node, live, on an astyx2bag drive, and its scores beside `evaluate --dataset --drives`.

    .venv/bin/python benchmarks/astyx_live.py replay runs/astyx_drive_300.mcap runs/astyx_live \
        [--model M] [--domain 101] [--rate 10]
    .venv/bin/radar-diffusion evaluate --bag runs/astyx_live/scored --radar-height 1.55 \
        --figures 0 --out runs/astyx_live/eval
    .venv/bin/radar-diffusion evaluate --dataset data/astyx/dataset_astyx_hires2019 \
        --frames 300:400 --drives --figures 0 --out runs/offline_drives
    .venv/bin/python benchmarks/astyx_live.py compare data/astyx/dataset_astyx_hires2019 \
        --frames 300:400 runs/astyx_live/eval/per_frame.csv runs/offline_drives/per_frame.csv

``replay``: the node in its own process (DDS on loopback, ROS_DOMAIN_ID ``--domain``) with
doppler_ambiguity 10.3936 and radar_height 1.55, the bag's radar and odometry played into
it paced (each frame waits for the previous one's cloud, so none is dropped and ``--rate`` is
only an upper bound), its clouds and diagnostics recorded to OUT/recording, and OUT/scored:
the bag plus the recorded clouds (``bags.recording.merge_recording``), which `evaluate --bag`
reads. ``compare``: the two per-frame tables on the frames both scored (bag frames named
back to Astyx numbers by ``astyx2bag.drive_plan``), means and the largest per-frame gap.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from radar_diffusion_ros.bags.astyx2bag import ASTYX_DOPPLER_AMBIGUITY, drive_plan
from radar_diffusion_ros.datasets import parse_frames
from radar_diffusion_ros.datasets.astyx import ASTYX_RADAR_HEIGHT

KEYS = ("cd_2d", "ucd_2d", "cd_3d", "ucd_3d")


def replay(args: argparse.Namespace) -> None:
    from radar_diffusion_ros.bags.reader import last_diagnostics
    from radar_diffusion_ros.bags.recording import merge_recording
    from radar_diffusion_ros.ros.live import enhance_live
    from radar_diffusion_ros.topics import ENHANCED_TOPIC, RADAR_TOPIC

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = {
        "seed": args.seed,
        "doppler_ambiguity": ASTYX_DOPPLER_AMBIGUITY,
        "radar_height": ASTYX_RADAR_HEIGHT,
    }
    if args.model:
        params["model_path"] = str(Path(args.model).resolve())
    if args.threads:
        params["torch_threads"] = args.threads
    live = enhance_live(
        args.bag,
        out / "recording",
        params,
        args.domain,
        out / "node.log",
        rate=args.rate,
        pace=True,
        progress=True,
    )
    merge_recording(args.bag, out / "recording", out / "scored")
    diag = last_diagnostics(out / "recording")
    keys = ("frames_in", "frames_out", "frames_dropped", "frames_without_odometry")
    report = {
        "sent": live.played.get(RADAR_TOPIC, 0),
        "answered": live.recorded.get(ENHANCED_TOPIC, 0),
        "node_exit": live.node_exit,
        "diagnostics": {k: diag.get(k) for k in keys},
        "seconds": {k: round(v, 1) for k, v in live.seconds.items()},
    }
    print(json.dumps(report, indent=2))


def _rows(path: str) -> dict[tuple[str, str], dict[str, str]]:
    with open(path, newline="") as f:
        return {(r["method"], r["frame"]): r for r in csv.DictReader(f)}


def compare(args: argparse.Namespace) -> None:
    from radar_diffusion_ros.datasets.astyx_drives import AstyxDrives
    from radar_diffusion_ros.topics import ENHANCED_TOPIC

    ds = AstyxDrives(args.astyx_root, frames=parse_frames(args.frames), with_lidar=False)
    runs, stamps, _ = drive_plan(ds, args.run)
    name = {
        f"{s // 10**9}.{s % 10**9:09d}": ds.frame_ids[i]
        for r, ns in zip(runs, stamps, strict=True)
        for i, s in zip(r, ns, strict=True)
    }
    bag, offline = _rows(args.bag_csv), _rows(args.offline_csv)
    models = sorted({m for m, _ in offline if m.startswith("model")})
    method = args.method or (models[0] if len(models) == 1 else None)
    if method is None:
        raise SystemExit(f"several model rows {models}: name one with --method")
    pairs = [(f"enhanced ({ENHANCED_TOPIC})", method), ("radar", "radar")]
    print("| bag row | offline row | frames | fill, points equal | " + " | ".join(
        f"{k} bag / offline (max gap)" for k in KEYS) + " |")  # fmt: skip
    print("|---" * (4 + len(KEYS)) + "|")
    for ours, theirs in pairs:
        frames = [f for m, f in bag if m == ours and (theirs, name.get(f)) in offline]
        a = [bag[(ours, f)] for f in frames]
        b = [offline[(theirs, name[f])] for f in frames]
        fills = sum(x["fill"] == y["fill"] for x, y in zip(a, b, strict=True))
        points = sum(x["points"] == y["points"] for x, y in zip(a, b, strict=True))
        cells = []
        for k in KEYS:
            x = np.array([float(r[k]) for r in a])
            y = np.array([float(r[k]) for r in b])
            cells.append(f"{x.mean():.6f} / {y.mean():.6f} ({np.abs(x - y).max():.2e})")
        row = f"| {ours} | {theirs} | {len(frames)} | {fills}, {points} | " + " | ".join(cells)
        print(row + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    p = sub.add_parser("replay", help="the node on the bag; OUT/recording and OUT/scored")
    p.add_argument("bag")
    p.add_argument("out")
    p.add_argument("--model", default=None, help="default: the shipped model")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="torch_threads (0: torch's default)")
    p.add_argument("--domain", type=int, default=101, help="ROS_DOMAIN_ID (loopback only)")
    p.add_argument("--rate", type=float, default=10.0, help="upper bound on the play rate")
    p.set_defaults(func=replay)
    c = sub.add_parser("compare", help="evaluate --bag rows beside evaluate --dataset ones")
    c.add_argument("astyx_root")
    c.add_argument("bag_csv")
    c.add_argument("offline_csv")
    c.add_argument("--frames", default=None, help="the astyx2bag --frames")
    c.add_argument("--run", type=int, default=None, help="the astyx2bag --run")
    c.add_argument("--method", default=None, help="the offline model row (default: the one)")
    c.set_defaults(func=compare)
    args = ap.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
