"""enhance-bag: a simulated drive through vod2bag, enhanced offline like the node would."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, Writer

from radar_diffusion_ros.bags.enhance_bag import ENHANCED_TOPIC, enhance_bag
from radar_diffusion_ros.bags.reader import RadarReplay, typestore
from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag
from radar_diffusion_ros.cli import main
from radar_diffusion_ros.core.bev import pixel_indices
from radar_diffusion_ros.datasets.vod import VoDDataset
from radar_diffusion_ros.runtime.enhancer import Enhancer
from radar_diffusion_ros.runtime.ingest import NodeConfig
from radar_diffusion_ros.topics import ENHANCED_FIELDS

INPUT_TOPICS = {"/radar/points", "/lidar/points", "/odom", "/tf_static"}


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from radar_diffusion_ros.lab.simulator import SimConfig, simulate

    root = tmp_path_factory.mktemp("enhance_bag")
    simulate(
        root / "vod", frames=10, seed=3, clips=2, config=SimConfig(sensors=None)
    )  # one rig, two clips
    convert_vod_to_bag(VoDDataset(root / "vod"), root / "bag", storage="mcap")
    return root / "bag"


@pytest.fixture(scope="module")
def cli_out(bag: Path) -> Path:
    out = bag.parent / "enhanced_cli"
    assert main(["enhance-bag", str(bag), str(out), "--seed", "0", "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def enhancer() -> Enhancer:
    return Enhancer.from_file(None, seed=0)


def _raw(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    got: dict[str, list[tuple[int, bytes]]] = {}
    with Reader(path) as reader:
        for conn, t, raw in reader.messages():
            got.setdefault(conn.topic, []).append((t, bytes(raw)))
    return got


def _fields(msg: object, names: tuple[str, ...]) -> np.ndarray:
    rec = np.frombuffer(
        np.asarray(msg.data, dtype=np.uint8).tobytes(),
        dtype=np.dtype(
            {
                "names": [f.name for f in msg.fields],
                "formats": ["<f4"] * len(msg.fields),
                "offsets": [f.offset for f in msg.fields],
                "itemsize": msg.point_step,
            }
        ),
    )
    return np.stack([rec[n] for n in names], axis=1)


def test_copies_input_and_adds_the_node_output(bag: Path, cli_out: Path, enhancer) -> None:
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from sensor_msgs.msg import PointCloud2

    from radar_diffusion_ros.ros.messages import pose_to_matrix
    from radar_diffusion_ros.ros.pointcloud2 import make_cloud

    assert cli_out.is_dir() and not list(cli_out.parent.glob(".enhanced_cli*"))
    src, dst = _raw(bag), _raw(cli_out)
    assert set(dst) == INPUT_TOPICS | {ENHANCED_TOPIC}
    for topic in INPUT_TOPICS:
        assert dst[topic] == src[topic], topic  # same receive times, same bytes

    with AnyReader([cli_out]) as reader:
        msgs: dict[str, list[tuple[int, object]]] = {}
        for conn, t, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    radar, odom, out = msgs["/radar/points"], msgs["/odom"], msgs[ENHANCED_TOPIC]
    assert len(odom) == len(radar) == len(out) == 10  # every simulated frame has a pose

    # The node's rule, written out: the last 5 frames within max_frame_age (1 s) of the
    # newest, each with the odometry of its own stamp; the sampler seeded with --seed.
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in radar]
    clouds = [_fields(m, ("x", "y", "z")) for _, m in radar]
    poses = [pose_to_matrix(m.pose.pose) for _, m in odom]
    for k, (t, msg) in enumerate(out):
        assert msg.header.stamp == radar[k][1].header.stamp and msg.header.frame_id == "radar"
        assert t == radar[k][0]
        assert [(f.name, f.offset, f.datatype) for f in msg.fields] == [
            ("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("value", 12, 7), ("confidence", 16, 7)
        ]  # fmt: skip
        assert msg.point_step == 20
        hist = [j for j in range(max(0, k - 4), k + 1) if stamps[k] - stamps[j] <= 10**9]
        res = enhancer.enhance([clouds[j] for j in hist], [poses[j] for j in hist])
        ref = res.with_confidence()
        got = _fields(msg, ENHANCED_FIELDS)
        assert got.shape == ref.shape and got.tobytes() == ref.tobytes(), k
        # the default model has an occupancy head: each point passed the occupancy cut, or
        # (inference.keep_radar) is one of the radar's own pixels, kept where the cut was not
        conf = got[:, 4]
        assert len(conf) == 0 or (conf.min() >= 0 and conf.max() <= 1), k
        rows, cols, _ = pixel_indices(got[:, :3], enhancer.bev_geometry())
        p = enhancer.occupancy_threshold_for(None, None, len(hist))
        passed = res.occupancy[rows, cols] >= p - 1e-6
        radar_px = res.radar_bev[rows, cols] > 0
        assert (passed | (radar_px & enhancer.config.inference.keep_radar)).all(), k
        # what rclpy reads from the bag is the message the node would publish
        ros = deserialize_message(dst[ENHANCED_TOPIC][k][1], PointCloud2)
        assert ros == make_cloud(ref, header=ros.header)
        assert (ros.header.stamp.sec, ros.header.frame_id) == (msg.header.stamp.sec, "radar")
    # the clip break (5 s gap) starts a fresh history: frame 5 is enhanced alone
    assert stamps[5] - stamps[4] > 10**9


def test_same_seed_same_bytes_other_seed_differs(bag: Path, cli_out: Path, enhancer) -> None:
    again = bag.parent / "again"
    summary = enhance_bag(enhancer, bag, again, storage="sqlite3")
    assert summary.enhanced == 10 and summary.without_pose == summary.superseded == 0
    assert _raw(again) == _raw(cli_out)  # another storage, the same messages

    other = Enhancer.from_file(None, seed=5)
    reseeded = _raw(Path(enhance_bag(other, bag, bag.parent / "seed5", warmup_runs=0).out))
    assert reseeded["/radar/points"] == _raw(cli_out)["/radar/points"]
    assert reseeded[ENHANCED_TOPIC] != _raw(cli_out)[ENHANCED_TOPIC]


def test_bad_inputs_exit_2_and_leave_nothing(bag: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"

    def fails(*args: str) -> str:
        assert main(["enhance-bag", *args, "--quiet"]) == 2
        assert not out.exists() and not list(tmp_path.glob(".out*"))
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, err
        return err

    assert "topic /nope not in the bag" in fails(str(bag), str(out), "--radar-topic", "/nope")
    err = fails(str(bag), str(out), "--odom-topic", "/lidar/points")  # wrong type
    assert "expected nav_msgs/msg/Odometry" in err
    (tmp_path / "text").mkdir()
    (tmp_path / "text" / "notes.txt").write_text("not a bag")
    assert "not a readable rosbag2" in fails(str(tmp_path / "text"), str(out))
    assert "no such bag" in fails(str(tmp_path / "missing"), str(out))
    assert "unknown backend 'tensorrt'" in fails(str(bag), str(out), "--backend", "tensorrt")

    # a truncated radar message in an otherwise valid bag
    corrupt = tmp_path / "corrupt"
    ts = typestore()
    with Reader(bag) as reader, Writer(corrupt, version=9) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=ts)
                 for c in reader.connections}  # fmt: skip
        for n, (conn, t, raw) in enumerate(reader.messages()):
            writer.write(conns[conn.id], t, raw[:100] if n == 4 else raw)
    err = fails(str(corrupt), str(out))
    assert "corrupt sensor_msgs/msg/PointCloud2 message on /radar/points" in err

    out.mkdir()  # an existing OUT is refused and kept
    assert main(["enhance-bag", str(bag), str(out), "--quiet"]) == 2 and out.is_dir()


def test_interrupt_leaves_nothing(bag: Path, tmp_path: Path, enhancer, monkeypatch) -> None:
    calls = []
    real = enhancer.enhance

    def interrupted(clouds, poses, radar_height=None):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(clouds, poses)

    monkeypatch.setattr(enhancer, "enhance", interrupted)
    with pytest.raises(KeyboardInterrupt):
        enhance_bag(enhancer, bag, tmp_path / "out", warmup_runs=0)
    assert list(tmp_path.iterdir()) == []


def test_replay_follows_the_node_buffer() -> None:
    """Radar before its odometry waits for it, as long as odometry can still come; once
    odometry is silent it goes alone after a short grace."""
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry

    from radar_diffusion_ros.ros.node import PARAMETERS
    from radar_diffusion_ros.ros.pointcloud2 import make_cloud

    o = NodeConfig()
    node_defaults = {k: PARAMETERS[k][0] for k in ("num_frames", "odom_tolerance",
                     "max_frame_age", "max_points", "use_odometry")}  # fmt: skip
    assert node_defaults == {k: getattr(o, k) for k in node_defaults}

    def cloud(t_ns: int, n: int = 3):
        pts = np.tile(np.array([[5.0, 0.0, 0.0]], np.float32), (n, 1))
        return make_cloud(
            pts, "radar", Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), ("x", "y", "z")
        )

    def odom(t_ns: int, x: float):
        msg = Odometry()
        msg.header.stamp = Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
        msg.pose.pose.position.x = x
        msg.pose.pose.orientation.w = 1.0
        return msg

    ms = 1_000_000
    r = RadarReplay(o)
    assert r.radar(0, cloud(0)) == []  # waits for odometry
    ((when, b),) = r.odometry(0, odom(0, 0.0))
    assert when == 0 and b.newest_has_pose and len(b.clouds) == 1
    assert r.radar(50 * ms, cloud(50 * ms)) == [] and r.advance(60 * ms) == []
    ((when, b),) = r.odometry(60 * ms, odom(100 * ms, 1.0))  # interpolated at 50 ms
    assert when == 60 * ms and b.poses[-1][0, 3] == pytest.approx(0.5) and len(b.clouds) == 2
    assert r.radar(150 * ms, cloud(150 * ms)) == []
    # The wait: the tolerance plus the odometry's learned latency (80 ms: it comes 20 ms
    # early per stamp, with 100 ms between samples), but no longer than odometry can still
    # come (two odometry gaps of 60 ms plus the tolerance after the last one, at 60 ms).
    assert r.buffer.odom_latency == pytest.approx(0.08)
    assert r.advance(279 * ms) == []
    ((when, b),) = r.advance(280 * ms)  # timed out: extrapolated 50 ms past the last odometry
    assert when == 280 * ms and b.newest_has_pose and b.poses[-1][0, 3] == pytest.approx(1.5)
    assert r.radar(400 * ms, cloud(400 * ms, n=0)) == [] and r.skipped["empty"] == 1
    assert r.radar(900 * ms, cloud(900 * ms)) == []
    # Odometry silent since 60 ms: the frame waits only a quarter radar period (100 ms).
    ((when, b),) = r.finish()  # the node sends it alone, unposed
    assert when == 925 * ms and not b.newest_has_pose


def test_radar_height_reaches_a_ground_referenced_model(bag: Path, tmp_path: Path) -> None:
    """enhance-bag hands the node's radar_height to the Enhancer: a ground-referenced model's
    points move down with a higher mount (the window is the same slice above the ground)."""
    import torch
    from _synthetic import TINY_NET

    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.core.networks import build_network
    from radar_diffusion_ros.runtime.export import export_model

    bev = {"z_reference": "ground", "z_range": [-0.3, 2.2], "gamma": -0.3, "radar_height": 0.5}
    cfg = Config.from_dict({"bev": bev, "model": TINY_NET,
                            "inference": {"steps": 1, "threshold": 1.0}})  # fmt: skip
    net = build_network(cfg.model)
    torch.manual_seed(0)
    torch.nn.init.normal_(net.backbone.head.weight, std=0.5)
    torch.nn.init.constant_(net.backbone.head.bias, 0.3)
    model = export_model(net, cfg, tmp_path / "ground.ts")
    z = {}
    for h in (0.5, 1.5):
        out = tmp_path / f"h{h}"
        assert main(["enhance-bag", str(bag), str(out), "--model", str(model), "--quiet",
                     "--radar-height", str(h)]) == 0  # fmt: skip
        ts = typestore()
        msgs = _raw(out)[ENHANCED_TOPIC]
        clouds = [ts.deserialize_cdr(m, "sensor_msgs/msg/PointCloud2") for _, m in msgs]
        z[h] = np.concatenate([_fields(c, ("z",))[:, 0] for c in clouds if c.width])
        conf = np.concatenate([_fields(c, ("confidence",))[:, 0] for c in clouds if c.width])
        assert (conf == 1.0).all()  # a model without an occupancy output: confidence 1
    assert len(z[0.5]) > 0
    # the window sits 1 m lower in the radar frame: every decoded height is 1 m lower
    assert z[1.5].max() <= z[0.5].max() - 0.9 and z[1.5].min() <= z[0.5].min() - 0.9
