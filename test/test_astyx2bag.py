"""astyx2bag: a synthetic Astyx drive as a rosbag2, read back, and replayed through the node.

The drive (test_astyx_drives.write_drive) crosses frame 400, where AstyxDrives always starts a
new run, 0.3 s after the previous frame: the case of two runs closer than the node's
max_frame_age, which the converter must move apart. It is synthetic; the real frames 400-545
stay unread.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import pytest
from test_astyx_drives import write_drive

from radar_diffusion_ros.bags.astyx2bag import (
    ASTYX_RADAR_FIELDS,
    convert_astyx_to_bag,
    place_runs,
)
from radar_diffusion_ros.bags.reader import (
    cloud_points,
    deserialize,
    iter_messages,
    open_bag,
    static_transform,
    typestore,
)
from radar_diffusion_ros.bags.vod2bag import BASE_STAMP_NS, SEQUENCE_GAP_NS
from radar_diffusion_ros.cli import main
from radar_diffusion_ros.datasets.astyx import ASTYX_DOPPLER_AMBIGUITY, ASTYX_RADAR_HEIGHT
from radar_diffusion_ros.datasets.astyx_drives import AstyxDrives
from radar_diffusion_ros.errors import DatasetError
from radar_diffusion_ros.runtime.message_fields import pose_to_matrix
from radar_diffusion_ros.topics import (
    ENHANCED_TOPIC,
    LIDAR_FIELDS,
    LIDAR_TOPIC,
    ODOM_TOPIC,
    RADAR_TOPIC,
    TF_STATIC_TOPIC,
)

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "radar_diffusion_tiny.ts"
DOMAIN = 1 + os.getpid() % 9  # apart from the other ROS tests' 10..99 (and the default 0)
# frames 396-405: runs 396-399 and 400-402 (0.3 s apart: moved), 403 alone, 404-405
STAMPS = [100.0, 100.3, 100.6, 100.9, 101.2, 101.5, 101.8, 104.0, 106.0, 106.2]
IN_BAG = [396, 397, 398, 399, 400, 401, 402, 404, 405]


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory):
    root = write_drive(tmp_path_factory.mktemp("astyx2bag") / "astyx", [8.0] * 10, STAMPS, 396)
    ds = AstyxDrives(root)
    summary = convert_astyx_to_bag(ds, root.parent / "bag")
    return root, ds, summary


def _raw(bag: Path) -> list[tuple[object, int, bytes]]:
    """(connection, receive time, CDR bytes) in the bag's read order."""
    reader = open_bag(bag)
    try:
        return [(c, t, bytes(raw)) for c, t, raw in iter_messages(reader, reader.connections, bag)]
    finally:
        reader.close()


def _messages(bag: Path) -> list[tuple[str, int, object]]:
    """(topic, receive time, message) in the bag's read order."""
    ts = typestore()
    return [(c.topic, t, deserialize(ts, raw, c, t, bag)) for c, t, raw in _raw(bag)]


def _ns(msg: object) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_runs_are_placed_at_their_stamps_and_moved_apart_only_when_too_close():
    stamps, offsets = place_runs([[10.0, 10.5], [10.7, 11.0], [5.0, 5.2], [20.0, 20.1]], 1.0)
    ns = [[(t - BASE_STAMP_NS) / 1e9 for t in run] for run in stamps]
    np.testing.assert_allclose(ns, [[10.0, 10.5], [15.5, 15.8], [20.8, 21.0], [35.8, 35.9]])
    np.testing.assert_allclose(offsets, [0.0, 4.8, 15.8, 15.8])
    with pytest.raises(DatasetError, match="do not increase"):
        place_runs([[1.0, 1.0]], 1.0)


def test_bag_holds_the_runs_at_their_stamps_with_poses_and_extrinsic(drive):
    _, ds, summary = drive
    number = {n: k for k, n in enumerate(ds.numbers)}
    assert summary.runs == [396, 400, 404] and sorted(summary.stamps) == IN_BAG
    real = {n: BASE_STAMP_NS + round(ds.stamp(number[n]) * 1e9) for n in IN_BAG}
    moved = summary.stamps[399] + SEQUENCE_GAP_NS - real[400]  # 400 begins 5 s after 399
    for n in IN_BAG:
        assert summary.stamps[n] == real[n] + (moved if n >= 400 else 0), n
    msgs = _messages(summary.out)
    counts = {t: sum(m[0] == t for m in msgs) for t in (RADAR_TOPIC, LIDAR_TOPIC, ODOM_TOPIC)}
    assert counts == dict.fromkeys(counts, len(IN_BAG))
    assert summary.messages == {**counts, TF_STATIC_TOPIC: 1}
    tf = [m for topic, _, m in msgs if topic == TF_STATIC_TOPIC]
    np.testing.assert_allclose(
        static_transform(tf, "radar", "lidar", "bag"), ds.T_radar_lidar(0), atol=1e-12
    )
    frames = [(topic, t, m) for topic, t, m in msgs if topic != TF_STATIC_TOPIC]
    assert all(t == _ns(m) for _, t, m in frames)  # receive time = header stamp
    order = [(topic, t) for topic, t, _ in frames]
    for n, stamp in summary.stamps.items():
        i = number[n]
        at = {topic: m for topic, t, m in frames if t == stamp}
        assert len(at) == 3, n
        assert order.index((ODOM_TOPIC, stamp)) < order.index((RADAR_TOPIC, stamp))  # pose first
        radar = at[RADAR_TOPIC]
        assert tuple(f.name for f in radar.fields) == ASTYX_RADAR_FIELDS
        assert radar.header.frame_id == "radar"
        np.testing.assert_array_equal(cloud_points(radar, ASTYX_RADAR_FIELDS), ds.radar(i)[:, :5])
        np.testing.assert_array_equal(cloud_points(at[LIDAR_TOPIC], LIDAR_FIELDS), ds.lidar(i))
        odom = at[ODOM_TOPIC]
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "radar")
        np.testing.assert_allclose(pose_to_matrix(odom.pose.pose), ds.pose(i), atol=1e-9)


def test_the_node_buffer_on_the_bag_holds_the_drives_histories(drive):
    """The node's input side (BagDataset replays it) takes each frame with the history
    AstyxDrives gives it, and its Doppler fit matches the reader's."""
    from radar_diffusion_ros.bags.dataset import BagDataset
    from radar_diffusion_ros.runtime.ingest import NodeConfig

    _, ds, summary = drive
    number = {n: k for k, n in enumerate(ds.numbers)}
    of_stamp = {s: n for n, s in summary.stamps.items()}
    options = NodeConfig(doppler_ambiguity=ASTYX_DOPPLER_AMBIGUITY)
    with BagDataset(summary.out, options=options) as bag:
        sec_nsec = [fid.split(".") for fid in bag.frame_ids]
        numbers = [of_stamp[int(a) * 1_000_000_000 + int(b)] for a, b in sec_nsec]
        assert numbers == IN_BAG
        for k, n in enumerate(numbers):
            assert bag[k].pose is not None
            hist = [ds.numbers[j] for j in ds.history(number[n], 5)]
            assert [numbers[j] for j in bag.history(k, 5)] == hist, n
            np.testing.assert_array_equal(bag.radar(k)[:, 5], ds.radar(number[n])[:, 5])


def test_cli_one_run_sqlite3_and_bad_input(drive, tmp_path, capsys):
    root, _, _ = drive
    out = tmp_path / "one"
    assert main(["astyx2bag", str(root), str(out), "--run", "404", "--storage", "sqlite3",
                 "--quiet"]) == 0  # fmt: skip
    assert "wrote 2 frames in 1 run(s) (first frames 404)" in capsys.readouterr().out
    assert sum(topic == RADAR_TOPIC for topic, _, _ in _messages(out)) == 2
    bad = {
        ("--run", "397"): "no run of 2+ frames starts at frame 397",
        ("--frames", "403:404"): "hold no run of 2 or more frames",
    }
    for args, why in bad.items():
        assert main(["astyx2bag", str(root), str(tmp_path / "x"), *args, "--quiet"]) == 2
        assert why in capsys.readouterr().err
        assert not (tmp_path / "x").exists()
    assert main(["astyx2bag", str(root), str(out), "--quiet"]) == 2
    assert "already exists" in capsys.readouterr().err


def test_merge_recording_adds_the_recorded_clouds_at_their_stamps(drive, tmp_path):
    from radar_diffusion_ros.bags.messages import cloud_message, header_message
    from radar_diffusion_ros.bags.recording import merge_recording
    from radar_diffusion_ros.bags.writing import AtomicBag
    from radar_diffusion_ros.topics import CLOUD_TYPE, ENHANCED_FIELDS

    _, _, summary = drive
    ts, wall = typestore(), 1_700_000_000 * 10**9  # a recording's receive times: wall clock
    with AtomicBag(tmp_path / "rec") as writer:
        conn = writer.add_connection(ENHANCED_TOPIC, CLOUD_TYPE, typestore=ts)
        for k, stamp in enumerate(summary.stamps.values()):
            pts = np.full((k + 1, len(ENHANCED_FIELDS)), float(k), np.float32)
            msg = cloud_message(ts, header_message(ts, stamp, "radar"), pts, ENHANCED_FIELDS)
            writer.write(conn, wall + k, ts.serialize_cdr(msg, CLOUD_TYPE))
    merged = merge_recording(summary.out, tmp_path / "rec", tmp_path / "merged")
    fed = [(c.topic, t, raw) for c, t, raw in _raw(summary.out)]
    kept = [(c.topic, t, raw) for c, t, raw in _raw(merged) if c.topic != ENHANCED_TOPIC]
    assert kept == fed  # the fed bag's messages, byte for byte and at their times
    after = _messages(merged)
    clouds = [(t, _ns(m), len(cloud_points(m, ENHANCED_FIELDS)))
              for topic, t, m in after if topic == ENHANCED_TOPIC]  # fmt: skip
    assert clouds == [(s, s, k + 1) for k, s in enumerate(summary.stamps.values())]
    with pytest.raises(DatasetError, match="already has"):
        merge_recording(merged, tmp_path / "rec", tmp_path / "again")
    with pytest.raises(DatasetError, match="no topic"):
        merge_recording(summary.out, summary.out, tmp_path / "again")
    assert not (tmp_path / "again").exists()


def _model_rows(path: Path) -> dict[str, dict[str, str]]:
    """Frame -> the row of the one method that is not the raw radar."""
    with path.open() as f:
        rows = [r for r in csv.DictReader(f) if r["method"] != "radar"]
    assert len({r["method"] for r in rows}) == 1, rows
    return {r["frame"]: r for r in rows}


@pytest.mark.ros
def test_node_answers_every_frame_and_scores_as_the_drives(drive, tmp_path):
    """The node, live on the bag (loopback, own domain), and `evaluate --dataset --drives`:
    the same frames, histories and CD/UCD (the node fits the Doppler with the 6455's
    ambiguity, as the reader does)."""
    pytest.importorskip("rclpy")
    if not MODEL.is_file():
        pytest.skip(f"{MODEL} not present")
    from radar_diffusion_ros.bags.reader import last_diagnostics
    from radar_diffusion_ros.bags.recording import merge_recording
    from radar_diffusion_ros.ros.live import enhance_live

    root, _, summary = drive
    params = {
        "model_path": str(MODEL),
        "seed": 0,
        "torch_threads": 1,
        "warmup_runs": 1,
        "doppler_ambiguity": ASTYX_DOPPLER_AMBIGUITY,
        "radar_height": ASTYX_RADAR_HEIGHT,
    }
    rec = tmp_path / "live"
    log = tmp_path / "node.log"
    live = enhance_live(summary.out, rec, params, DOMAIN, log, rate=4.0, pace=True)
    assert live.node_exit == 0, log.read_text()
    assert live.played[RADAR_TOPIC] == live.recorded[ENHANCED_TOPIC] == len(IN_BAG), live
    diag = last_diagnostics(rec)
    assert diag["frames_in"] == str(len(IN_BAG)) and diag["frames_dropped"] == "0", diag
    assert diag["frames_without_odometry"] == "0", diag
    scored = merge_recording(summary.out, rec, tmp_path / "scored")

    common = ["--model", str(MODEL), "--no-classical", "--figures", "0", "--out"]
    assert main(["evaluate", "--bag", str(scored), "--no-model", "--radar-height",
                 str(ASTYX_RADAR_HEIGHT), *common, str(tmp_path / "on_bag")]) == 0  # fmt: skip
    assert main(["evaluate", "--dataset", str(root), "--drives", *common,
                 str(tmp_path / "offline")]) == 0  # fmt: skip
    node = _model_rows(tmp_path / "on_bag" / "per_frame.csv")  # enhanced (/radar/enhanced...)
    offline = _model_rows(tmp_path / "offline" / "per_frame.csv")  # model 1 steps
    name = {f"{s // 10**9}.{s % 10**9:09d}": f"{n:06d}" for n, s in summary.stamps.items()}
    assert sorted(name[f] for f in node) == sorted(f"{n:06d}" for n in IN_BAG)
    for fid, row in node.items():
        theirs = offline[name[fid]]
        assert row["fill"] == theirs["fill"] and row["points"] == theirs["points"], fid
        for key in ("cd_2d", "ucd_2d", "cd_3d", "ucd_3d"):
            assert abs(float(row[key]) - float(theirs[key])) <= 1e-6, (fid, key)
