"""evaluate --bag: the folder evaluation's numbers, from a bag made by vod2bag + enhance-bag."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros.bags.dataset import BagDataset
from radar_diffusion_ros.bags.enhance_bag import ENHANCED_TOPIC, enhance_bag
from radar_diffusion_ros.bags.vod2bag import convert_vod_to_bag
from radar_diffusion_ros.cli import main
from radar_diffusion_ros.datasets.vod import VoDDataset
from radar_diffusion_ros.lab.evaluation import CLASSICAL
from radar_diffusion_ros.runtime.enhancer import Enhancer

METRICS = [f"{m}_{d}d" for d in (2, 3) for m in ("cd", "mhd", "ucd", "umhd")]
ENHANCED = f"enhanced ({ENHANCED_TOPIC})"


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from radar_diffusion_ros.lab.simulator import SimConfig, simulate

    root = tmp_path_factory.mktemp("evaluate_bag")
    simulate(
        root / "vod", frames=10, seed=5, clips=2, config=SimConfig(sensors=None)
    )  # one rig, two clips
    convert_vod_to_bag(VoDDataset(root / "vod"), root / "bag", storage="sqlite3")
    enhance_bag(Enhancer.from_file(None, seed=0), root / "bag", root / "enhanced", warmup_runs=0)
    return {"root": root, "vod": root / "vod", "bag": root / "bag", "enhanced": root / "enhanced"}


def _rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "per_frame.csv", newline="") as f:
        return list(csv.DictReader(f))


def _metrics(rows: list[dict[str, str]], method: str) -> np.ndarray:
    return np.array([[float(r[m]) for m in METRICS] for r in rows if r["method"] == method])


def test_bag_dataset_has_the_folder_history(data: dict[str, Path]) -> None:
    vod = VoDDataset(data["vod"])
    with BagDataset(data["enhanced"], enhanced_topic=ENHANCED_TOPIC) as ds:
        assert len(ds) == len(vod) == 10 and ds.has_enhanced
        assert [ds.history(i, 5) for i in range(10)] == [vod.history(i, 5) for i in range(10)]
        assert [ds.sequence(i) for i in range(10)] == vod.sequences.tolist()
        for i in (0, 7):
            frame = ds[i]
            # the node's input layout: x, y, z, RCS, v_r, v_r_compensated from the bag's fields
            # (the converted bag has VoD's compensated Doppler, so the raw column stays NaN)
            want = vod.radar(i)
            assert frame.radar.shape == (len(want), 6)
            np.testing.assert_array_equal(frame.radar[:, :4], want[:, :4])
            np.testing.assert_array_equal(frame.radar[:, 5], want[:, 5])
            assert np.isnan(frame.radar[:, 4]).all()
            np.testing.assert_array_equal(frame.lidar, vod.lidar(i))
            np.testing.assert_allclose(frame.pose, vod.pose(i), atol=1e-9)
            np.testing.assert_allclose(frame.T_radar_lidar, vod.T_radar_lidar(i), atol=1e-9)
            enhanced = ds.enhanced(i)
            assert enhanced.shape[1] == 5  # x, y, z, value, confidence
            assert enhanced[:, 4].min() >= 0 and enhanced[:, 4].max() <= 1


def test_evaluate_bag_matches_folder_evaluation(data: dict[str, Path], capsys) -> None:
    root = data["root"]
    # the simulator's fixed rig: radar 0.5 m above the ground (its calib says so; a bag does not)
    assert main(["evaluate", "--bag", str(data["enhanced"]), "--radar-height", "0.5",
                 "--out", str(root / "ev_bag")]) == 0  # fmt: skip
    assert main(["evaluate", "--dataset", str(data["vod"]), "--no-model", "--out",
                 str(root / "ev_dir")]) == 0  # fmt: skip
    for name in ("per_frame.csv", "summary.md", "cdf_2d.png", "topdown.png"):
        assert (root / "ev_bag" / name).stat().st_size > 100
    assert not list((root / "ev_bag").glob(".*"))
    summary = (root / "ev_bag" / "summary.md").read_text()
    assert "| radar |" in summary and f"| {ENHANCED} |" in summary
    assert f"| {ENHANCED} | radar | 10 | " in summary  # frame by frame, on the bag's 10 frames
    bag_rows, dir_rows = _rows(root / "ev_bag"), _rows(root / "ev_dir")
    rows_per_frame = 1 + len(CLASSICAL)  # raw radar and the classical rows
    assert len(bag_rows) == (rows_per_frame + 1) * 10 and len(dir_rows) == rows_per_frame * 10
    # Same reference and same 5-frame history: the raw-radar numbers agree (the bag's poses
    # and extrinsic went through quaternions, hence a tolerance, not equality), and so do
    # the classical rows made from them.
    bag_radar = [r for r in bag_rows if r["method"] == "radar"]
    dir_radar = [r for r in dir_rows if r["method"] == "radar"]
    assert [r["points"] for r in bag_radar] == [r["points"] for r in dir_radar]
    assert [r["ref_points"] for r in bag_radar] == [r["ref_points"] for r in dir_radar]
    for method in ("radar", *CLASSICAL):
        np.testing.assert_allclose(_metrics(bag_rows, method), _metrics(dir_rows, method),
                                   rtol=1e-5, atol=1e-5)  # fmt: skip
    enhanced = _metrics(bag_rows, ENHANCED)
    assert enhanced.shape == (10, 8) and np.isfinite(enhanced).all()


def test_model_here_equals_the_enhanced_topic(data: dict[str, Path]) -> None:
    """The model run by evaluate on the bag's histories reproduces enhance-bag's clouds."""
    out = data["root"] / "ev_model"
    assert main(["evaluate", "--bag", str(data["enhanced"]), "--steps", "1", "--seed", "0",
                 "--every", "3", "--out", str(out)]) == 0  # fmt: skip
    rows = _rows(out)
    model = [r for r in rows if r["method"] == "model 1 steps"]
    topic = [r for r in rows if r["method"] == ENHANCED]
    assert len(model) == len(topic) == 4
    for a, b in zip(model, topic, strict=True):
        assert a["frame"] == b["frame"] and a["points"] == b["points"]
        assert [a[m] for m in METRICS] == [b[m] for m in METRICS]
    # the default model has an occupancy head: its confidence is checked against the LiDAR
    with open(out / "reliability_model_1_steps.csv", newline="") as f:
        bins = list(csv.DictReader(f))
    assert bins and sum(int(b["count"]) for b in bins) == sum(int(r["points"]) for r in model)
    assert all(0 <= float(b["hit_rate"]) <= 1 for b in bins)
    fitted = json.loads((out / "confidence_calibration_model_1_steps.json").read_text())
    assert fitted["frames"] == 4 and fitted["radius_m"] == 0.25
    table = fitted["confidence_calibration"]
    assert table and (np.diff(np.array(table)[:, 1]) >= 0).all()
    assert (out / "reliability.png").stat().st_size > 1000


def test_an_older_bag_without_confidence_still_evaluates(data: dict[str, Path]) -> None:
    """Enhanced clouds with only x, y, z, value (bags from before the confidence field)
    read with confidence NaN and score as before."""
    from rosbags.rosbag2 import Reader, Writer

    from radar_diffusion_ros.bags.messages import cloud_message
    from radar_diffusion_ros.bags.reader import cloud_points, typestore

    old = data["root"] / "old_layout"
    ts = typestore()
    with Reader(data["enhanced"]) as reader, Writer(old, version=9) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=ts)
                 for c in reader.connections}  # fmt: skip
        for conn, t, raw in reader.messages():
            if conn.topic == ENHANCED_TOPIC:
                msg = ts.deserialize_cdr(raw, conn.msgtype)
                pts = cloud_points(msg, ("x", "y", "z", "value"))
                four = cloud_message(ts, msg.header, pts, ("x", "y", "z", "value"))
                raw = ts.serialize_cdr(four, conn.msgtype)
            writer.write(conns[conn.id], t, raw)
    with BagDataset(old, enhanced_topic=ENHANCED_TOPIC) as ds:
        pts = ds.enhanced(7)
        assert pts.shape[1] == 5 and len(pts) and np.isnan(pts[:, 4]).all()
    out = data["root"] / "ev_old"
    assert main(["evaluate", "--bag", str(old), "--radar-height", "0.5", "--out", str(out)]) == 0
    new = data["root"] / "ev_new"
    assert main(["evaluate", "--bag", str(data["enhanced"]), "--radar-height", "0.5",
                 "--out", str(new)]) == 0  # fmt: skip
    np.testing.assert_array_equal(_metrics(_rows(out), ENHANCED), _metrics(_rows(new), ENHANCED))
    assert not list(out.glob("reliability*"))  # no model ran here


def test_bag_without_enhanced_topic_and_errors(data: dict[str, Path], tmp_path: Path, capsys):
    raw = str(data["bag"])
    assert main(["evaluate", "--bag", raw, "--out", str(tmp_path / "ev")]) == 0
    assert {r["method"] for r in _rows(tmp_path / "ev")} == {"radar", *CLASSICAL}
    capsys.readouterr()

    def fails(*args: str) -> str:
        assert main(["evaluate", *args, "--out", str(tmp_path / "bad")]) == 2
        assert not (tmp_path / "bad").exists()
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1, err
        return err

    assert ENHANCED_TOPIC in fails("--bag", raw, "--enhanced-topic", ENHANCED_TOPIC)
    assert "topic /velodyne not in the bag" in fails("--bag", raw, "--lidar-topic", "/velodyne")
    assert "not a readable rosbag2" in fails("--bag", str(data["vod"]))
    assert "--enhanced" in fails("--bag", raw, "--enhanced", str(tmp_path))
