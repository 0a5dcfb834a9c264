"""vod2bag: simulated and real VoD frames -> rosbag2 (mcap, sqlite3), read back two ways."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros.bags.vod2bag import (
    FRAME_PERIOD_NS,
    SEQUENCE_GAP_NS,
    convert_vod_to_bag,
    parse_frames,
)
from radar_diffusion_ros.cli import main
from radar_diffusion_ros.datasets.vod import VoDDataset
from radar_diffusion_ros.errors import DatasetError

TOPICS = {
    "/radar/points": "sensor_msgs/msg/PointCloud2",
    "/lidar/points": "sensor_msgs/msg/PointCloud2",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf_static": "tf2_msgs/msg/TFMessage",
}


@pytest.fixture(scope="module")
def sim_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from radar_diffusion_ros.lab.simulator import SimConfig, simulate

    out = tmp_path_factory.mktemp("sim") / "vod"
    simulate(out, frames=6, seed=3, clips=2, config=SimConfig(sensors=None))
    return out


def _read(bag: Path) -> dict[str, list[tuple[int, object, str]]]:
    from rosbags.highlevel import AnyReader

    got: dict[str, list[tuple[int, object, str]]] = {}
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got.setdefault(conn.topic, []).append((t, msg, conn.msgtype))
    return got


def _points(msg: object, names: tuple[str, ...]) -> np.ndarray:
    dtype = np.dtype(
        {
            "names": [f.name for f in msg.fields],
            "formats": ["<f4"] * len(msg.fields),
            "offsets": [f.offset for f in msg.fields],
            "itemsize": msg.point_step,
        }
    )
    rec = np.frombuffer(np.asarray(msg.data, dtype=np.uint8).tobytes(), dtype=dtype)
    return np.stack([rec[n] for n in names], axis=1)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_simulated_bag_contents(sim_root: Path, tmp_path: Path, storage: str) -> None:
    ds = VoDDataset(sim_root)
    assert len(ds) == 6 and len(set(ds.sequences.tolist())) == 2
    out = tmp_path / "bag"
    assert main(["vod2bag", str(sim_root), str(out), "--storage", storage, "--quiet"]) == 0
    assert out.is_dir() and not list(tmp_path.glob(".bag.tmp-*"))
    got = _read(out)
    assert set(got) == set(TOPICS)
    for topic, msgtype in TOPICS.items():
        assert {m[2] for m in got[topic]} == {msgtype}
    assert [len(got[t]) for t in ("/radar/points", "/lidar/points", "/odom", "/tf_static")] == [
        6,
        6,
        6,
        1,
    ]

    radar_names = ("x", "y", "z", "RCS", "v_r", "v_r_compensated", "time")
    stamps = []
    for i, (t, msg, _) in enumerate(got["/radar/points"]):
        assert [f.name for f in msg.fields] == list(radar_names)
        assert all(f.datatype == 7 and f.count == 1 for f in msg.fields)
        assert msg.header.frame_id == "radar"
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
        np.testing.assert_array_equal(_points(msg, radar_names), ds.radar(i))
        stamps.append(t)
    lid = got["/lidar/points"][2][1]
    assert lid.header.frame_id == "lidar"
    np.testing.assert_array_equal(_points(lid, ("x", "y", "z", "reflectance")), ds.lidar(2))

    # 10 Hz inside a clip, 0.1 s + 5 s across the clip break, monotonically increasing
    d = np.diff(stamps)
    seq = ds.sequences
    expected = np.where(seq[1:] != seq[:-1], FRAME_PERIOD_NS + SEQUENCE_GAP_NS, FRAME_PERIOD_NS)
    np.testing.assert_array_equal(d, expected)
    assert (d > 0).all() and (d > FRAME_PERIOD_NS).sum() == 1

    from scipy.spatial.transform import Rotation

    for i, (t, odom, _) in enumerate(got["/odom"]):
        assert t == stamps[i]
        assert odom.header.frame_id == "odom" and odom.child_frame_id == "radar"
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        M = np.eye(4)
        M[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
        M[:3, 3] = [p.x, p.y, p.z]
        np.testing.assert_allclose(M, ds.pose(i), atol=1e-9)

    t_tf, tf, _ = got["/tf_static"][0]
    assert t_tf == stamps[0]
    (tr,) = tf.transforms
    assert tr.header.frame_id == "radar" and tr.child_frame_id == "lidar"
    v = tr.transform.translation
    np.testing.assert_allclose([v.x, v.y, v.z], ds.T_radar_lidar(0)[:3, 3], atol=1e-12)


def test_rclpy_deserializes(sim_root: Path, tmp_path: Path) -> None:
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import PointCloud2

    out = tmp_path / "bag"
    convert_vod_to_bag(VoDDataset(sim_root), out, storage="mcap", frames=range(1, 2))
    (_, msg, msgtype) = _read(out)["/radar/points"][0]
    ts = get_typestore(Stores.ROS2_JAZZY)
    ros_msg = deserialize_message(bytes(ts.serialize_cdr(msg, msgtype)), PointCloud2)
    assert ros_msg.width == VoDDataset(sim_root).radar(1).shape[0] > 0
    assert [f.name for f in ros_msg.fields][-1] == "time"
    assert bytes(ros_msg.data) == np.asarray(msg.data).tobytes()


def test_truncated_radar_file(sim_root: Path, tmp_path: Path) -> None:
    import shutil

    root = tmp_path / "vod"
    shutil.copytree(sim_root, root)
    bad = root / "radar" / "training" / "velodyne" / f"{VoDDataset(root).frame_ids[3]}.bin"
    bad.write_bytes(bad.read_bytes()[:-3])
    out = tmp_path / "bag"
    with pytest.raises(DatasetError, match=bad.name):
        convert_vod_to_bag(VoDDataset(root), out)
    assert not out.exists() and not list(tmp_path.glob(".bag*"))
    assert main(["vod2bag", str(root), str(out), "--quiet"]) == 2
    assert not out.exists()

    summary = convert_vod_to_bag(VoDDataset(root), out, storage="sqlite3", skip_bad=True)
    assert summary.frames == 5 and len(summary.skipped) == 1 and bad.name in summary.skipped[0]
    got = _read(out)
    assert len(got["/radar/points"]) == 5 and len(got["/odom"]) == 5


def test_frames_range_and_existing_out(sim_root: Path, tmp_path: Path) -> None:
    assert parse_frames("1:4", 6) == range(1, 4) and parse_frames(":", 6) == range(6)
    out = tmp_path / "bag"
    assert main(["vod2bag", str(sim_root), str(out), "--frames", "2:5", "--quiet"]) == 0
    assert len(_read(out)["/radar/points"]) == 3
    assert main(["vod2bag", str(sim_root), str(out), "--quiet"]) == 2  # OUT exists
    assert main(["vod2bag", str(sim_root), str(tmp_path / "b2"), "--frames", "9:", "--quiet"]) == 2


def test_real_vod_frames(real_vod_root: Path, tmp_path: Path) -> None:
    ds = VoDDataset(real_vod_root)
    out = tmp_path / "real"
    summary = convert_vod_to_bag(ds, out, storage="mcap")
    assert summary.frames == len(ds)
    got = _read(out)
    assert len(got["/radar/points"]) == len(ds) == len(got["/lidar/points"])
    names = ("x", "y", "z", "RCS", "v_r", "v_r_compensated", "time")
    for i, (_, msg, _) in enumerate(got["/radar/points"]):
        np.testing.assert_array_equal(_points(msg, names), ds.radar(i))
    stamps = [t for t, _, _ in got["/radar/points"]]
    assert (np.diff(stamps) > 0).all()
    assert len(got["/odom"]) == sum(ds.pose(i) is not None for i in range(len(ds)))


def test_several_rigs_in_one_folder_are_refused(tmp_path):
    """/tf_static holds one extrinsic: randomised simulator clips (one rig each) cannot share
    a bag, so the conversion stops with one clear error and leaves nothing."""
    from radar_diffusion_ros.errors import DatasetError
    from radar_diffusion_ros.lab.simulator import simulate

    simulate(tmp_path / "vod", frames=4, seed=4, clips=2)  # two clips, two sensor rigs
    ds = VoDDataset(tmp_path / "vod")
    assert not np.allclose(ds.T_radar_lidar(0), ds.T_radar_lidar(len(ds) - 1))
    with pytest.raises(DatasetError, match="several sensor rigs"):
        convert_vod_to_bag(ds, tmp_path / "bag")
    assert not (tmp_path / "bag").exists()
    assert convert_vod_to_bag(ds, tmp_path / "one", frames=range(0, 2)).out.is_dir()  # one rig
