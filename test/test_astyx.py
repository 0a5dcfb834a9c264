"""Astyx HiRes2019 reader: a fixture in the dataset's own layout, bad files, detection."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from radar_diffusion_ros.datasets import dataset_kind, open_dataset, parse_frames, split_source
from radar_diffusion_ros.datasets.astyx import ASTYX_RADAR_HEIGHT, AstyxDataset
from radar_diffusion_ros.errors import DatasetError, InputError

REAL = Path(__file__).resolve().parents[1] / "data" / "astyx" / "dataset_astyx_hires2019"

T_LIDAR = [
    [0.9982015, 0.04843654, -0.03532153, -0.13265],
    [-0.04609754, 0.99686721, 0.06427134, 0.01578],
    [0.03832396, -0.06252752, 0.99730719, 0.11512],
    [0.0, 0.0, 0.0, 1.0],
]


def write_astyx(root: Path, frames: int = 4, with_index: bool = True) -> Path:
    """A small dataset written exactly in the Astyx HiRes2019 layout."""
    rng = np.random.default_rng(0)
    for d in ("radar_6455", "lidar_vlp16", "calibration"):
        (root / d).mkdir(parents=True, exist_ok=True)
    index = {}
    for n in range(frames):
        fid = f"{n:06d}"
        radar = np.column_stack(
            [rng.uniform(1, 40, 20), rng.uniform(-10, 10, 20), rng.uniform(-1, 1, 20),
             rng.uniform(-5, 5, 20), rng.integers(40, 60, 20)]
        )  # fmt: skip
        lines = ["", "X Y Z V_r Mag"] + [" ".join(f"{v:.6f}" for v in r) for r in radar]
        (root / "radar_6455" / f"{fid}.txt").write_text("\n".join(lines) + "\n")
        lidar = np.column_stack(
            [rng.uniform(-20, 20, 50), rng.uniform(-20, 20, 50), rng.uniform(-1.7, 1, 50),
             rng.integers(0, 100, 50), rng.integers(0, 16, 50), rng.integers(0, 10**9, 50)]
        )  # fmt: skip
        rows = ["X Y Z Reflectivity LaserID Timestamp "]
        rows += [
            f"{a:.2f} {b:.2f} {c:.2f} {int(d)} {int(e)} {int(f)}" for a, b, c, d, e, f in lidar
        ]
        (root / "lidar_vlp16" / f"{fid}.txt").write_text("\n".join(rows) + "\n")
        calib = {
            "sensors": [
                {"calib_data": {"T_to_ref_COS": np.eye(4).tolist()}, "sensor_uid": "radar_6455"},
                {"calib_data": {"T_to_ref_COS": T_LIDAR}, "sensor_uid": "lidar_vlp16"},
            ]
        }
        (root / "calibration" / f"{fid}.json").write_text(json.dumps(calib, indent=4))
        index[str(n)] = {
            "calibration": f"calibration/{fid}.json",
            "lidar_vlp16": f"lidar_vlp16/{fid}.txt",
            "radar_6455": f"radar_6455/{fid}.txt",
        }
    if with_index:
        doc = {"data": index, "dataset_type": "fixture", "sensors": {}}
        (root / "dataset.json").write_text(json.dumps(doc))
    return root


def test_reads_frames_in_the_dataset_layout(tmp_path):
    root = write_astyx(tmp_path / "astyx")
    ds = open_dataset(root)
    assert isinstance(ds, AstyxDataset) and len(ds) == 4
    f = ds[2]
    assert f.frame_id == "000002" and f.radar.shape == (20, 7) and f.lidar.shape == (50, 4)
    text = (root / "radar_6455" / "000002.txt").read_text().splitlines()
    first = [float(v) for v in text[2].split()]
    np.testing.assert_allclose(f.radar[0, :3], first[:3], atol=1e-5)
    assert f.radar[0, 3] == pytest.approx(first[4]) and f.radar[0, 4] == pytest.approx(first[3])
    assert np.isnan(f.radar[:, 5]).all()
    np.testing.assert_allclose(f.T_radar_lidar, T_LIDAR)
    np.testing.assert_array_equal(f.pose, np.eye(4))
    assert f.radar_height == ASTYX_RADAR_HEIGHT
    # snapshots: a history never mixes frames
    assert ds.history(2, 5) == [2] and ds.sequence(1) != ds.sequence(2)


def test_frames_select_by_number_and_without_index(tmp_path):
    root = write_astyx(tmp_path / "astyx", frames=5, with_index=False)
    ds = open_dataset(root, frames="1:3")
    assert ds.frame_ids == ["000001", "000002"]
    assert open_dataset(root, frames=(3, 100)).frame_ids == ["000003", "000004"]
    with pytest.raises(DatasetError, match="no Astyx frames in frames 7:9"):
        open_dataset(root, frames="7:9")
    assert open_dataset(root, radar_height=0.5)[0].radar_height == 0.5


@pytest.mark.parametrize(
    ("kind", "content", "match"),
    [
        ("radar_6455", "\nX Y Z V_r Mag\n1 2 3 4\n", "radar rows have 4 columns"),
        ("radar_6455", "\nX Y Z V_r Mag\n1 2 x 4 5\n", "malformed radar file"),
        ("lidar_vlp16", "header\n1 2 nan 4 5 6\n", "non-finite coordinates"),
        ("calibration", "{not json", "malformed calibration"),
        ("calibration", '{"sensors": []}', "malformed calibration"),
    ],
)
def test_malformed_files_name_the_file(tmp_path, kind, content, match):
    root = write_astyx(tmp_path / "astyx")
    ext = "json" if kind == "calibration" else "txt"
    bad = root / kind / f"000001.{ext}"
    bad.write_text(content)
    ds = open_dataset(root)
    with pytest.raises(DatasetError, match=match) as err:
        ds[1]
    assert str(bad) in str(err.value)
    ds[0]  # the other frames still read


def test_calibration_must_be_rigid(tmp_path):
    root = write_astyx(tmp_path / "astyx")
    path = root / "calibration" / "000000.json"
    doc = json.loads(path.read_text())
    doc["sensors"][1]["calib_data"]["T_to_ref_COS"][0][0] = 3.0
    path.write_text(json.dumps(doc))
    with pytest.raises(DatasetError, match="not a rigid transform"):
        open_dataset(root)[0]


def test_detection_and_frame_ranges(tmp_path):
    root = write_astyx(tmp_path / "astyx")
    assert dataset_kind(root) == "astyx"
    (tmp_path / "vod" / "radar").mkdir(parents=True)
    assert dataset_kind(tmp_path / "vod") == "vod"
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="neither a View-of-Delft layout"):
        dataset_kind(tmp_path / "empty")
    with pytest.raises(DatasetError, match="not found"):
        dataset_kind(tmp_path / "missing")
    with pytest.raises(InputError, match="no split files"):
        open_dataset(root, split="train")
    assert parse_frames("400:546") == (400, 546) and parse_frames(None) is None
    assert parse_frames(":10") == (0, 10)
    for bad in ("5", "a:b", "9:3"):
        with pytest.raises(InputError):
            parse_frames(bad)
    assert split_source("data/x#0:300") == ("data/x", (0, 300))
    assert split_source("data/x") == ("data/x", None)


def test_bev_pairs_and_evaluation_on_the_fixture(tmp_path):
    """Astyx goes through the same BEV pairs and evaluation as VoD, with no conversion."""
    from radar_diffusion_ros.config import Config
    from radar_diffusion_ros.lab.evaluation import classical_methods, evaluate_dataset
    from radar_diffusion_ros.lab.training.pairs import load_or_build_pairs

    root = write_astyx(tmp_path / "astyx")
    cfg = Config.from_dict(
        {"bev": {"z_reference": "ground", "z_range": [-0.3, 2.2], "gamma": -0.3},
         "ground": {"enabled": False}}
    )  # fmt: skip
    pairs = load_or_build_pairs(f"{root}#1:3", cfg, tmp_path / "cache")
    assert pairs.frame_ids == ["000001", "000002"] and pairs.mu.shape == (2, 256, 256)
    again = load_or_build_pairs(f"{root}#1:3", cfg, tmp_path / "cache")  # from the cache
    np.testing.assert_array_equal(again.x0, pairs.x0)
    rows = evaluate_dataset(open_dataset(root), cfg, classical_methods(), progress=False)
    names = {"radar", "dilation 3x3", "outlier removal + dilation", "dilation 5x5"}
    assert {r["method"] for r in rows} == names
    assert len(rows) == 16


@pytest.mark.skipif(not REAL.is_dir(), reason="Astyx HiRes2019 not in data/astyx")
def test_real_astyx_frame_and_mount_height():
    """Frame 0 of the real data; the LiDAR's near ground lies ~radar height below the radar."""
    from radar_diffusion_ros.core.geometry import transform_points

    f = open_dataset(REAL, frames="0:1")[0]
    assert 300 < len(f.radar) < 3000 and len(f.lidar) > 10000
    pts = transform_points(f.T_radar_lidar, f.lidar[:, :3])
    near = pts[(pts[:, 0] > 3) & (pts[:, 0] < 12) & (np.abs(pts[:, 1]) < 4)]
    ground = -np.percentile(near[:, 2], 5)
    assert abs(ground - ASTYX_RADAR_HEIGHT) < 0.2
