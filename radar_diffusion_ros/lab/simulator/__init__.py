"""Paired radar/LiDAR simulator of procedural urban drives, written in the VoD layout.

``iter_frames`` yields :class:`SimulatedFrame` objects in memory (with per-point truth:
LiDAR class labels, radar point kinds); ``simulate`` writes them as a View-of-Delft-style
dataset that the VoD reader loads like the real thing. Deterministic per seed.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.lab.simulator import labels
from radar_diffusion_ros.lab.simulator.lidar import LidarConfig, scan_lidar
from radar_diffusion_ros.lab.simulator.radar import RadarConfig, scan_radar
from radar_diffusion_ros.lab.simulator.scene import Scene, SceneConfig, generate_scene
from radar_diffusion_ros.lab.simulator.sensors import (
    ClipSensors,
    SensorRandomisation,
    draw_sensors,
)
from radar_diffusion_ros.lab.simulator.writer import (
    VodWriter,
    calib_text,
    pose_text,
    split_frames,
)

__all__ = [
    "ClipSensors",
    "LidarConfig",
    "RadarConfig",
    "SceneConfig",
    "SensorRandomisation",
    "SensorRig",
    "SimConfig",
    "SimulatedFrame",
    "SimulationSummary",
    "clip_sizes",
    "iter_frames",
    "labels",
    "simulate",
]


def _pose(xyz, rpy_deg) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy_deg, degrees=True).as_matrix()
    T[:3, 3] = xyz
    return T


@dataclass(frozen=True)
class SensorRig:
    """Mounting of the sensors on the ego (base frame: ground under the rear axle, x forward).

    The LiDAR sits 1.73 m above the ground (``GroundConfig.sensor_height``); by default the
    radar is low at the front (0.5 m), offset ~2.2 m from the LiDAR and slightly rotated,
    like a real calibration (per-clip draws move it, see ``sensors.py``). The camera only
    defines the VoD calib/pose frames.
    """

    lidar_xyz: tuple[float, float, float] = (1.5, 0.0, 1.73)
    radar_in_lidar_xyz: tuple[float, float, float] = (1.8, 0.04, -1.23)
    radar_in_lidar_rpy_deg: tuple[float, float, float] = (0.3, -0.8, 0.6)
    camera_in_lidar_xyz: tuple[float, float, float] = (0.9, 0.08, -0.35)
    camera_pitch_deg: float = 2.0  # looks slightly down
    intrinsics: tuple[float, float, float, float] = (1500.0, 1500.0, 960.0, 620.0)

    @property
    def radar_height(self) -> float:
        """Height of the radar above the ground under the base (m)."""
        return float(self.T_base_radar[2, 3])

    @property
    def T_base_radar(self) -> np.ndarray:
        return self.T_base_lidar @ self.T_lidar_radar

    @property
    def T_base_lidar(self) -> np.ndarray:
        return _pose(self.lidar_xyz, (0.0, 0.0, 0.0))

    @property
    def T_lidar_radar(self) -> np.ndarray:
        return _pose(self.radar_in_lidar_xyz, self.radar_in_lidar_rpy_deg)

    @property
    def T_lidar_cam(self) -> np.ndarray:
        # Camera axes (x right, y down, z forward) expressed in the LiDAR frame.
        R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        tilt = Rotation.from_euler("x", -self.camera_pitch_deg, degrees=True).as_matrix()
        T = np.eye(4)
        T[:3, :3] = R @ tilt
        T[:3, 3] = self.camera_in_lidar_xyz
        return T

    @property
    def T_cam_lidar(self) -> np.ndarray:
        return np.linalg.inv(self.T_lidar_cam)

    @property
    def T_cam_radar(self) -> np.ndarray:
        return self.T_cam_lidar @ self.T_lidar_radar

    @property
    def P(self) -> np.ndarray:
        fx, fy, cx, cy = self.intrinsics
        return np.array([[fx, 0, cx, 0], [0, fy, cy, 0], [0, 0, 1, 0]], dtype=np.float64)


@dataclass(frozen=True)
class SimConfig:
    """Scene, sensors and their per-clip randomisation.

    With ``sensors`` set (the default) every clip draws its own sensor setup around a
    View-of-Delft-like or an Astyx-like profile (mount height, LiDAR type, radar error
    model, see :class:`SensorRandomisation`); with ``sensors=None`` every clip uses
    ``lidar``, ``radar`` and ``rig`` as given.
    """

    scene: SceneConfig = field(default_factory=SceneConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    radar: RadarConfig = field(default_factory=RadarConfig)
    rig: SensorRig = field(default_factory=SensorRig)
    sensors: SensorRandomisation | None = field(default_factory=SensorRandomisation)

    def clip_sensors(self, seed: int, clip: int) -> ClipSensors:
        """The sensor setup of clip ``clip`` (deterministic per seed and clip)."""
        if self.sensors is None:
            return ClipSensors("fixed", self.rig, self.lidar, self.radar)
        rng = np.random.default_rng([seed, clip, 2_000_003])
        return draw_sensors(rng, self.sensors, self.rig, self.radar)


@dataclass(frozen=True)
class SimulatedFrame:
    """One paired frame with its truth. Clouds are in their sensor frames.

    Poses are in the clip's odometry frame (what the pose files hold); frames of
    different clips share no frame.
    """

    index: int  # global frame index (the file number)
    clip: int
    time: float  # seconds since the clip's start
    lidar: np.ndarray  # (M, 4) float32 x, y, z, reflectance 0..255
    lidar_label: np.ndarray  # (M,) uint8 class ids (labels.CLASS_NAMES)
    radar: np.ndarray  # (N, 7) float32 x, y, z, RCS, v_r, v_r_compensated, time
    radar_kind: np.ndarray  # (N,) uint8 (labels.RADAR_KIND_NAMES)
    radar_label: np.ndarray  # (N,) uint8 class id of the scatterer (NONE for clutter)
    T_odom_lidar: np.ndarray
    T_odom_radar: np.ndarray
    T_odom_cam: np.ndarray
    T_map_odom: np.ndarray
    T_utm_map: np.ndarray
    T_radar_lidar: np.ndarray
    ego_velocity: np.ndarray  # (3,) world velocity of the radar, m/s
    hilly: bool
    radar_height: float = 0.5  # radar above the ground under the ego (m)
    profile: str = "fixed"  # sensor profile of the clip (vod / astyx / fixed)
    lidar_beams: int = 64

    @property
    def frame_id(self) -> str:
        return f"{self.index:05d}"

    @property
    def ground_mask(self) -> np.ndarray:
        """LiDAR points on walkable/drivable ground (what ground removal should drop)."""
        return np.isin(self.lidar_label, labels.GROUND_CLASSES)

    @property
    def object_mask(self) -> np.ndarray:
        return np.isin(self.lidar_label, labels.OBJECT_CLASSES)

    @property
    def radar_spurious(self) -> np.ndarray:
        """Radar points with no real surface at their position (ghosts, clutter)."""
        return np.isin(self.radar_kind, labels.SPURIOUS_KINDS)


@dataclass(frozen=True)
class SimulationSummary:
    out_dir: Path
    frames: int
    clips: int
    seconds: float


def clip_sizes(frames: int, clips: int) -> list[int]:
    """``frames`` split into ``clips`` near-equal consecutive clips."""
    if frames < 1:
        raise InputError(f"simulate: frames must be >= 1, got {frames}")
    if clips < 1 or clips > frames:
        raise InputError(f"simulate: clips must be in 1..frames ({frames}), got {clips}")
    base, extra = divmod(frames, clips)
    return [base + (1 if c < extra else 0) for c in range(clips)]


def _odom_offset(rng: np.random.Generator) -> np.ndarray:
    """Where a clip's local scene sits in its odometry frame: far away, any heading."""
    r = rng.uniform(300.0, 3000.0)
    a = rng.uniform(0, 2 * np.pi)
    return _pose(
        (r * np.cos(a), r * np.sin(a), rng.uniform(-20, 20)),
        (0, 0, np.degrees(rng.uniform(-np.pi, np.pi))),
    )


def _frames_of_clip(
    scene: Scene,
    clip: int,
    first_index: int,
    count: int,
    seed: int,
    cfg: SimConfig,
    offsets,
    sensors: ClipSensors,
) -> Iterator[SimulatedFrame]:
    rig = sensors.rig
    T_base_lidar = rig.T_base_lidar
    T_lidar_radar = rig.T_lidar_radar
    T_base_radar = T_base_lidar @ T_lidar_radar
    T_odom_scene, T_map_odom, T_utm_map = offsets
    dt = 5e-3
    for i in range(count):
        t = i * cfg.scene.frame_period
        rng = np.random.default_rng([seed, clip, i, 7])
        T_scene_base = scene.ego_base_pose(t)
        T_scene_lidar = T_scene_base @ T_base_lidar
        T_scene_radar = T_scene_base @ T_base_radar
        p_next = (scene.ego_base_pose(t + dt) @ T_base_radar)[:3, 3]
        p_prev = (scene.ego_base_pose(t - dt) @ T_base_radar)[:3, 3]
        v_radar = (p_next - p_prev) / (2 * dt)
        prims = scene.primitives_at(t)
        key = (seed * 7919 + clip * 104729 + i) & 0x7FFFFFFF
        lidar, lidar_label = scan_lidar(prims, scene.ground, T_scene_lidar, sensors.lidar, rng, key)
        radar = scan_radar(prims, scene.ground, T_scene_radar, v_radar, sensors.radar, rng, key + 1)
        T_odom_lidar = T_odom_scene @ T_scene_lidar
        yield SimulatedFrame(
            index=first_index + i,
            clip=clip,
            time=t,
            lidar=lidar,
            lidar_label=lidar_label,
            radar=radar.points,
            radar_kind=radar.kind,
            radar_label=radar.label,
            T_odom_lidar=T_odom_lidar,
            T_odom_radar=T_odom_scene @ T_scene_radar,
            T_odom_cam=T_odom_lidar @ rig.T_lidar_cam,
            T_map_odom=T_map_odom,
            T_utm_map=T_utm_map,
            T_radar_lidar=np.linalg.inv(T_lidar_radar),
            ego_velocity=T_odom_scene[:3, :3] @ v_radar,
            hilly=scene.hilly,
            radar_height=rig.radar_height,
            profile=sensors.profile,
            lidar_beams=sensors.lidar.beams,
        )


def iter_frames(
    frames: int, seed: int, clips: int = 1, config: SimConfig | None = None
) -> Iterator[SimulatedFrame]:
    """Yield ``frames`` frames of ``clips`` concatenated clips (each a new scene)."""
    cfg = config or SimConfig()
    sizes = clip_sizes(frames, clips)
    rng_world = np.random.default_rng([seed, 991])
    T_map_odom = _pose(
        (*rng_world.uniform(-1500, 1500, 2), 0.0),
        (0, 0, np.degrees(rng_world.uniform(-np.pi, np.pi))),
    )
    T_utm_map = _pose((594000.0, 5762000.0, 0.0), (0, 0, rng_world.uniform(-2.0, 2.0)))
    first = 0
    for clip, count in enumerate(sizes):
        rng = np.random.default_rng([seed, clip, 1_000_003])
        duration = count * cfg.scene.frame_period
        sensors = cfg.clip_sensors(seed, clip)
        scene_cfg = dataclasses.replace(cfg.scene, density=cfg.scene.density * sensors.density)
        scene = generate_scene(rng, duration, scene_cfg)
        offsets = (_odom_offset(rng), T_map_odom, T_utm_map)
        yield from _frames_of_clip(scene, clip, first, count, seed, cfg, offsets, sensors)
        first += count


def simulate(
    out_dir: str | Path,
    frames: int,
    seed: int,
    clips: int = 1,
    config: SimConfig | None = None,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SimulationSummary:
    """Write a VoD-layout dataset of ``frames`` simulated frames into ``out_dir`` (atomically)."""
    cfg = config or SimConfig()
    sizes = clip_sizes(frames, clips)

    def calib_of(clip: int) -> dict[str, str]:
        rig = cfg.clip_sensors(seed, clip).rig
        return {
            "lidar": calib_text(rig.P, rig.T_cam_lidar, np.linalg.inv(rig.T_base_lidar)),
            "radar": calib_text(
                rig.P,
                rig.T_cam_radar,
                np.linalg.inv(rig.T_base_radar),
                radar_height=round(rig.radar_height, 4),
            ),
        }

    calibs = {c: calib_of(c) for c in range(len(sizes))}
    t0 = time.perf_counter()
    with VodWriter(out_dir, overwrite=overwrite) as writer:
        for n, frame in enumerate(iter_frames(frames, seed, clips, cfg), start=1):
            calib = calibs[frame.clip]
            T_map_cam = frame.T_map_odom @ frame.T_odom_cam
            pose = pose_text(frame.T_odom_cam, T_map_cam, frame.T_utm_map @ T_map_cam)
            writer.write_frame(frame.frame_id, frame.radar, frame.lidar, calib, pose)
            if progress is not None:
                progress(n, frames)
        splits = split_frames(sizes)
        writer.write_splits({k: [f"{i:05d}" for i in v] for k, v in splits.items()})
    return SimulationSummary(Path(out_dir), frames, clips, time.perf_counter() - t0)
