"""How well the Doppler ego-motion fit recovers a dataset's own ``v_r_compensated``.

View-of-Delft and the simulator record the compensated radial velocity beside the raw one;
``core.attributes.ego_velocity_from_doppler`` fits the ego velocity from the raw one alone.
Per scan: the median |fitted compensated - recorded compensated| (m/s), the scans where the
fit gave up, and the fit's time. Astyx has no recorded compensation; for it the share of
points the fit leaves static (|v| < 0.3 m/s) is printed instead.

    python benchmarks/doppler_fit.py data/sim5/val_low ../shared/data/vod_example_set \
        --astyx data/astyx/dataset_astyx_hires2019
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from radar_diffusion_ros.core.attributes import compensate_doppler, ego_velocity_from_doppler
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.datasets.astyx import ASTYX_DOPPLER_AMBIGUITY


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("datasets", nargs="*", help="folders with v_r and v_r_compensated")
    p.add_argument("--astyx", default=None, help="an Astyx HiRes2019 folder")
    p.add_argument("--scans", type=int, default=30, help="scans per dataset, evenly spread")
    args = p.parse_args()
    for path in args.datasets:
        ds = open_dataset(path)
        errors, failed, seconds = [], 0, 0.0
        for i in np.linspace(0, len(ds) - 1, min(args.scans, len(ds))).astype(int):
            radar = ds.radar(int(i))
            t0 = time.perf_counter()
            ego = ego_velocity_from_doppler(radar[:, :3], radar[:, 4])
            seconds += time.perf_counter() - t0
            if ego is None:
                failed += 1
                continue
            fitted = compensate_doppler(radar[:, :3], radar[:, 4], ego)
            errors.append(float(np.median(np.abs(fitted - radar[:, 5]))))
        n = len(errors) + failed
        med, p90 = np.median(errors), np.percentile(errors, 90)
        print(
            f"{path}: median |error| {med:.3f} m/s (p90 {p90:.3f}), {failed} of {n} scans "
            f"not fitted, {1000 * seconds / n:.1f} ms per fit"
        )
    if args.astyx:
        ds = open_dataset(args.astyx, frames=(0, 300))  # never the reserved frames
        static = []
        for i in np.linspace(0, len(ds) - 1, min(args.scans, len(ds))).astype(int):
            comp = ds.radar(int(i))[:, 5]  # the loader's fit, folded by the 6455's interval
            if np.isfinite(comp).any():
                static.append(float(np.mean(np.abs(comp) < 0.3)))
        print(
            f"{args.astyx} 0-299 (V_r folded every {ASTYX_DOPPLER_AMBIGUITY:.2f} m/s): "
            f"{len(static)} scans fitted, median share static {np.median(static):.2f}"
        )


if __name__ == "__main__":
    main()
