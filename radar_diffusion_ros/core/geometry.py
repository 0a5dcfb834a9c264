"""SE(3) helpers on 4x4 homogeneous matrices (float64), and pose interpolation."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from radar_diffusion_ros.errors import InputError

__all__ = [
    "interpolate_pose",
    "invert",
    "is_valid_pose",
    "make_pose",
    "pose_from_xyzrpy",
    "relative",
    "transform_points",
]


def make_pose(rotation: np.ndarray | Rotation, translation: np.ndarray) -> np.ndarray:
    """4x4 pose from a rotation (3x3 matrix or scipy Rotation) and a translation."""
    T = np.eye(4)
    T[:3, :3] = rotation.as_matrix() if isinstance(rotation, Rotation) else rotation
    T[:3, 3] = np.asarray(translation, dtype=np.float64)
    return T


def pose_from_xyzrpy(
    x: float, y: float, z: float, roll: float, pitch: float, yaw: float
) -> np.ndarray:
    """4x4 pose from translation and extrinsic roll-pitch-yaw in radians (REP-103)."""
    return make_pose(Rotation.from_euler("xyz", [roll, pitch, yaw]), [x, y, z])


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform, exact (transpose of the rotation)."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def relative(T_world_a: np.ndarray, T_world_b: np.ndarray) -> np.ndarray:
    """T_b_a: maps points of frame a into frame b, given both frames' world poses."""
    return invert(T_world_b) @ T_world_a


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply T to the first three columns of an (N, >=3) array; other columns are kept."""
    out = np.array(points, dtype=np.result_type(points.dtype, np.float32), copy=True)
    xyz = points[:, :3].astype(np.float64)
    out[:, :3] = xyz @ T[:3, :3].T + T[:3, 3]
    return out


def is_valid_pose(T: np.ndarray, atol: float = 1e-4) -> bool:
    """True for a finite 4x4 rigid transform (orthonormal rotation, det +1, last row 0001)."""
    T = np.asarray(T)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return (
        np.allclose(T[3], [0, 0, 0, 1], atol=atol)
        and np.allclose(R @ R.T, np.eye(3), atol=atol * 10)
        and abs(np.linalg.det(R) - 1.0) < atol * 10
    )


def interpolate_pose(t: float, t0: float, T0: np.ndarray, t1: float, T1: np.ndarray) -> np.ndarray:
    """Pose at time t between (t0, T0) and (t1, T1): linear translation, SLERP rotation.

    Outside [t0, t1] it extrapolates linearly in translation and clamps the rotation,
    which keeps small odometry delays harmless without inventing large rotations.
    """
    if t1 == t0:
        return np.array(T0, dtype=np.float64, copy=True)
    if t1 < t0:
        raise InputError(f"interpolate_pose: t1 ({t1}) must not be before t0 ({t0})")
    a = (t - t0) / (t1 - t0)
    rots = Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]]))
    R = Slerp([0.0, 1.0], rots)(np.clip(a, 0.0, 1.0))
    trans = (1 - a) * T0[:3, 3] + a * T1[:3, 3]
    return make_pose(R, trans)
