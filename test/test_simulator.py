"""The paired radar/LiDAR simulator: determinism, VoD file formats, sensor models, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros.core.geometry import invert, is_valid_pose
from radar_diffusion_ros.errors import ConfigError, DatasetError, InputError
from radar_diffusion_ros.lab import simulator as sim
from radar_diffusion_ros.lab.simulator import labels as L
from radar_diffusion_ros.lab.simulator.writer import split_frames

FRAMES, CLIPS, SEED = 6, 2, 4  # seed 4: a VoD-like clip, then an Astyx-like one


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def _read_calib(path: Path) -> dict[str, np.ndarray]:
    out = {}
    for line in path.read_text().splitlines():
        key, _, values = line.partition(":")
        out[key] = np.array(values.split(), dtype=np.float64)
    return out


def _T(values: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3] = values.reshape(3, 4)
    return T


def _read_pose(path: Path) -> dict[str, np.ndarray]:
    out = {}
    for line in path.read_text().splitlines():
        obj = json.loads(line)
        ((key, values),) = obj.items()
        out[key] = np.array(values, dtype=np.float64).reshape(4, 4)
    return out


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "ds"
    sim.simulate(out, frames=FRAMES, seed=SEED, clips=CLIPS)
    return out


@pytest.fixture(scope="module")
def frames() -> list[sim.SimulatedFrame]:
    return list(sim.iter_frames(FRAMES, SEED, clips=CLIPS))


# --- determinism -----------------------------------------------------------------------------


def test_same_seed_gives_identical_files(dataset: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    sim.simulate(again, frames=FRAMES, seed=SEED, clips=CLIPS)
    a, b = _files(dataset), _files(again)
    assert a.keys() == b.keys()
    assert all(a[k] == b[k] for k in a), [k for k in a if a[k] != b[k]][:5]


def test_other_seed_differs(dataset: Path, tmp_path: Path) -> None:
    other = tmp_path / "other"
    sim.simulate(other, frames=2, seed=SEED + 1)
    rel = "lidar/training/velodyne/00000.bin"
    assert (other / rel).read_bytes() != (dataset / rel).read_bytes()


def test_in_memory_frames_match_files(dataset: Path, frames) -> None:
    for f in frames:
        radar = np.fromfile(dataset / f"radar/training/velodyne/{f.frame_id}.bin", dtype=np.float32)
        np.testing.assert_array_equal(radar.reshape(-1, 7), f.radar)
        lidar = np.fromfile(dataset / f"lidar/training/velodyne/{f.frame_id}.bin", dtype=np.float32)
        np.testing.assert_array_equal(lidar.reshape(-1, 4), f.lidar)


# --- file formats ------------------------------------------------------------------------------


def test_layout_and_binary_sizes(dataset: Path) -> None:
    ids = [f"{i:05d}" for i in range(FRAMES)]
    for sensor, cols in (("radar", 7), ("lidar", 4)):
        base = dataset / sensor / "training"
        for sub, ext in (("velodyne", "bin"), ("calib", "txt"), ("pose", "json")):
            assert sorted(p.stem for p in (base / sub).glob(f"*.{ext}")) == ids
        for i in ids:
            size = (base / "velodyne" / f"{i}.bin").stat().st_size
            assert size > 0 and size % (cols * 4) == 0
    assert not list(dataset.parent.glob("*.tmp-*")), "temporary folder left behind"


def test_calib_files_parse_and_chain(dataset: Path) -> None:
    lid = _read_calib(dataset / "lidar/training/calib/00000.txt")
    rad = _read_calib(dataset / "radar/training/calib/00000.txt")
    keys = ["P0", "P1", "P2", "P3", "R0_rect", "Tr_velo_to_cam", "Tr_imu_to_velo"]
    assert list(lid) == keys
    assert list(rad) == [*keys, "radar_height"]  # the mount, which the VoD reader reads
    for c in (lid, rad):
        assert all(c[f"P{i}"].size == 12 for i in range(4))
        np.testing.assert_allclose(c["R0_rect"].reshape(3, 3), np.eye(3))
        assert is_valid_pose(_T(c["Tr_velo_to_cam"]))
    T_cam_lidar, T_cam_radar = _T(lid["Tr_velo_to_cam"]), _T(rad["Tr_velo_to_cam"])
    # Camera frame: z forward = the LiDAR's x, y down = -z.
    np.testing.assert_allclose(T_cam_lidar[:3, :3] @ [1, 0, 0], [0, 0, 1], atol=0.05)
    np.testing.assert_allclose(T_cam_lidar[:3, :3] @ [0, 0, 1], [0, -1, 0], atol=0.05)
    T_radar_lidar = invert(T_cam_radar) @ T_cam_lidar
    shift = np.linalg.norm(T_radar_lidar[:3, 3])
    angle = np.degrees(np.arccos((np.trace(T_radar_lidar[:3, :3]) - 1) / 2))
    # Per-clip mounts: a low radar in the bumper (VoD-like) or a high one near the LiDAR
    # (Astyx-like); either way the LiDAR is 1.73 m up and a real calibration is never
    # exactly aligned.
    height = rad["radar_height"].item()
    assert 0.3 <= height <= 1.65
    assert 0.2 < shift < 3.0
    assert 0.05 < angle < 5.0
    assert T_radar_lidar[2, 3] == pytest.approx(1.73 - height, abs=0.1)


def test_calib_radar_height_is_read_per_clip(dataset: Path) -> None:
    from radar_diffusion_ros.datasets import open_dataset

    ds = open_dataset(dataset)
    clip = [sim.SimConfig().clip_sensors(SEED, c).rig.radar_height for c in range(CLIPS)]
    heights = [ds.radar_height(i) for i in range(FRAMES)]
    per_clip = FRAMES // CLIPS
    for i, h in enumerate(heights):
        assert h == pytest.approx(clip[i // per_clip], abs=1e-4)


def test_calib_keys_match_real_vod(dataset: Path, real_vod_root: Path) -> None:
    for sensor in ("radar", "lidar"):
        real = next((real_vod_root / sensor / "training" / "calib").glob("*.txt"))
        keys = [line.split(":")[0] for line in real.read_text().splitlines() if line.strip()]
        ours = _read_calib(dataset / sensor / "training" / "calib" / "00000.txt")
        # The simulator adds the radar's mount height as one extra key.
        assert list(ours) == keys + (["radar_height"] if sensor == "radar" else [])


def test_pose_files_are_json_lines(dataset: Path) -> None:
    for i in range(FRAMES):
        path = dataset / f"lidar/training/pose/{i:05d}.json"
        assert path.read_bytes() == (dataset / f"radar/training/pose/{i:05d}.json").read_bytes()
        with pytest.raises(json.JSONDecodeError):
            json.loads(path.read_text())  # like the real files: one object per line
        poses = _read_pose(path)
        assert list(poses) == ["odomToCamera", "mapToCamera", "UTMToCamera"]
        assert all(is_valid_pose(T) for T in poses.values())
        assert abs(poses["UTMToCamera"][0, 3]) > 1e5  # UTM easting


def test_pose_keys_match_real_vod(dataset: Path, real_vod_root: Path) -> None:
    real = next((real_vod_root / "lidar" / "training" / "pose").glob("*.json"))
    keys = [next(iter(json.loads(line))) for line in real.read_text().splitlines()]
    assert list(_read_pose(dataset / "lidar/training/pose/00000.json")) == keys


def test_poses_map_camera_points_into_the_world(dataset: Path, frames) -> None:
    """Static LiDAR structure lines up across frames through odomToCamera @ Tr_velo_to_cam."""
    from scipy.spatial import cKDTree

    T_cam_lidar = _T(_read_calib(dataset / "lidar/training/calib/00000.txt")["Tr_velo_to_cam"])

    def world(i: int, wrong: bool = False) -> np.ndarray:
        f = frames[i]
        static = ~np.isin(f.lidar_label, (*L.DYNAMIC_CLASSES, *L.GROUND_CLASSES))
        T_odom_cam = _read_pose(dataset / f"lidar/training/pose/{i:05d}.json")["odomToCamera"]
        T = (invert(T_odom_cam) if wrong else T_odom_cam) @ T_cam_lidar
        return f.lidar[static, :3] @ T[:3, :3].T + T[:3, 3]

    d, _ = cKDTree(world(2)).query(world(0))
    d_wrong, _ = cKDTree(world(2, wrong=True)).query(world(0, wrong=True))
    # A 16-beam scan is sparser: its nearest neighbours in another scan lie further away.
    assert np.median(d) < (0.1 if frames[0].lidar_beams == 64 else 0.25)
    assert np.median(d_wrong) > 5 * np.median(d)


def test_image_sets(dataset: Path) -> None:
    ids = [f"{i:05d}" for i in range(FRAMES)]
    for sensor in ("radar", "lidar"):
        sets = {
            s: (dataset / sensor / "ImageSets" / f"{s}.txt").read_text().split()
            for s in ("train", "val", "test", "full")
        }
        assert sets["full"] == ids
        parts = [set(sets[s]) for s in ("train", "val", "test")]
        assert not (parts[0] & parts[1]) and not (parts[0] & parts[2]) and not (parts[1] & parts[2])
        assert set().union(*parts) == set(ids)
        assert sets["train"]


def test_split_frames_by_clip() -> None:
    s = split_frames([10, 10, 10, 10, 10, 10, 10])
    assert s["test"] == list(range(60, 70)) and s["val"] == list(range(50, 60))
    assert len(s["train"]) == 50 and s["full"] == list(range(70))
    one = split_frames([20])
    assert (len(one["train"]), len(one["val"]), len(one["test"])) == (14, 3, 3)


def test_clip_breaks_are_pose_jumps(dataset: Path) -> None:
    pos = [
        _read_pose(dataset / f"lidar/training/pose/{i:05d}.json")["odomToCamera"][:3, 3]
        for i in range(FRAMES)
    ]
    steps = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    boundary = FRAMES // CLIPS - 1  # clips of 3 frames: the jump is between 2 and 3
    inside = np.delete(steps, boundary)
    assert np.all((inside > 0.4) & (inside < 1.3))  # 5-12 m/s at 10 Hz
    assert steps[boundary] > 50.0


# --- sensor models ------------------------------------------------------------------------------


def test_radar_counts_fov_and_columns(frames) -> None:
    for f in frames:
        r = f.radar
        assert r.dtype == np.float32 and r.shape[1] == 7
        # Per-clip profiles: a sparse VoD-like radar or a dense Astyx-like 4D radar.
        lo, hi = (60, 700) if f.profile == "vod" else (300, 3700)
        assert lo <= len(r) <= hi, (f.profile, len(r))
        rng = np.linalg.norm(r[:, :3], axis=1)
        az = np.degrees(np.arctan2(r[:, 1], r[:, 0]))
        el = np.degrees(np.arcsin(r[:, 2] / rng))
        el_fov = 15.0 if f.profile == "vod" else 10.0
        assert np.all(np.abs(az) <= 60.0 + 1e-3) and np.all(np.abs(el) <= el_fov + 1e-3)
        assert rng.max() <= 100.0 + 1e-3 and np.all(r[:, 6] == 0)
        assert len(f.radar_kind) == len(r) == len(f.radar_label)
    all_r = np.concatenate([np.linalg.norm(f.radar[:, :3], axis=1) for f in frames])
    assert np.mean(all_r > 50) > 0.01  # sees beyond 50 m


def test_radar_truth_flags_and_doppler(frames) -> None:
    kinds = np.concatenate([f.radar_kind for f in frames])
    for k in (L.DIRECT, L.GHOST_WALL, L.GHOST_GROUND, L.CLUTTER, L.THROUGH):
        assert np.any(kinds == k), L.RADAR_KIND_NAMES[k]
    spurious = np.mean(np.isin(kinds, L.SPURIOUS_KINDS))
    assert 0.02 < spurious < 0.3
    for f in frames:
        static = (f.radar_kind == L.DIRECT) & ~np.isin(f.radar_label, L.DYNAMIC_CLASSES)
        v_r, v_rc = f.radar[static, 4], f.radar[static, 5]
        # Ego moves forward: static things ahead approach (negative v_r), compensated ~0.
        assert np.median(v_r) < -3.0
        assert np.median(np.abs(v_rc)) < 0.15
        # Radial velocity of static points is -v_ego . u (u = direction in the world).
        u = f.radar[static, :3] / np.linalg.norm(f.radar[static, :3], axis=1, keepdims=True)
        v_ego_radar = f.T_odom_radar[:3, :3].T @ f.ego_velocity
        np.testing.assert_allclose(np.median(v_r + u @ v_ego_radar), 0.0, atol=0.1)


def test_flat_surface_rcs_moves_only_that_attribute() -> None:
    """The reported RCS of flat-surface detections (fitted to the real sets' statistics)
    shifts by the offset, and nothing else of the scan changes: the same points, kinds,
    Doppler and the same random stream for everything after."""
    import dataclasses

    def scans(offset: float) -> list[sim.SimulatedFrame]:
        radar = dataclasses.replace(sim.RadarConfig(), flat_rcs_offset_db=offset)
        cfg = sim.SimConfig(radar=radar, sensors=None)  # the fixed rig: no profile's offset
        return list(sim.iter_frames(4, seed=5, clips=2, config=cfg))

    for a, b in zip(scans(0.0), scans(30.0), strict=True):
        rest = [0, 1, 2, 4, 5, 6]  # x, y, z, v_r, v_r compensated, time
        np.testing.assert_array_equal(a.radar[:, rest], b.radar[:, rest])
        np.testing.assert_array_equal(a.radar_kind, b.radar_kind)
        np.testing.assert_array_equal(a.lidar, b.lidar)
        flat = np.isin(a.radar_label, [L.GROUND, L.SIDEWALK])
        np.testing.assert_allclose(b.radar[flat, 3] - a.radar[flat, 3], 30.0, atol=1e-4)
        np.testing.assert_array_equal(a.radar[~flat, 3], b.radar[~flat, 3])
    assert flat.any()


def test_radar_sees_what_lidar_cannot(frames) -> None:
    through = sum(int(np.sum(f.radar_kind == L.THROUGH)) for f in frames)
    assert through > 0


def test_lidar_scan_and_labels(frames) -> None:
    for f in frames:
        p = f.lidar
        assert p.dtype == np.float32 and p.shape[1] == 4 and len(p) == len(f.lidar_label)
        # Per clip an HDL-64-like (VoD) or a VLP-16-like (Astyx) LiDAR.
        if f.lidar_beams == 64:
            assert 60_000 < len(p) <= 64 * 3100
            el_lo, el_hi, per_octant = -25.2, 2.4, 1000
        else:
            assert f.lidar_beams == 16 and 10_000 < len(p) <= 16 * 1800
            el_lo, el_hi, per_octant = -15.3, 15.3, 300
        rng = np.linalg.norm(p[:, :3], axis=1)
        el = np.degrees(np.arcsin(p[:, 2] / rng))
        assert rng.max() < 100.1 and el.min() > el_lo and el.max() < el_hi
        assert p[:, 3].min() >= 1.0 and p[:, 3].max() <= 255.0
        az = np.degrees(np.arctan2(p[:, 1], p[:, 0]))
        assert np.histogram(az, bins=8, range=(-180, 180))[0].min() > per_octant  # all around
        present = set(np.unique(f.lidar_label).tolist())
        assert {L.GROUND, L.SIDEWALK, L.CURB} <= present
        assert len(present & set(L.OBJECT_CLASSES)) >= 4


def test_lidar_range_noise_on_flat_ground() -> None:
    cfg = sim.SimConfig(scene=sim.SceneConfig(terrain="flat"))
    f = next(sim.iter_frames(1, 5, config=cfg))
    near = (f.lidar_label == L.GROUND) & (np.linalg.norm(f.lidar[:, :2], axis=1) < 8)
    z = f.lidar[near, 2]
    # Flat road 1.73 m below the sensor, with ~2 cm range noise (the constant grade of a
    # flat scene is 0).
    assert abs(np.median(z) + 1.73) < 0.01
    assert 0.003 < np.std(z) < 0.03


def test_hilly_terrain_is_not_a_plane_in_the_sensor_frame() -> None:
    cfg = sim.SimConfig(scene=sim.SceneConfig(terrain="hilly"))
    f = next(sim.iter_frames(1, 2, config=cfg))
    assert f.hilly
    ground = f.lidar[f.lidar_label == L.GROUND]
    r = np.linalg.norm(ground[:, :2], axis=1)
    # Fit a plane to the near ground, look at the residual far away.
    near = r < 10
    A = np.column_stack([ground[near, :2], np.ones(near.sum())])
    coef, *_ = np.linalg.lstsq(A, ground[near, 2], rcond=None)
    far = (r > 30) & (r < 70)
    resid = ground[far, 2] - np.column_stack([ground[far, :2], np.ones(far.sum())]) @ coef
    assert np.percentile(np.abs(resid), 75) > 0.3


def test_open_sides_replace_facades_with_street_furniture() -> None:
    """With every straight side open no facade lines the street (only the backdrop blocks,
    >= 12 m off it, remain) and parked bicycles and bollards stand there; at 0 the scene is
    the street canyon of the older simulator, draw for draw."""
    from radar_diffusion_ros.lab.simulator.road import centreline_tree, footprint_distance
    from radar_diffusion_ros.lab.simulator.scene import generate_scene

    def scene(open_sides: float):
        cfg = sim.SceneConfig(open_sides=open_sides)
        return generate_scene(np.random.default_rng(11), 8.0, cfg)

    canyon, again, open_ = scene(0.0), scene(0.0), scene(1.0)
    np.testing.assert_array_equal(canyon.static.boxes.center, again.static.boxes.center)

    def buildings_near(s) -> int:
        b = s.static.boxes.take(np.nonzero(s.static.boxes.label == L.BUILDING)[0])
        return int(np.sum(footprint_distance(b, centreline_tree(s.road)) < 12.0))

    assert buildings_near(canyon) > 5
    assert buildings_near(open_) <= 1  # a bend may bring one backdrop block nearer
    assert np.sum(open_.static.boxes.label == L.CYCLIST) > 20  # parked bicycles
    assert np.sum(canyon.static.boxes.label == L.CYCLIST) == 0
    with pytest.raises(ConfigError, match="open_sides"):
        sim.SceneConfig(open_sides=1.5)


def test_street_mix_knobs_scale_what_they_name() -> None:
    """Parked bicycles line canyon pavements too, ``cars`` scales parked and oncoming cars,
    ``cyclists`` the riders; the defaults draw nothing new (the same scene, draw for draw)."""
    from radar_diffusion_ros.lab.simulator.scene import generate_scene

    def scene(**kw):
        return generate_scene(np.random.default_rng(12), 8.0, sim.SceneConfig(**kw))

    def count(s, label) -> int:
        return int(np.sum(s.static.boxes.label == label))

    base = scene()
    np.testing.assert_array_equal(
        base.static.boxes.center, scene(cars=1.0, cyclists=1.0).static.boxes.center
    )
    assert count(base, L.CYCLIST) == 0 and count(scene(parked_bicycles=1.0), L.CYCLIST) > 20
    assert count(scene(cars=0.0), L.CAR) == 0 < count(base, L.CAR)
    oncoming = [int(np.sum(scene(cars=c).movers.kind == L.CAR)) for c in (0.0, 1.0)]
    assert oncoming[0] <= 2 < oncoming[1]  # with no cars only the lead / follow car is left
    riders = [int(np.sum(scene(cyclists=c).movers.kind == L.CYCLIST)) for c in (1, 6)]
    assert riders[1] > riders[0] + 3
    for bad in ({"parked_bicycles": -0.1}, {"cars": -1.0}, {"cyclists": float("nan")}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            sim.SceneConfig(**bad)


# --- CLI and error handling -------------------------------------------------------------------


def test_cli_simulate(tmp_path: Path, capsys) -> None:
    from radar_diffusion_ros.cli import main

    out = tmp_path / "cli"
    args = ["simulate", "--out", str(out), "--frames", "3", "--seed", "1", "--quiet"]
    assert main(args) == 0
    assert "wrote 3 frames" in capsys.readouterr().out
    assert len(list((out / "radar/training/velodyne").glob("*.bin"))) == 3
    before = _files(out)
    assert main(args) == 2  # not empty: refuses without --overwrite...
    assert "not empty" in capsys.readouterr().err
    assert _files(out) == before  # ...and leaves it alone
    assert main([*args[:-1], "--frames", "2", "--overwrite", "--quiet"]) == 0
    assert len(list((out / "lidar/training/velodyne").glob("*.bin"))) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cli"]


def test_cli_open_sides_is_checked(tmp_path: Path, capsys) -> None:
    from radar_diffusion_ros.cli import main

    for flag, bad, why in (
        ("--open-sides", "1.5", "not in [0, 1]"),
        ("--parked-bicycles", "half", "not a number"),
        ("--cars", "-2", "not a finite number >= 0"),
        ("--cyclists", "inf", "not a finite number >= 0"),
    ):
        with pytest.raises(SystemExit) as stop:
            main(["simulate", "--out", str(tmp_path / "x"), flag, bad])
        assert stop.value.code == 2 and why in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_interrupted_run_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    real = sim.iter_frames

    def failing(*args, **kwargs):
        for i, f in enumerate(real(*args, **kwargs)):
            if i == 2:
                raise KeyboardInterrupt
            yield f

    monkeypatch.setattr(sim, "iter_frames", failing)
    with pytest.raises(KeyboardInterrupt):
        sim.simulate(tmp_path / "ds", frames=4, seed=0)
    assert list(tmp_path.iterdir()) == []


def test_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="frames"):
        sim.simulate(tmp_path / "a", frames=0, seed=0)
    with pytest.raises(InputError, match="clips"):
        sim.simulate(tmp_path / "a", frames=2, seed=0, clips=3)
    (tmp_path / "file").write_text("x")
    with pytest.raises(DatasetError, match="not a directory"):
        sim.simulate(tmp_path / "file", frames=1, seed=0)


def test_clip_sizes() -> None:
    assert sim.clip_sizes(10, 3) == [4, 3, 3]
    assert sim.clip_sizes(5, 1) == [5]


def test_clip_sensors_are_randomised_and_deterministic(frames) -> None:
    cfg = sim.SimConfig()
    draws = [cfg.clip_sensors(s, c) for s in range(10) for c in range(4)]
    assert draws[5] == cfg.clip_sensors(1, 1)  # the same (seed, clip) gives the same draw
    vod = [d for d in draws if d.profile == "vod"]
    astyx = [d for d in draws if d.profile == "astyx"]
    assert len(vod) > 5 and len(astyx) > 5
    # Mounts bracket View-of-Delft's 0.47 m and Astyx's 1.55 m; 64 / 16 LiDAR beams.
    assert min(d.rig.radar_height for d in vod) < 0.47 < max(d.rig.radar_height for d in vod)
    assert min(d.rig.radar_height for d in astyx) < 1.55 < max(d.rig.radar_height for d in astyx)
    assert {d.lidar.beams for d in vod} == {64} and {d.lidar.beams for d in astyx} == {16}
    assert len({d.radar.miss_seed for d in draws}) == len(draws)
    assert len({round(d.radar.az_sigma_deg, 6) for d in draws}) > 10
    # The test clips cover both profiles, and frames carry their clip's mount.
    assert {f.profile for f in frames} == {"vod", "astyx"}
    for f in frames:
        assert f.radar_height == pytest.approx(cfg.clip_sensors(SEED, f.clip).rig.radar_height)
    fixed = sim.SimConfig(sensors=None).clip_sensors(SEED, 0)
    assert fixed.profile == "fixed" and fixed.rig.radar_height == pytest.approx(0.5)
