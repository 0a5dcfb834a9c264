"""small_gicp registration on a synthetic structured scene, and RTE / RRE / recall."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from radar_diffusion_ros.core.geometry import invert, make_pose, pose_from_xyzrpy, transform_points
from radar_diffusion_ros.core.registration import register, registration_summary, relative_errors
from radar_diffusion_ros.errors import InputError


def _plane(rng, n, origin, u, v, noise=0.01):
    """n points uniformly on the parallelogram origin + [0,1]u + [0,1]v, with normal noise."""
    a, b = rng.random((n, 1)), rng.random((n, 1))
    pts = np.asarray(origin) + a * np.asarray(u) + b * np.asarray(v)
    return pts + rng.normal(scale=noise, size=pts.shape)


def lidar_like_scene(seed: int) -> np.ndarray:
    """A street-like scene: ground, two building facades, a back wall, parked boxes, a pole.

    Nothing is symmetric, so the 6-DoF pose is determined. A fresh random sample per seed:
    source and target never share exact points, as two real scans do not.
    """
    rng = np.random.default_rng(seed)
    parts = [
        _plane(rng, 6000, (-5, -10, 0), (30, 0, 0), (0, 20, 0)),  # ground
        _plane(rng, 2500, (-5, 6, 0), (30, 0, 0), (0, 0, 6)),  # facade left
        _plane(rng, 1500, (0, -7, 0), (18, 0, 0), (0, 0, 4)),  # facade right, shorter
        _plane(rng, 1200, (22, -7, 0), (0, 13, 0), (0, 0, 5)),  # back wall
    ]
    for cx, cy, sx, sy, sz in [(5, 2, 4, 2, 1.5), (12, -4, 2, 1.5, 1.8), (16, 3, 1, 1, 0.8)]:
        x0, y0 = cx - sx / 2, cy - sy / 2
        parts += [
            _plane(rng, 300, (x0, y0, 0), (sx, 0, 0), (0, 0, sz)),
            _plane(rng, 300, (x0, y0 + sy, 0), (sx, 0, 0), (0, 0, sz)),
            _plane(rng, 200, (x0, y0, 0), (0, sy, 0), (0, 0, sz)),
            _plane(rng, 200, (x0 + sx, y0, 0), (0, sy, 0), (0, 0, sz)),
            _plane(rng, 300, (x0, y0, sz), (sx, 0, 0), (0, sy, 0)),
        ]
    t = rng.random(300)[:, None]  # a pole
    parts.append(np.hstack([np.full((300, 2), (8.0, -2.0)), 5 * t]) + rng.normal(0, 0.02, (300, 3)))
    return np.vstack(parts)


T_GT = pose_from_xyzrpy(0.8, -0.4, 0.1, math.radians(1.0), math.radians(-0.5), math.radians(8.0))


@pytest.fixture(scope="module")
def scan_pair() -> tuple[np.ndarray, np.ndarray]:
    target = lidar_like_scene(0)
    source = transform_points(invert(T_GT), lidar_like_scene(1))  # target = T_GT @ source
    return source, target


@pytest.mark.parametrize("kind", ["GICP", "VGICP", "PLANE_ICP"])
def test_known_transform_is_recovered(scan_pair, kind: str):
    source, target = scan_pair
    T, info = register(source, target, registration_type=kind, max_correspondence_distance=2.0)
    rte, rre = relative_errors(T, T_GT)
    assert rte < 0.05 and rre < 0.3, (kind, rte, rre, info)
    assert info["converged"] and info["inlier_ratio"] > 0.8
    assert info["n_source"] == len(source) and 0 < info["n_source_down"] < len(source)
    before = relative_errors(np.eye(4), T_GT)
    assert before[0] > 0.8 and before[1] > 7.5  # the identity start really was off


def test_init_is_used(scan_pair):
    source, target = scan_pair
    # 3 m / 25 deg off: out of reach of a 1 m correspondence radius from identity ...
    far = pose_from_xyzrpy(3.0, 1.5, 0.0, 0.0, 0.0, math.radians(25.0))
    src_far = transform_points(invert(far), source)  # now T_target_src_far = T_GT @ far
    truth = T_GT @ far
    T_id, _ = register(src_far, target)
    assert relative_errors(T_id, truth)[0] > 0.5
    # ... but an init near the truth lands on it.
    guess = truth @ pose_from_xyzrpy(0.3, -0.2, 0.0, 0.0, 0.0, math.radians(2.0))
    T, _ = register(src_far, target, init=guess)
    rte, rre = relative_errors(T, truth)
    assert rte < 0.05 and rre < 0.3


def test_planar_2d_clouds():
    """(N, 2) clouds, as decoded from 2D BEVs: z = 0 and only yaw/xy motion."""
    scene = lidar_like_scene(2)
    walls = scene[scene[:, 2] > 0.3][:, :2]  # drop the ground, flatten
    other = lidar_like_scene(3)
    other = other[other[:, 2] > 0.3][:, :2]
    T2 = pose_from_xyzrpy(0.5, 0.3, 0.0, 0.0, 0.0, math.radians(5.0))
    src = transform_points(invert(T2), np.hstack([other, np.zeros((len(other), 1))]))[:, :2]
    T, _ = register(src, walls, downsampling_resolution=0.1)
    rte, rre = relative_errors(T, T2)
    assert rte < 0.05 and rre < 0.3


def test_register_rejects_bad_input():
    pts = lidar_like_scene(4)
    with pytest.raises(InputError, match="registration_type"):
        register(pts, pts, registration_type="NDT")
    with pytest.raises(InputError, match="after downsampling"):
        register(pts[:50], pts, downsampling_resolution=50.0)
    with pytest.raises(InputError, match=">= 10 points"):
        register(pts[:5], pts)
    with pytest.raises(InputError, match="non-finite"):
        register(np.vstack([pts, [[np.nan, 0, 0]]]), pts)
    with pytest.raises(InputError, match="init"):
        register(pts, pts, init=np.eye(3))


def test_relative_errors_known_transforms():
    assert relative_errors(np.eye(4), np.eye(4)) == (0.0, 0.0)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    R = Rotation.from_rotvec(axis * math.radians(30.0))
    rte, rre = relative_errors(make_pose(R, [3.0, 4.0, 0.0]), np.eye(4))
    assert rte == pytest.approx(5.0) and rre == pytest.approx(30.0)
    # errors are those of the relative rotation: a common left factor cancels in RRE
    A = pose_from_xyzrpy(1, 2, 3, 0.3, -0.2, 1.0)
    B = A @ make_pose(Rotation.from_euler("z", 12, degrees=True), [0, 0, 0])
    assert relative_errors(A, B)[1] == pytest.approx(12.0)
    assert relative_errors(B, A)[1] == pytest.approx(12.0)
    # accurate near 0 and 180 deg, where arccos(trace) loses digits
    tiny = make_pose(Rotation.from_rotvec([0, 0, 1e-7]), [0, 0, 0])
    assert relative_errors(tiny, np.eye(4))[1] == pytest.approx(math.degrees(1e-7), rel=1e-6)
    flip = make_pose(Rotation.from_rotvec(axis * (math.pi - 1e-6)), [0, 0, 0])
    assert relative_errors(flip, np.eye(4))[1] == pytest.approx(180.0 - math.degrees(1e-6))


def test_registration_summary():
    pairs = [
        (0.10, 1.0),  # success
        (0.30, 4.0),  # success
        (0.50, 1.0),  # RTE not < 0.5: failure
        (0.20, 5.0),  # RRE not < 5: failure
        (2.00, 30.0),  # failure
        (math.nan, math.nan),  # registration could not run
    ]
    s = registration_summary(pairs)
    assert s["n"] == 6 and s["n_success"] == 2 and s["n_invalid"] == 1
    assert s["recall"] == pytest.approx(2 / 6)
    assert s["rte_success"] == pytest.approx(0.2) and s["rre_success"] == pytest.approx(2.5)
    assert s["rte_all"] == pytest.approx((0.1 + 0.3 + 0.5 + 0.2 + 2.0) / 5)
    assert s["rre_all"] == pytest.approx((1 + 4 + 1 + 5 + 30) / 5)
    loose = registration_summary(pairs, rte_threshold=1.0, rre_threshold=10.0)
    assert loose["n_success"] == 4
    empty = registration_summary([])
    assert empty["n"] == 0 and math.isnan(empty["recall"]) and math.isnan(empty["rte_all"])
    none_ok = registration_summary([(3.0, 40.0)])
    assert none_ok["recall"] == 0.0 and math.isnan(none_ok["rte_success"])
