"""`radar-diffusion drives`: the real drives inside Astyx HiRes2019, as the node would see them."""

from __future__ import annotations

import argparse

AGES = (0.2, 0.3, 0.5, 1.0, 1.5)  # max_frame_age values whose admitted steps are counted


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "drives",
        help="runs, poses and buffer fills of the real drives in an Astyx HiRes2019 folder",
        description="Registers each step between neighbouring frames (small_gicp on the "
        "LiDAR, both scans in the radar frame), checks it with the radar's Doppler (the share "
        "of targets whose radial velocity matches the step's velocity on a static world), "
        "registers again from the Doppler velocity where they disagree, and cuts runs where a "
        "step is longer than --max-frame-age, too fast, or still disagrees. Writes OUT/drives.md "
        "(runs, frames per buffer fill, agreement, speeds, the steps each max_frame_age "
        "admits), OUT/steps.csv and OUT/steps.png. Steps are cached under "
        "ASTYX_ROOT/.radar_diffusion/.",
    )
    p.add_argument("astyx_root", metavar="ASTYX_ROOT", help="Astyx HiRes2019 folder")
    p.add_argument("--frames", default=None, metavar="A:B", help="frame numbers A..B-1")
    p.add_argument("--num-frames", type=int, default=5, help="the node's buffer length")
    p.add_argument("--max-frame-age", type=float, default=1.0, help="the node's max_frame_age (s)")
    p.add_argument("--out", default="drives_report", help="output folder")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import csv
    from pathlib import Path

    import numpy as np

    from radar_diffusion_ros.datasets import dataset_kind, parse_frames
    from radar_diffusion_ros.datasets.astyx_drives import AstyxDrives, DriveSettings
    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.io_utils import atomic_write_text, save_figure

    if dataset_kind(args.astyx_root) != "astyx":
        raise InputError(f"{args.astyx_root}: drives are read from Astyx HiRes2019 folders")
    if not args.max_frame_age > 0:
        raise InputError(f"--max-frame-age must be > 0 s, got {args.max_frame_age}")
    ds = AstyxDrives(
        args.astyx_root,
        frames=parse_frames(args.frames),
        with_lidar=False,
        num_frames=args.num_frames,
        settings=DriveSettings(max_frame_age=args.max_frame_age),
        progress=True,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k, step in enumerate(ds.steps):
        if step is None:
            continue
        rows.append({
            "frame": ds.numbers[k], "dt_s": round(step.dt, 4),
            "distance_m": round(step.distance, 3), "speed_mps": round(step.speed, 3),
            "yaw_deg": round(step.yaw_deg, 3), "doppler_agreement": round(step.agreement, 3),
            "doppler_seeded": int(step.doppler_seeded),
            "in_run": int(ds.sequence(k) == ds.sequence(k - 1)),
        })  # fmt: skip
    with (out / "steps.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["frame"])
        w.writeheader()
        w.writerows(rows)
    runs = [r for r in ds.runs() if len(r) > 1]
    fills = np.bincount([len(ds.history(i, args.num_frames)) for i in range(len(ds))])
    kept = [r for r in rows if r["in_run"]]
    agree = np.array([r["doppler_agreement"] for r in kept])
    speed = np.array([r["speed_mps"] for r in kept])
    split = [r for r in rows if not r["in_run"]]
    gaps = np.diff(ds.stamps)
    neighbours = [g for k, g in enumerate(gaps, start=1) if ds.numbers[k] == ds.numbers[k - 1] + 1]
    lines = [
        f"# Drives of {args.astyx_root}" + (f" frames {args.frames}" if args.frames else ""),
        "",
        f"`radar-diffusion {' '.join(args.argv)}`",
        "",
        f"- {len(ds)} frames; {len(runs)} runs of 2+ frames holding "
        f"{sum(map(len, runs))} frames (longest {max(map(len, runs), default=0)}); buffer of "
        f"{args.num_frames}, max_frame_age {args.max_frame_age:g} s.",
        "- frames per buffer fill: "
        + ", ".join(f"{n}: {c}" for n, c in enumerate(fills) if n and c),
        f"- steps in runs: {len(kept)}; Doppler agreement median {np.median(agree):.2f} "
        f"(10th percentile {np.percentile(agree, 10):.2f})"
        if len(kept)
        else "- no steps",
        "- steps seeded by the Doppler velocity (a run's first step, or where the "
        f"constant-velocity guess disagreed with the radar): "
        f"{sum(r['doppler_seeded'] for r in rows)} of {len(rows)}; kept in runs "
        f"{sum(r['doppler_seeded'] for r in kept)}",
        f"- steps within max_frame_age that split a run (too fast, or the radar disagrees): "
        f"{len(split)}",
        f"- speed in runs: median {np.median(speed):.1f} m/s, max {speed.max():.1f} m/s"
        if len(kept)
        else "",
        "",
        "Steps between neighbouring frames that each `max_frame_age` would admit (s: steps):",
        "",
        "| max_frame_age (s) | " + " | ".join(f"{a:g}" for a in AGES) + " |",
        "|---|" + "---|" * len(AGES),
        "| steps | " + " | ".join(str(sum(0 < g <= a for g in neighbours)) for a in AGES) + " |",
        "",
    ]
    atomic_write_text(out / "drives.md", "\n".join(line for line in lines if line is not None))
    _plot(kept, out / "steps.png", save_figure)
    print("\n".join(lines))
    print(f"wrote {out}/drives.md, steps.csv, steps.png")
    return 0


def _plot(rows: list[dict], path, save_figure) -> None:
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    speed = [r["speed_mps"] for r in rows]
    agree = [r["doppler_agreement"] for r in rows]
    dt = [r["dt_s"] for r in rows]
    sc = a.scatter(speed, agree, c=dt, cmap="viridis", s=14)
    fig.colorbar(sc, ax=a, label="step (s)")
    a.set(xlabel="speed from LiDAR odometry (m/s)", ylabel="Doppler agreement",
          title="steps kept in runs", ylim=(0, 1.02))  # fmt: skip
    b.hist(dt, bins=np.arange(0.05, 1.1, 0.1) if rows else 10, color="tab:blue")
    b.set(xlabel="step between frames (s)", ylabel="steps", title="steps kept in runs")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
