"""Pictures a person would rather look at than read: BEV panels and top-down cloud renders."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from radar_diffusion_ros.io_utils import atomic_path

__all__ = ["bev_panel", "render_top_down", "write_png"]


def _colour(bev: np.ndarray) -> np.ndarray:
    """Grey BEV -> BGR with a perceptual colormap; blank pixels stay black."""
    img = cv2.applyColorMap(bev, cv2.COLORMAP_VIRIDIS)
    img[bev == 0] = 0
    return img


def bev_panel(images: Sequence[tuple[str, np.ndarray]], scale: int = 2) -> np.ndarray:
    """Side-by-side coloured BEVs (uint8 grey each) with a title above each, as BGR."""
    tiles = []
    for title, bev in images:
        img = _colour(np.asarray(bev, dtype=np.uint8))
        img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        head = np.full((28, img.shape[1], 3), 255, np.uint8)
        cv2.putText(head, title, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(np.vstack([head, img]))
        tiles.append(np.full((tiles[-1].shape[0], 6, 3), 255, np.uint8))
    return np.hstack(tiles[:-1])


def render_top_down(
    clouds: Sequence[tuple[str, np.ndarray]],
    x_range: tuple[float, float] = (0.0, 30.0),
    y_range: tuple[float, float] = (-15.0, 15.0),
    pixels: int = 400,
) -> np.ndarray:
    """Top-down scatter renders (x up, y left) of point clouds, coloured by height, as BGR."""
    tiles = []
    for title, pts in clouds:
        img = np.full((pixels, pixels, 3), 255, np.uint8)
        pts = np.asarray(pts)
        if len(pts):
            r = ((x_range[1] - pts[:, 0]) / (x_range[1] - x_range[0]) * pixels).astype(int)
            c = ((y_range[1] - pts[:, 1]) / (y_range[1] - y_range[0]) * pixels).astype(int)
            ok = (r >= 0) & (r < pixels) & (c >= 0) & (c < pixels)
            z = pts[ok, 2]
            span = max(float(np.ptp(z)), 1e-6) if len(z) else 1.0
            grey = ((z - (z.min() if len(z) else 0)) / span * 255).astype(np.uint8)
            colours = cv2.applyColorMap(grey.reshape(-1, 1), cv2.COLORMAP_TURBO).reshape(-1, 3)
            for (rr, cc), col in zip(np.column_stack([r[ok], c[ok]]), colours, strict=True):
                cv2.circle(img, (int(cc), int(rr)), 1, tuple(int(v) for v in col), -1)
        head = np.full((28, pixels, 3), 255, np.uint8)
        label = f"{title} ({len(pts)} pts)"
        cv2.putText(head, label, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(np.vstack([head, img]))
        tiles.append(np.full((pixels + 28, 6, 3), 200, np.uint8))
    return np.hstack(tiles[:-1])


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write a PNG atomically (temporary name, then rename)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise OSError(f"could not write {path}")
    return path
