"""The classical rows: 3 x 3 dilation and radius outlier removal."""

from __future__ import annotations

import numpy as np
import pytest

from radar_diffusion_ros.core.classical import dilate, outlier_filter_dilate, remove_outliers


def test_dilation_copies_every_point_onto_a_grid():
    pts = np.array([[10.0, 1.0, 0.5, 7.0]], dtype=np.float32)
    out = dilate(pts, spacing=0.25, size=3)
    assert out.shape == (9, 4) and out.dtype == np.float32
    xs, ys = np.unique(out[:, 0]), np.unique(out[:, 1])
    np.testing.assert_allclose(xs, [9.75, 10.0, 10.25])
    np.testing.assert_allclose(ys, [0.75, 1.0, 1.25])
    assert (out[:, 2] == 0.5).all() and (out[:, 3] == 7.0).all()
    assert len(dilate(np.zeros((0, 3)))) == 0
    np.testing.assert_array_equal(dilate(pts, size=1), pts)
    with pytest.raises(ValueError, match="odd"):
        dilate(pts, size=2)


def test_outlier_removal_drops_isolated_points():
    cluster = np.array([[10.0, 0.0, 0], [10.3, 0.0, 0], [10.0, 0.4, 0], [10.2, 0.2, 0]])
    ghost = np.array([[25.0, 8.0, 0.0]])
    pts = np.vstack([cluster, ghost])
    kept = remove_outliers(pts, radius=1.0, min_neighbours=2)
    np.testing.assert_array_equal(kept, cluster)
    assert len(remove_outliers(pts, radius=1.0, min_neighbours=0)) == 5
    out = outlier_filter_dilate(pts, radius=1.0, min_neighbours=2)
    assert len(out) == 9 * len(cluster) and out[:, 0].max() < 11


def test_dilation_beats_raw_radar_on_coverage():
    """Why the row exists: it lowers UCD against a dense reference near sparse points."""
    from radar_diffusion_ros.core.metrics import cloud_metrics

    rng = np.random.default_rng(0)
    wall = np.column_stack([np.full(300, 15.0), np.linspace(-5, 5, 300), np.zeros(300)])
    radar = wall[rng.choice(300, 12, replace=False)] + rng.normal(0, 0.05, (12, 3))
    raw = cloud_metrics(radar, wall, dims=2)
    dil = cloud_metrics(dilate(radar), wall, dims=2)
    assert dil["ucd"] < raw["ucd"]
