"""VoD reader: synthetic VoD-layout folders with known poses/extrinsics, and the real frames."""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from radar_diffusion_ros.core.geometry import (
    invert,
    is_valid_pose,
    pose_from_xyzrpy,
    transform_points,
)
from radar_diffusion_ros.datasets.vod import (
    VoDDataset,
    load_lidar_bin,
    load_radar_bin,
    read_calib,
    read_extrinsic,
    read_pose,
)
from radar_diffusion_ros.errors import DatasetError

LOGGER = "radar_diffusion_ros.vod"

# VoD-like extrinsics: camera z forward, x right, y down; radar/LiDAR x forward, z up.
CAM_FROM_FLU = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], dtype=np.float64)
T_CAM_RADAR = pose_from_xyzrpy(0.05, 0.98, 1.44, 0.0, 0.0, 0.0)
T_CAM_RADAR[:3, :3] = CAM_FROM_FLU @ Rotation.from_euler("xyz", [0.01, -0.11, 0.014]).as_matrix()
T_RADAR_LIDAR = pose_from_xyzrpy(-2.5, -0.04, 1.18, 0.003, -0.009, 0.006)
T_CAM_LIDAR = T_CAM_RADAR @ T_RADAR_LIDAR


# --- writer helpers ---------------------------------------------------------------------------


def write_bin(path: Path, points: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.ascontiguousarray(points, dtype="<f4").tofile(path)


def write_calib(path: Path, T_cam_sensor: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    P = "1495.47 0.0 961.27 0.0 0.0 1495.47 624.90 0.0 0.0 0.0 1.0 0.0"
    tr = " ".join(f"{v:.17g}" for v in T_cam_sensor[:3].ravel())
    lines = [f"P{i}: {P}" for i in range(4)]
    lines += ["R0_rect: 1.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 1.0", f"Tr_velo_to_cam: {tr}"]
    path.write_text("\n".join([*lines, "Tr_imu_to_velo: ", ""]))


def write_pose(path: Path, T_odom_cam: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = []
    for key, offset in (("odomToCamera", 0.0), ("mapToCamera", 100.0), ("UTMToCamera", 5e5)):
        T = T_odom_cam.copy()
        T[:3, 3] += offset
        lines.append(json.dumps({key: T.ravel().tolist()}))
    path.write_text("\n".join(lines))


def radar_poses_along_x(n: int, step: float = 1.0) -> list[np.ndarray]:
    """World poses of the radar driving along x with a gentle left turn."""
    return [pose_from_xyzrpy(i * step, 0.1 * i, 0.5, 0.0, 0.0, 0.02 * i) for i in range(n)]


def make_vod(
    root: Path,
    numbers: list[int],
    radar_poses: list[np.ndarray | None] | None = None,
    seed: int = 0,
    radar_folders: tuple[str, ...] = ("radar",),
) -> dict[str, dict[str, np.ndarray]]:
    """Write a VoD-layout folder; returns the written clouds per frame id."""
    rng = np.random.default_rng(seed)
    if radar_poses is None:
        radar_poses = radar_poses_along_x(len(numbers))
    written: dict[str, dict[str, np.ndarray]] = {}
    for k, (num, T_odom_radar) in enumerate(zip(numbers, radar_poses, strict=True)):
        fid = f"{num:05d}"
        clouds = {}
        for m, folder in enumerate(radar_folders):
            radar = rng.normal(size=(20 + 5 * m + k, 7)).astype(np.float32)
            write_bin(root / folder / "training" / "velodyne" / f"{fid}.bin", radar)
            clouds[folder] = radar
        lidar = rng.normal(size=(100 + k, 4)).astype(np.float32)
        write_bin(root / "lidar" / "training" / "velodyne" / f"{fid}.bin", lidar)
        clouds["lidar"] = lidar
        for sensor, T in (("radar", T_CAM_RADAR), ("lidar", T_CAM_LIDAR)):
            write_calib(root / sensor / "training" / "calib" / f"{fid}.txt", T)
            if T_odom_radar is not None:
                T_odom_cam = T_odom_radar @ invert(T_CAM_RADAR)
                write_pose(root / sensor / "training" / "pose" / f"{fid}.json", T_odom_cam)
        written[fid] = clouds
    return written


def pose_file(root: Path, sensor: str, fid: str) -> Path:
    return root / sensor / "training" / "pose" / f"{fid}.json"


# --- synthetic layout -------------------------------------------------------------------------


def test_shapes_ids_and_lookup(tmp_path: Path) -> None:
    written = make_vod(tmp_path, [3, 4, 5])
    ds = VoDDataset(tmp_path)
    assert len(ds) == 3
    assert ds.frame_ids == ["00003", "00004", "00005"]
    assert ds.index_of("00004") == 1 and ds.index_of(5) == 2
    with pytest.raises(DatasetError, match="00009"):
        ds.index_of("00009")
    frames = list(ds)
    assert [f.frame_id for f in frames] == ds.frame_ids
    for f in frames:
        assert f.radar.dtype == np.float32 and f.radar.shape[1] == 7
        assert f.lidar is not None and f.lidar.dtype == np.float32 and f.lidar.shape[1] == 4
        np.testing.assert_array_equal(f.radar, written[f.frame_id]["radar"])
        np.testing.assert_array_equal(f.lidar, written[f.frame_id]["lidar"])
    assert ds[-1].frame_id == "00005"
    with pytest.raises(IndexError):
        ds[3]


def test_T_radar_lidar_and_calib(tmp_path: Path) -> None:
    make_vod(tmp_path, [0, 1])
    ds = VoDDataset(tmp_path)
    T = ds[0].T_radar_lidar
    np.testing.assert_allclose(T, T_RADAR_LIDAR, atol=1e-12)
    assert is_valid_pose(T)
    # a LiDAR point 10 m ahead of the LiDAR is 7.5 m ahead of the radar (LiDAR 2.5 m behind)
    p = transform_points(T, np.array([[10.0, 0.0, 0.0]]))
    assert p[0, 0] == pytest.approx(7.5, abs=0.05)
    calib = read_calib(tmp_path / "radar" / "training" / "calib" / "00000.txt")
    assert calib["R0_rect"].shape == (9,) and calib["Tr_imu_to_velo"].size == 0
    np.testing.assert_allclose(
        read_extrinsic(tmp_path / "lidar" / "training" / "calib" / "00001.txt"), T_CAM_LIDAR
    )


def test_pose_composition_moves_a_known_point(tmp_path: Path) -> None:
    poses = radar_poses_along_x(4, step=0.8)
    make_vod(tmp_path, [10, 11, 12, 13], poses)
    ds = VoDDataset(tmp_path)
    p_world = np.array([[20.0, -3.0, 1.0]])
    for i, T_true in enumerate(poses):
        T = ds[i].pose
        assert T is not None
        np.testing.assert_allclose(T, T_true, atol=1e-9)
        p_radar = transform_points(invert(T_true), p_world)
        np.testing.assert_allclose(transform_points(T, p_radar), p_world, atol=1e-9)
    # README: radar i into radar j = inv(T_cam_radar) inv(T_odom_cam[j]) T_odom_cam[i] T_cam_radar
    ci, cj = ds.camera_pose(0), ds.camera_pose(3)
    T_j_i = invert(T_CAM_RADAR) @ invert(cj) @ ci @ T_CAM_RADAR
    p_i = transform_points(invert(poses[0]), p_world)
    p_j = transform_points(invert(poses[3]), p_world)
    np.testing.assert_allclose(transform_points(T_j_i, p_i), p_j, atol=1e-9)
    assert read_pose(pose_file(tmp_path, "radar", "00010"), "mapToCamera")[0, 3] == pytest.approx(
        ci[0, 3] + 100.0
    )
    ds_map = VoDDataset(tmp_path, pose_key="mapToCamera")
    np.testing.assert_allclose(ds_map.pose(1)[:3, 3], poses[1][:3, 3] + 100.0, atol=1e-9)


def test_sequence_breaks_at_frame_gaps(tmp_path: Path) -> None:
    make_vod(tmp_path, [0, 1, 2, 5, 6, 8])
    ds = VoDDataset(tmp_path)
    assert ds.sequences.tolist() == [0, 0, 0, 1, 1, 2]
    assert [f.sequence for f in ds] == [0, 0, 0, 1, 1, 2]


def test_sequence_breaks_at_pose_jumps(tmp_path: Path) -> None:
    poses = radar_poses_along_x(8)
    poses[3:] = [pose_from_xyzrpy(10.0, 0, 0, 0, 0, 0) @ T for T in poses[3:]]  # 10 m jump
    poses[6:] = [pose_from_xyzrpy(0, 0, 0, 0, 0, np.radians(30)) @ T for T in poses[6:]]  # 30°
    make_vod(tmp_path, list(range(8)), poses)
    assert VoDDataset(tmp_path).sequences.tolist() == [0, 0, 0, 1, 1, 1, 2, 2]
    # the limits are arguments: looser ones keep everything in one clip
    loose = VoDDataset(tmp_path, max_pose_jump_m=20.0, max_pose_jump_deg=60.0)
    assert loose.sequences.tolist() == [0] * 8
    assert VoDDataset(tmp_path, max_pose_jump_m=0.5).sequences.tolist() == list(range(8))


def test_history_never_crosses_a_break(tmp_path: Path) -> None:
    make_vod(tmp_path, [0, 1, 2, 3, 4, 5, 6, 9, 10, 11])
    ds = VoDDataset(tmp_path)
    assert ds.history(6, 5) == [2, 3, 4, 5, 6]
    assert ds.history(1, 5) == [0, 1]
    assert ds.history(7, 5) == [7]
    assert ds.history(9, 5) == [7, 8, 9]
    assert ds.history(4, 1) == [4]
    for i in range(len(ds)):
        for n in (1, 3, 5):
            h = ds.history(i, n)
            assert h[-1] == i and len(h) <= n and h == sorted(h)
            assert len({ds.sequence(j) for j in h}) == 1
    with pytest.raises(DatasetError):
        ds.history(0, 0)


@pytest.mark.parametrize(
    "content",
    ["", "   \n", '{"odomToCamera": [1, 2', '{"odomToCamera": [1, 0, 0]}', "NON-RIGID"],
    ids=["empty", "blank", "broken-json", "short", "non-rigid"],
)
def test_bad_pose_file_warns_once_and_gives_none(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, content: str
) -> None:
    make_vod(tmp_path, list(range(5)))
    if content == "NON-RIGID":
        content = json.dumps({"odomToCamera": (2.0 * np.eye(4)).ravel().tolist()})
    for sensor in ("radar", "lidar"):
        pose_file(tmp_path, sensor, "00002").write_text(content)
    caplog.set_level(logging.WARNING, logger=LOGGER)
    ds = VoDDataset(tmp_path)
    frames = list(ds)  # never crashes
    assert frames[2].pose is None
    assert all(f.pose is not None for k, f in enumerate(frames) if k != 2)
    ds.history(4, 5)
    ds.sequences  # noqa: B018
    warned = [r for r in caplog.records if r.name == LOGGER and r.levelno == logging.WARNING]
    for sensor in ("radar", "lidar"):
        path = str(pose_file(tmp_path, sensor, "00002"))
        assert sum(path in r.getMessage() for r in warned) == 1
    assert len(warned) == 2
    # a pose-less frame does not merge its neighbours, and no history holds it
    assert ds.sequences.tolist() == [0, 0, 1, 2, 2]
    assert ds.history(2, 5) == [2]
    assert ds.history(4, 5) == [3, 4]


def test_missing_pose_bridging_option(tmp_path: Path) -> None:
    poses = radar_poses_along_x(7)
    poses[2] = None
    poses[5] = None
    poses[6] = pose_from_xyzrpy(50.0, 0, 0, 0, 0, 0) @ radar_poses_along_x(7)[6]
    make_vod(tmp_path, list(range(7)), poses)
    ds = VoDDataset(tmp_path, break_on_missing_pose=False)
    # 1 -> 3 bridged (2 m over 2 steps is within 2 x 3 m); 4 -> 6 jumps 50 m: break
    assert ds.sequences.tolist() == [0, 0, 0, 0, 0, 0, 1]
    assert ds.history(4, 5) == [0, 1, 3, 4]
    assert ds.history(6, 5) == [6]
    assert VoDDataset(tmp_path).sequences.tolist() == [0, 0, 1, 2, 2, 3, 4]


def test_pose_falls_back_to_lidar_folder(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    poses = radar_poses_along_x(3)
    make_vod(tmp_path, [0, 1, 2], poses)
    pose_file(tmp_path, "radar", "00001").unlink()  # missing: silent fallback
    pose_file(tmp_path, "radar", "00002").write_text("")  # broken: warned, then fallback
    caplog.set_level(logging.WARNING, logger=LOGGER)
    ds = VoDDataset(tmp_path)
    np.testing.assert_allclose(ds.pose(1), poses[1], atol=1e-9)
    np.testing.assert_allclose(ds.pose(2), poses[2], atol=1e-9)
    assert ds.sequences.tolist() == [0, 0, 0]
    msgs = [r.getMessage() for r in caplog.records if r.name == LOGGER]
    assert len(msgs) == 1 and str(pose_file(tmp_path, "radar", "00002")) in msgs[0]


def test_no_pose_file_at_all(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    make_vod(tmp_path, [0, 1], [None, radar_poses_along_x(2)[1]])
    caplog.set_level(logging.WARNING, logger=LOGGER)
    ds = VoDDataset(tmp_path)
    assert ds[0].pose is None and ds[1].pose is not None
    assert len([r for r in caplog.records if "00000" in r.getMessage()]) == 1
    assert read_pose(tmp_path / "nope.json") is None


@pytest.mark.parametrize("sensor", ["radar", "lidar"])
def test_truncated_bin_names_the_file(tmp_path: Path, sensor: str) -> None:
    make_vod(tmp_path, [0, 1])
    path = tmp_path / sensor / "training" / "velodyne" / "00001.bin"
    path.write_bytes(path.read_bytes()[:-6])
    ds = VoDDataset(tmp_path)  # listing reads nothing
    ds[0]
    with pytest.raises(DatasetError, match=r"00001\.bin.*truncated"):
        ds[1]
    loader = load_radar_bin if sensor == "radar" else load_lidar_bin
    with pytest.raises(DatasetError, match=re.escape(str(path))):
        loader(path)


def test_unreadable_and_empty_bins(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"missing\.bin"):
        load_radar_bin(tmp_path / "missing.bin")
    (tmp_path / "empty.bin").write_bytes(b"")
    assert load_radar_bin(tmp_path / "empty.bin").shape == (0, 7)
    assert load_lidar_bin(tmp_path / "empty.bin").shape == (0, 4)


@pytest.mark.parametrize(
    ("line", "match"),
    [
        (None, "Tr_velo_to_cam missing"),
        ("Tr_velo_to_cam: 1 0 0 0 0 1 0 0 0 0 1", "11 numbers"),
        ("Tr_velo_to_cam: 1 0 0 0 0 1 0 0 0 0 1 x", "non-numeric"),
        ("Tr_velo_to_cam: 2 0 0 0 0 1 0 0 0 0 1 0", "not a rigid"),
        ("Tr_velo_to_cam 1 0 0 0 0 1 0 0 0 0 1 0", "malformed"),
    ],
    ids=["missing-key", "count", "non-number", "non-rigid", "no-colon"],
)
def test_malformed_calib_names_the_file(tmp_path: Path, line: str | None, match: str) -> None:
    make_vod(tmp_path, [0, 1])
    path = tmp_path / "lidar" / "training" / "calib" / "00001.txt"
    kept = [ln for ln in path.read_text().splitlines() if not ln.startswith("Tr_velo_to_cam")]
    path.write_text("\n".join(kept + ([line] if line else [])))
    ds = VoDDataset(tmp_path)
    ds[0]
    with pytest.raises(DatasetError, match=match) as err:
        ds[1]
    assert str(path) in str(err.value)


def test_split_files(tmp_path: Path) -> None:
    make_vod(tmp_path, list(range(6)))
    sets = tmp_path / "lidar" / "ImageSets"
    sets.mkdir(parents=True)
    (sets / "train.txt").write_text("00000\n00001\n00004\n\n00099\n")
    radar_sets = tmp_path / "radar" / "ImageSets"
    radar_sets.mkdir(parents=True)
    (radar_sets / "val.txt").write_text("2\n3\n")
    assert VoDDataset(tmp_path, split="train").frame_ids == ["00000", "00001", "00004"]
    assert VoDDataset(tmp_path, split="train").sequences.tolist() == [0, 0, 1]
    assert VoDDataset(tmp_path, split="val").frame_ids == ["00002", "00003"]
    assert VoDDataset(tmp_path, split=sets / "train.txt").frame_ids == ["00000", "00001", "00004"]
    with pytest.raises(DatasetError, match="test"):
        VoDDataset(tmp_path, split="test")
    (sets / "empty.txt").write_text("00042\n")
    with pytest.raises(DatasetError, match="no frames"):
        VoDDataset(tmp_path, split="empty")


def test_radar_folder_selection(tmp_path: Path) -> None:
    written = make_vod(tmp_path, [0, 1, 2], radar_folders=("radar", "radar_5frames"))
    ds5 = VoDDataset(tmp_path, radar_folder="radar_5frames")
    for f in ds5:
        np.testing.assert_array_equal(f.radar, written[f.frame_id]["radar_5frames"])
        assert f.pose is not None  # calib and pose taken from radar/
    assert ds5[0].radar.shape[0] != VoDDataset(tmp_path)[0].radar.shape[0]
    with pytest.raises(DatasetError, match="radar_3frames"):
        VoDDataset(tmp_path, radar_folder="radar_3frames")


def test_with_lidar_intersection(tmp_path: Path) -> None:
    make_vod(tmp_path, [0, 1, 2, 3])
    (tmp_path / "lidar" / "training" / "velodyne" / "00002.bin").unlink()
    ds = VoDDataset(tmp_path)
    assert ds.frame_ids == ["00000", "00001", "00003"]
    assert ds.sequences.tolist() == [0, 0, 1]  # the missing frame is a gap
    radar_only = VoDDataset(tmp_path, with_lidar=False)
    assert len(radar_only) == 4 and radar_only[2].lidar is None
    np.testing.assert_allclose(radar_only[2].T_radar_lidar, T_RADAR_LIDAR, atol=1e-12)


def test_missing_root_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="velodyne"):
        VoDDataset(tmp_path / "nowhere")


# --- real VoD frames --------------------------------------------------------------------------


def test_real_frames(real_vod_root: Path) -> None:
    ds = VoDDataset(real_vod_root)
    assert ds.frame_ids == ["00549", "01047", "01201"]
    assert len(set(ds.sequences.tolist())) == 3  # not consecutive: three sequences
    for i, f in enumerate(ds):
        assert 242 <= f.radar.shape[0] <= 352 and f.radar.shape[1] == 7
        assert f.lidar is not None and 160_000 <= f.lidar.shape[0] <= 195_000
        assert ds.history(i, 5) == [i]
        assert is_valid_pose(f.T_radar_lidar)
        # the LiDAR is ~2.5 m behind and ~1.2 m above the radar
        np.testing.assert_allclose(f.T_radar_lidar[:3, 3], [-2.50, -0.04, 1.18], atol=0.05)
        # poses: the radar rides ~0.5 m above the odom ground plane, upright
        assert f.pose is not None and is_valid_pose(f.pose)
        assert f.pose[2, 3] == pytest.approx(0.5, abs=0.2)
        assert f.pose[2, 2] > 0.98
        # LiDAR moved into the radar frame overlaps the radar points
        lidar_in_radar = transform_points(f.T_radar_lidar, f.lidar)
        d, _ = cKDTree(lidar_in_radar[:, :3]).query(f.radar[:, :3].astype(np.float64))
        assert np.mean(d < 2.0) > 0.6
        # ...and clearly better than with the transform the wrong way round
        wrong = transform_points(invert(f.T_radar_lidar), f.lidar)
        d_wrong, _ = cKDTree(wrong[:, :3]).query(f.radar[:, :3].astype(np.float64))
        assert np.median(d) < 0.5 * np.median(d_wrong)


# --- the simulator's output (same layout) -----------------------------------------------------


def test_reads_simulator_output(tmp_path: Path) -> None:
    pytest.importorskip("radar_diffusion_ros.commands.simulate")
    from radar_diffusion_ros.cli import main

    out = tmp_path / "sim"
    assert main(["simulate", "--out", str(out), "--frames", "8", "--clips", "2", "--quiet"]) == 0
    ds = VoDDataset(out)
    assert ds.frame_ids == [f"{i:05d}" for i in range(8)]
    # clips have consecutive frame numbers: the break comes from the pose jump alone
    seqs = ds.sequences.tolist()
    assert seqs == sorted(seqs) and len(set(seqs)) == 2
    for i, f in enumerate(ds):
        assert f.radar.shape[1] == 7 and len(f.radar) > 0
        assert f.lidar is not None and f.lidar.shape[1] == 4 and len(f.lidar) > 10_000
        assert f.pose is not None and is_valid_pose(f.pose) and is_valid_pose(f.T_radar_lidar)
        h = ds.history(i, 5)
        assert h[-1] == i and {ds.sequence(j) for j in h} == {f.sequence}
        lidar_in_radar = transform_points(f.T_radar_lidar, f.lidar)
        d, _ = cKDTree(lidar_in_radar[:, :3]).query(f.radar[:, :3].astype(np.float64))
        # Astyx-like clips (dense radar, clutter, VLP-16) overlap less: real Astyx frames
        # 0-399 have 36-77 % of radar points within 2 m of LiDAR, VoD's 71-86 %.
        assert np.mean(d < 2.0) > 0.3
        assert 0.3 <= f.radar_height <= 1.65  # from the radar calib's radar_height key
    splits = {s: set(VoDDataset(out, split=s).frame_ids) for s in ("train", "test", "full")}
    assert not splits["train"] & splits["test"]
    assert splits["full"] == set(ds.frame_ids)
