"""Time ``core.generate.near_radar`` (the evidence radius's mask) against a disc dilation
that selects the same pixels, on a 256 x 256 radar BEV with 400 occupied pixels, one thread.

    python benchmarks/near_radar_timing.py [--repeats 50]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from radar_diffusion_ros.config import BEVConfig
from radar_diffusion_ros.core.generate import near_radar


def disc_dilation(radar: np.ndarray, radius_px: float) -> np.ndarray:
    r = int(radius_px)
    dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
    disc = ((dx * dx + dy * dy) <= radius_px * radius_px).astype(np.uint8)
    return cv2.dilate((radar > 0).astype(np.uint8), disc) > 0


def best_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    res = BEVConfig().resolution
    rng = np.random.default_rng(0)
    radar = np.zeros((256, 256), np.uint8)
    rows, cols = rng.integers(0, 256, (2, 400))
    radar[rows, cols] = 100
    print("| radius m | near_radar ms | disc dilation ms | same pixels |")
    print("|---|---|---|---|")
    for metres in (0.5, 1.0, 2.0, 3.0, 5.0):
        px = metres / res
        same = np.array_equal(near_radar(radar, px), disc_dilation(radar, px))
        a = best_ms(lambda px=px: near_radar(radar, px), args.repeats)
        b = best_ms(lambda px=px: disc_dilation(radar, px), args.repeats)
        print(f"| {metres:g} | {a:.2f} | {b:.2f} | {same} |")


if __name__ == "__main__":
    main()
