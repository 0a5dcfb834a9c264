"""Pictures a person would rather look at than read: BEV panels and top-down cloud renders."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from radar_diffusion_ros.io_utils import atomic_path

__all__ = ["bev_panel", "render_error_top_down", "render_top_down", "write_png"]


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
        tiles.append(_titled(title, img, 0.6))
    return _side_by_side(tiles, fill=255)


def _pixels(
    pts: np.ndarray, x_range: tuple[float, float], y_range: tuple[float, float], pixels: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, column, inside) of each point in a top-down tile: x up, y left."""
    r = ((x_range[1] - pts[:, 0]) / (x_range[1] - x_range[0]) * pixels).astype(int)
    c = ((y_range[1] - pts[:, 1]) / (y_range[1] - y_range[0]) * pixels).astype(int)
    return r, c, (r >= 0) & (r < pixels) & (c >= 0) & (c < pixels)


def _titled(title: str, img: np.ndarray, scale: float = 0.55) -> np.ndarray:
    """``img`` under a white band with ``title``, its font shrunk until the title fits."""
    head = np.full((28, img.shape[1], 3), 255, np.uint8)
    while scale > 0.3 and cv2.getTextSize(title, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] > (
        img.shape[1] - 12
    ):
        scale *= 0.9
    cv2.putText(head, title, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([head, img])


def _side_by_side(tiles: Sequence[np.ndarray], gap: int = 6, fill: int = 200) -> np.ndarray:
    spacer = np.full((tiles[0].shape[0], gap, 3), fill, np.uint8)
    out = [t for tile in tiles for t in (tile, spacer)]
    return np.hstack(out[:-1])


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
            r, c, ok = _pixels(pts, x_range, y_range, pixels)
            z = pts[ok, 2]
            span = max(float(np.ptp(z)), 1e-6) if len(z) else 1.0
            grey = ((z - (z.min() if len(z) else 0)) / span * 255).astype(np.uint8)
            colours = cv2.applyColorMap(grey.reshape(-1, 1), cv2.COLORMAP_TURBO).reshape(-1, 3)
            for (rr, cc), col in zip(np.column_stack([r[ok], c[ok]]), colours, strict=True):
                cv2.circle(img, (int(cc), int(rr)), 1, tuple(int(v) for v in col), -1)
        tiles.append(_titled(f"{title} ({len(pts)} pts)", img))
    return _side_by_side(tiles)


def render_error_top_down(
    reference: np.ndarray,
    clouds: Sequence[tuple[str, np.ndarray, np.ndarray]],
    x_range: tuple[float, float] = (0.0, 30.0),
    y_range: tuple[float, float] = (-15.0, 15.0),
    pixels: int = 320,
    max_error: float = 2.0,
    heading: str | None = None,
) -> np.ndarray:
    """One frame, top down (x up, y left), as BGR: a tile per ``(title, points, distance)``,
    the reference in light grey under the points, each point coloured by its distance to
    the reference (blue on it, red at ``max_error`` m or more), titled with the point
    count and the mean distance (the precision half of the Chamfer distance); ``heading``,
    if given, above the row."""
    base = np.full((pixels, pixels, 3), 255, np.uint8)
    ref = np.asarray(reference)
    if len(ref):
        r, c, ok = _pixels(ref, x_range, y_range, pixels)
        base[r[ok], c[ok]] = 150
    tiles = []
    for title, pts, dist in clouds:
        img = base.copy()
        pts, dist = np.asarray(pts), np.asarray(dist, dtype=float)
        finite = dist[np.isfinite(dist)]
        if len(pts):
            r, c, ok = _pixels(pts, x_range, y_range, pixels)
            code = np.clip(np.nan_to_num(dist[ok], nan=max_error) / max_error, 0, 1) * 255
            colours = cv2.applyColorMap(code.astype(np.uint8).reshape(-1, 1), cv2.COLORMAP_JET)
            colours = colours.reshape(-1, 3)
            for dr in (0, 1):  # 2 x 2 pixel dots: visible at this scale, cheap for 10k points
                for dc in (0, 1):
                    rr, cc = np.minimum(r[ok] + dr, pixels - 1), np.minimum(c[ok] + dc, pixels - 1)
                    img[rr, cc] = colours
        mean = f", {finite.mean():.2f} m" if len(finite) else ""
        tiles.append(_titled(f"{title} ({len(pts)}{mean})", img, 0.45))
    row = _side_by_side(tiles)
    return row if heading is None else _titled(heading, row)


def write_png(path: str | Path, image: np.ndarray) -> Path:
    """Write a PNG atomically (temporary name, then rename)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise OSError(f"could not write {path}")
    return path
