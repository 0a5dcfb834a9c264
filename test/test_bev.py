from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from radar_diffusion_ros.config import BEVConfig
from radar_diffusion_ros.core import bev
from radar_diffusion_ros.core.geometry import (
    interpolate_pose,
    invert,
    is_valid_pose,
    pose_from_xyzrpy,
    transform_points,
)
from radar_diffusion_ros.errors import InputError

CFG = BEVConfig()
SMALL = BEVConfig(x_range=(0.0, 8.0), y_range=(-4.0, 4.0), resolution=0.25)


@settings(max_examples=40, deadline=None)
@given(arrays(np.uint8, (SMALL.height, SMALL.width)))
def test_rasterise_of_decode_is_identity(image):
    assert np.array_equal(bev.rasterise(bev.decode(image, SMALL), SMALL), image)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_points_to_bev_to_points_within_half_pixel_and_one_quantum(seed):
    rng = np.random.default_rng(seed)
    n = 300
    pts = np.column_stack(
        [
            rng.uniform(CFG.x_range[0] + 1e-3, CFG.x_range[1], n),
            rng.uniform(CFG.y_range[0] + 1e-3, CFG.y_range[1], n),
            rng.uniform(CFG.gamma, CFG.z_range[1], n),
        ]
    ).astype(np.float32)
    image = bev.rasterise(pts, CFG)
    back = bev.decode(image, CFG)
    rows, cols, keep = bev.pixel_indices(pts, CFG)
    assert keep.all()
    # Each point's pixel decodes to a point within half a pixel in x and y...
    lookup = {(r, c): p for r, c, p in zip(*bev.pixel_indices(back, CFG)[:2], back, strict=True)}
    quantum = CFG.range_z / 255
    for r, c, p in zip(rows, cols, pts, strict=True):
        q = lookup[(r, c)]
        assert abs(q[0] - p[0]) <= CFG.resolution / 2 + 1e-5
        assert abs(q[1] - p[1]) <= CFG.resolution / 2 + 1e-5
        # ... and at the height of the pixel's highest point, within one quantum.
        assert q[2] >= p[2] - quantum - 1e-5
    for r, c in lookup:
        top = pts[(rows == r) & (cols == c), 2].max()
        assert abs(lookup[(r, c)][2] - top) <= quantum + 1e-5


def test_pixel_formula_and_layout():
    pts = np.array([[29.99, 14.99, 1.7], [0.01, -14.99, -0.8], [10.0, 0.0, 0.5]], np.float32)
    image = bev.rasterise(pts, CFG)
    assert image[0, 0] == 255  # far-left corner, top height
    assert image[255, 255] == 1  # near-right corner, lowest height: occupied, never 0
    row, col = int((30 - 10.0) / CFG.resolution), int((15 - 0.0) / CFG.resolution)
    assert image[row, col] == round((0.5 + 0.8) / 2.5 * 255)
    assert (image > 0).sum() == 3


def test_max_height_wins_and_out_of_box_points_are_dropped():
    pts = np.array(
        [[5, 1, 0.0], [5, 1, 1.0], [5, 1, 0.5], [31, 0, 0], [5, 16, 0], [5, 0, 1.8], [5, 0, -0.9]],
        np.float32,
    )
    image = bev.rasterise(pts, CFG)
    assert (image > 0).sum() == 1
    assert image.max() == round(1.8 / 2.5 * 255)


def test_gamma_threshold_blanks_low_points():
    cfg = BEVConfig(gamma=-0.3)
    image = bev.rasterise(np.array([[5, 0, -0.5], [6, 0, 0.2]], np.float32), cfg)
    assert (image > 0).sum() == 1
    assert image.max() == round(0.5 / cfg.range_z * 255)


def test_fov():
    pts = np.array([[1, 0, 0], [1, 1.7, 0], [1, 1.8, 0], [-1, 0, 0]], np.float32)
    assert bev.fov_mask(pts, CFG).tolist() == [True, True, False, False]
    mask = bev.fov_image_mask(CFG)
    assert mask[-1, 128] and not mask[-1, 0] and mask[0, 0]


def test_bad_shapes():
    with pytest.raises(InputError):
        bev.rasterise(np.zeros((3, 2)), CFG)
    with pytest.raises(InputError):
        bev.decode(np.zeros((10, 10), np.uint8), CFG)
    assert bev.rasterise(np.zeros((0, 3)), CFG).sum() == 0


def test_aggregate_moves_clouds_into_newest_frame():
    rng = np.random.default_rng(0)
    world = rng.uniform(-10, 10, (50, 3))
    poses = [pose_from_xyzrpy(i * 1.0, 0.2 * i, 0, 0, 0.01 * i, 0.1 * i) for i in range(5)]
    clouds = [transform_points(invert(T), world).astype(np.float32) for T in poses]
    agg = bev.aggregate(clouds, poses)
    expected = transform_points(invert(poses[-1]), world)
    for k in range(5):
        np.testing.assert_allclose(agg[k * 50 : (k + 1) * 50], expected, atol=1e-4)
    with pytest.raises(InputError):
        bev.aggregate(clouds, poses[:-1])


def test_pose_helpers():
    T0 = pose_from_xyzrpy(0, 0, 0, 0, 0, 0)
    T1 = pose_from_xyzrpy(2, 0, 0, 0, 0, np.pi / 2)
    mid = interpolate_pose(0.5, 0.0, T0, 1.0, T1)
    np.testing.assert_allclose(mid[:3, 3], [1, 0, 0])
    np.testing.assert_allclose(np.arctan2(mid[1, 0], mid[0, 0]), np.pi / 4)
    assert is_valid_pose(mid)
    np.testing.assert_allclose(invert(T1) @ T1, np.eye(4), atol=1e-12)
    bad = T1.copy()
    bad[0, 0] = 3
    assert not is_valid_pose(bad)
