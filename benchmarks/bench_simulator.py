"""Simulator speed (frames/s end to end) and radar statistics against the real VoD frames.

    python benchmarks/bench_simulator.py --frames 30          # speed, JSON on stdout
    python benchmarks/bench_simulator.py --stats docs/        # statistics + PNG figure

Speed covers everything ``radar-diffusion simulate`` does per frame: scene update, LiDAR
and radar ray casting, radar model, and writing the VoD files.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from radar_diffusion_ros.lab import simulator as sim
from radar_diffusion_ros.lab.simulator import labels as L

ROOT = Path(__file__).resolve().parents[1]

REAL_VOD = ROOT.parent / "shared" / "data" / "vod_example_set"
RANGE_BINS = [0, 2, 4, 6, 8, 10, 15, 20, 30, 40, 60, 80, 100]


def bench_speed(frames: int, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        sim.simulate(Path(tmp) / "ds", frames=frames, seed=seed)
        seconds = time.perf_counter() - t0
    t0 = time.perf_counter()
    n_lidar, n_radar = [], []
    for f in sim.iter_frames(frames, seed):
        n_lidar.append(len(f.lidar))
        n_radar.append(len(f.radar))
    mem_seconds = time.perf_counter() - t0
    return {
        "frames": frames,
        "seconds": round(seconds, 3),
        "frames_per_s": round(frames / seconds, 2),
        "in_memory_frames_per_s": round(frames / mem_seconds, 2),
        "lidar_points_mean": int(np.mean(n_lidar)),
        "radar_points_mean": int(np.mean(n_radar)),
    }


def _pct(values: np.ndarray, digits: int) -> dict[str, float]:
    q = [5, 25, 50, 75, 95]
    return {
        str(k): v for k, v in zip(q, np.percentile(values, q).round(digits).tolist(), strict=True)
    }


def _cloud_stats(clouds: list[np.ndarray]) -> dict:
    pts = np.concatenate(clouds)
    rng = np.linalg.norm(pts[:, :3], axis=1)
    counts = [len(c) for c in clouds]
    return {
        "frames": len(clouds),
        "points_per_frame": {
            "mean": round(float(np.mean(counts)), 1),
            "min": int(np.min(counts)),
            "max": int(np.max(counts)),
        },
        "range_m_percentiles": _pct(rng, 1),
        "range_histogram_fraction": (np.histogram(rng, RANGE_BINS)[0] / len(rng)).round(3).tolist(),
        "rcs_percentiles": _pct(pts[:, 3], 1),
        "v_r_percentiles": _pct(pts[:, 4], 2),
        "v_r_comp_percentiles": _pct(pts[:, 5], 2),
        "z_percentiles": _pct(pts[:, 2], 2),
    }


def _real_clouds() -> list[np.ndarray]:
    folder = REAL_VOD / "radar" / "training" / "velodyne"
    if not folder.is_dir():
        return []
    return [np.fromfile(p, dtype=np.float32).reshape(-1, 7) for p in sorted(folder.glob("*.bin"))]


def radar_stats(out_dir: Path, frames: int, clips: int, seed: int) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    clouds, kinds = [], []
    for f in sim.iter_frames(frames, seed, clips=clips):
        clouds.append(f.radar)
        kinds.append(f.radar_kind)
    k = np.concatenate(kinds)
    stats = {"simulated": _cloud_stats(clouds)}
    stats["simulated"]["kind_fraction"] = {
        name: round(float(np.mean(k == i)), 3) for i, name in enumerate(L.RADAR_KIND_NAMES)
    }
    stats["simulated"]["spurious_fraction"] = round(float(np.mean(np.isin(k, L.SPURIOUS_KINDS))), 3)
    real = _real_clouds()
    if real:
        stats["real_vod_example"] = _cloud_stats(real)

    sim_pts = np.concatenate(clouds)
    sim_r = np.linalg.norm(sim_pts[:, :3], axis=1)
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    ax[0, 0].hist([len(c) for c in clouds], bins=20, color="C0", alpha=0.8, label="simulated")
    for i, c in enumerate(real):
        ax[0, 0].axvline(len(c), color="C3", lw=2, label="real VoD" if i == 0 else None)
    ax[0, 0].set(xlabel="radar points per frame", ylabel="frames", title="Points per frame")
    ax[0, 0].legend()
    w = np.diff(RANGE_BINS)
    h_sim = np.histogram(sim_r, RANGE_BINS)[0] / len(sim_r) / w
    ax[0, 1].stairs(h_sim, RANGE_BINS, label="simulated", lw=2)
    if real:
        real_pts = np.concatenate(real)
        real_r = np.linalg.norm(real_pts[:, :3], axis=1)
        ax[0, 1].stairs(
            np.histogram(real_r, RANGE_BINS)[0] / len(real_r) / w,
            RANGE_BINS,
            label="real VoD",
            lw=2,
        )
    ax[0, 1].set(xlabel="range (m)", ylabel="fraction per metre", title="Range distribution")
    ax[0, 1].legend()
    bins = np.linspace(-60, 50, 45)
    ax[1, 0].hist(sim_pts[:, 3], bins, density=True, histtype="step", lw=2, label="simulated")
    if real:
        ax[1, 0].hist(real_pts[:, 3], bins, density=True, histtype="step", lw=2, label="real VoD")
    ax[1, 0].set(xlabel="RCS", ylabel="density", title="RCS")
    ax[1, 0].legend()
    vb = np.linspace(-15, 15, 61)
    ax[1, 1].hist(sim_pts[:, 4], vb, density=True, histtype="step", lw=2, label="sim v_r")
    ax[1, 1].hist(sim_pts[:, 5], vb, density=True, histtype="step", lw=2, label="sim v_r comp.")
    if real:
        ax[1, 1].hist(
            real_pts[:, 4], vb, density=True, histtype="step", lw=2, ls="--", label="real v_r"
        )
        ax[1, 1].hist(
            real_pts[:, 5], vb, density=True, histtype="step", lw=2, ls="--", label="real v_r comp."
        )
    ax[1, 1].set(xlabel="m/s", ylabel="density", title="Radial velocity", yscale="log")
    ax[1, 1].legend(fontsize=8)
    frac = stats["simulated"]["spurious_fraction"]
    fig.suptitle(
        f"Simulated radar ({len(clouds)} frames, {clips} clips, seed {seed}; "
        f"ghost+clutter {100 * frac:.1f} %) vs {len(real)} real VoD frames"
    )
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    png = out_dir / "simulator_radar_stats.png"
    fig.savefig(png, dpi=90)
    stats["figure"] = str(png)
    return stats


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--frames", type=int, default=30, help="frames for the speed benchmark")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stats", type=Path, default=None, help="write radar statistics + PNG here")
    ap.add_argument("--stats-frames", type=int, default=200)
    ap.add_argument("--stats-clips", type=int, default=10)
    args = ap.parse_args()
    if args.stats is not None:
        result = radar_stats(args.stats, args.stats_frames, args.stats_clips, args.seed)
    else:
        result = bench_speed(args.frames, args.seed)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
