"""Radar attributes as inputs: Doppler ego-motion, attribute images, the rcs/doppler channels
in training and inference, and the node's input side reading them by field name."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.attributes import (
    ATTRIBUTE_CHANNELS,
    MOVING_SPEED,
    POINT_CHANNELS,
    attribute_images,
    compensate_doppler,
    ego_velocity_from_doppler,
    radar_attributes,
)
from radar_diffusion_ros.core.generate import with_extra_channels
from radar_diffusion_ros.errors import InputError

SMALL = {"x_range": [0, 7.5], "y_range": [-3.75, 3.75]}  # 64 x 64 pixels


def static_scan(n: int, v_ego: np.ndarray, movers: float, seed: int = 0):
    """``n`` points ahead of a radar moving at ``v_ego``; a share ``movers`` moves."""
    rng = np.random.default_rng(seed)
    az = rng.uniform(-1.0, 1.0, n)
    r = rng.uniform(2.0, 60.0, n)
    xyz = np.c_[r * np.cos(az), r * np.sin(az), rng.normal(0, 0.5, n)].astype(np.float32)
    u = xyz / np.linalg.norm(xyz, axis=1, keepdims=True)
    v_obj = np.zeros((n, 3))
    moving = rng.random(n) < movers
    v_obj[moving, 0] = rng.uniform(3.0, 12.0, moving.sum())
    v_r = np.sum((v_obj - v_ego) * u, axis=1) + rng.normal(0, 0.05, n)
    return xyz, v_r.astype(np.float32), moving


@pytest.mark.parametrize("ambiguity", [0.0, 10.39])
def test_ego_velocity_is_recovered_from_the_static_majority(ambiguity):
    v_ego = np.array([12.0, -1.0, 0.0])
    xyz, v_r, moving = static_scan(400, v_ego, movers=0.25)
    if ambiguity:  # a radar whose Doppler wraps (Astyx): the fit works modulo the interval
        v_r = (v_r + ambiguity / 2) % ambiguity - ambiguity / 2
        assert np.abs(v_r).max() <= ambiguity / 2 < 12.0
    est = ego_velocity_from_doppler(xyz, v_r, ambiguity)
    assert est is not None
    np.testing.assert_allclose(est[:2], v_ego[:2], atol=0.15)
    comp = compensate_doppler(xyz, v_r, est, ambiguity)
    assert np.median(np.abs(comp[~moving])) < 0.1  # static points: no speed over the ground
    assert np.median(np.abs(comp[moving])) > 1.0


def test_no_ego_velocity_without_a_static_majority():
    rng = np.random.default_rng(1)
    xyz = rng.uniform(1, 30, (200, 3)).astype(np.float32)
    assert ego_velocity_from_doppler(xyz, rng.uniform(-20, 20, 200)) is None
    assert ego_velocity_from_doppler(xyz[:3], np.zeros(3)) is None  # too few points


def test_radar_attributes_read_the_vod_layout_and_compensate_raw_doppler():
    xyz, v_r, _ = static_scan(200, np.array([8.0, 0.0, 0.0]), movers=0.1)
    assert np.isnan(radar_attributes(xyz)).all()  # x, y, z only: unknown
    vod = np.c_[xyz, np.arange(200.0), v_r, np.full(200, 0.5), np.zeros(200)]
    attrs = radar_attributes(vod)
    np.testing.assert_array_equal(attrs[:, 0], np.arange(200.0))  # RCS as given
    np.testing.assert_allclose(attrs[:, 1], 0.5)  # the given compensated Doppler wins
    vod[:, 5] = np.nan  # only the raw radial velocity: compensated with the fitted ego motion
    assert np.median(np.abs(radar_attributes(vod)[:, 1])) < 0.1


def test_attribute_images_rank_rcs_keep_each_pixels_largest_and_leave_unknown_zero():
    cfg = Config.from_dict({"bev": SMALL}).bev
    # three points in one pixel, one in another, one with unknown attributes in a third
    pts = np.array(
        [
            [3.01, 0.01, 0.0, -10.0, 0.0],
            [3.02, 0.02, 0.0, 5.0, 0.5],
            [3.03, 0.03, 0.0, -20.0, 3.0],
            [5.01, 1.01, 0.0, 30.0, -1.0],
            [6.01, -1.01, 0.0, np.nan, np.nan],
        ],
        np.float32,
    )
    img = attribute_images(pts, cfg, ATTRIBUTE_CHANNELS)
    assert img.shape == (2, 64, 64) and img.min() >= 0 and img.max() <= 1
    occupied = np.argwhere(img.sum(0) > 0)
    assert len(occupied) == 2  # the unknown point's pixel stays 0 in both images
    from radar_diffusion_ros.core.bev import pixel_indices

    r, c, _ = pixel_indices(pts, cfg)
    # RCS ranks among the 4 known: -20 -> 1/4, -10 -> 2/4, 5 -> 3/4, 30 -> 4/4
    assert img[0, r[0], c[0]] == pytest.approx(0.1 + 0.9 * 3 / 4)  # the pixel's largest
    assert img[0, r[3], c[3]] == pytest.approx(1.0)
    # Doppler: |v| / MOVING_SPEED clipped; 3 m/s saturates, 1 m/s is half of 2 m/s
    assert img[1, r[0], c[0]] == pytest.approx(1.0)
    assert img[1, r[3], c[3]] == pytest.approx(0.1 + 0.9 * 1.0 / MOVING_SPEED)
    assert img[:, r[4], c[4]].tolist() == [0.0, 0.0]
    with pytest.raises(InputError, match=r"\(N, 5\)"):
        attribute_images(pts[:, :3], cfg, ATTRIBUTE_CHANNELS)
    with pytest.raises(InputError, match=r"\(N, 6\)"):  # hits and recency need the ages
        attribute_images(pts, cfg)


def test_buffer_images_count_the_frames_that_hit_a_neighbourhood_and_the_newest_age():
    from radar_diffusion_ros.core.bev import pixel_indices

    cfg = Config.from_dict({"bev": SMALL}).bev
    # pixel A hit by frames of ages 0, 1 and 3 (twice by age 1), pixel B only by age 4
    xy = [(3.01, 0.01, 0), (3.02, 0.02, 1), (3.03, 0.01, 1), (3.01, 0.03, 3), (5.01, 1.01, 4)]
    pts = np.array([[x, y, 0.0, np.nan, np.nan, a] for x, y, a in xy], np.float32)
    img = attribute_images(pts, cfg)
    assert img.shape == (len(POINT_CHANNELS), 64, 64)
    hits, recency = img[POINT_CHANNELS.index("hits")], img[POINT_CHANNELS.index("recency")]
    r, c, _ = pixel_indices(pts, cfg)
    assert hits[r[0], c[0]] == pytest.approx(3 / 5)  # three distinct frames, not four points
    assert hits[r[0] + 1, c[0] - 1] == pytest.approx(3 / 5)  # its 3 x 3 neighbourhood too
    assert hits[r[0] + 2, c[0]] == 0.0
    assert hits[r[4], c[4]] == pytest.approx(1 / 5)
    assert recency[r[0], c[0]] == pytest.approx(1.0)  # its newest point is of the newest frame
    assert recency[r[4], c[4]] == pytest.approx(1 - 4 / 5)
    assert recency[r[0] + 1, c[0]] == 0.0  # blank pixels have no recency
    assert (img[:2] == 0).all()  # RCS and Doppler unknown
    repeats, stale = img[POINT_CHANNELS.index("repeats")], img[POINT_CHANNELS.index("staleness")]
    assert repeats[r[0], c[0]] == pytest.approx(2 / 4)  # two frames beyond the first
    assert repeats[r[4], c[4]] == 0.0 and stale[r[0], c[0]] == 0.0
    assert stale[r[4], c[4]] == pytest.approx(4 / 4)
    # a snapshot: both are 0 everywhere, where hits and recency are not
    snap = attribute_images(pts[:1], cfg)
    assert not snap[POINT_CHANNELS.index("repeats")].any()
    assert not snap[POINT_CHANNELS.index("staleness")].any()
    assert snap[POINT_CHANNELS.index("hits")].any() and snap[POINT_CHANNELS.index("recency")].any()


def test_radar_input_points_carry_each_points_age_in_frames():
    from radar_diffusion_ros.runtime.pipeline import radar_input_points

    cfg = Config.from_dict({"bev": SMALL}).bev
    clouds = [np.array([[3.0 + k, 0.0, 0.0]], np.float32) for k in range(7)]
    poses = [np.eye(4)] * 7
    pts = radar_input_points(clouds, poses, cfg, attributes=False)
    # the last bev.num_frames (5) clouds, oldest first: ages 4..0
    assert pts.shape == (5, 6) and pts[:, 5].tolist() == [4, 3, 2, 1, 0]
    np.testing.assert_array_equal(pts[:, 0], [5, 6, 7, 8, 9])


def test_attribute_channels_take_the_images_or_zeros_when_unknown():
    names = ["range", "rcs", "history", "doppler"]
    cfg = Config.from_dict({"bev": SMALL, "model": {"input_channels": names}})
    mu = torch.rand(2, 1, 64, 64)
    attrs = torch.rand(2, len(POINT_CHANNELS), 64, 64)
    cond = with_extra_channels(mu, cfg, attributes=attrs)
    assert cond.shape == (2, 5, 64, 64)
    torch.testing.assert_close(cond[:, 2], attrs[:, 0])  # rcs
    torch.testing.assert_close(cond[:, 4], attrs[:, 1])  # doppler
    torch.testing.assert_close(cond[:, 3], torch.ones(2, 64, 64))  # a full buffer
    blank = with_extra_channels(mu, cfg)
    assert blank[:, 2].abs().sum() == 0 and blank[:, 4].abs().sum() == 0
    torch.testing.assert_close(blank[:, [0, 1, 3]], cond[:, [0, 1, 3]])


def test_ingest_reads_attributes_by_field_name_and_compensates_raw_doppler():
    pytest.importorskip("sensor_msgs")
    from builtin_interfaces.msg import Time

    from radar_diffusion_ros.errors import ConfigError
    from radar_diffusion_ros.ros.pointcloud2 import make_cloud
    from radar_diffusion_ros.runtime.ingest import Ingest, NodeConfig

    xyz, v_r, moving = static_scan(300, np.array([10.0, 0.0, 0.0]), movers=0.2)
    power = np.linspace(0, 1, 300, dtype=np.float32)
    ing = Ingest(NodeConfig())
    # a driver naming them "power" and "velocity" (raw radial velocity)
    msg = make_cloud(
        np.c_[xyz, power, v_r], "radar", Time(sec=1), ("x", "y", "z", "power", "velocity")
    )
    assert ing.radar(msg, 0.0).accepted
    pts = ing.buffer.frames[-1].points
    assert pts.shape == (300, 6) and (ing.rcs_field, ing.doppler_field) == ("power", "velocity")
    np.testing.assert_array_equal(pts[:, 3], power)
    np.testing.assert_array_equal(pts[:, 4], v_r)
    assert np.median(np.abs(pts[~moving, 5])) < 0.1 and np.median(np.abs(pts[moving, 5])) > 1
    # an already compensated field goes to v_r_compensated as it is
    comp = np.zeros(300, np.float32)
    names = ("x", "y", "z", "RCS", "v_r_compensated")
    assert ing.radar(make_cloud(np.c_[xyz, power, comp], "radar", Time(sec=2), names), 0.1).accepted
    assert np.isnan(ing.buffer.frames[-1].points[:, 4]).all()
    np.testing.assert_array_equal(ing.buffer.frames[-1].points[:, 5], comp)
    # a cloud without either: still accepted, attributes unknown, the missing fields said
    assert ing.radar(make_cloud(xyz, "radar", Time(sec=3), ("x", "y", "z")), 0.2).accepted
    assert np.isnan(ing.buffer.frames[-1].points[:, 3:]).all()
    assert (ing.rcs_field, ing.doppler_field) == ("", "")
    # a NaN attribute is unknown, not a bad point; a NaN coordinate is
    bad = np.c_[xyz[:3], [np.nan, np.inf, 2], [0, np.nan, 0]].astype(np.float32)
    bad[2, 0] = np.nan
    assert ing.radar(make_cloud(bad, "radar", Time(sec=4), names), 0.3).accepted
    kept = ing.buffer.frames[-1].points
    assert len(kept) == 2 and ing.nonfinite_points == 1
    assert np.isnan(kept[:, 3]).all() and kept[0, 5] == 0 and np.isnan(kept[1, 5])  # Inf: unknown
    # the field lists are configurable (only the first present is read) and checked
    only = Ingest(NodeConfig(rcs_fields=("snr",), doppler_fields=()))
    assert only.radar(msg, 0.0).accepted and (only.rcs_field, only.doppler_field) == ("", "")
    with pytest.raises(ConfigError, match="doppler_ambiguity"):
        NodeConfig(doppler_ambiguity=-1.0)
    with pytest.raises(ConfigError, match="rcs_fields"):
        NodeConfig(rcs_fields=("",))


def attribute_pairs(n: int):
    """Synthetic pairs whose radar pixels carry RCS/Doppler images (ghost-like pixels weak)."""
    from _synthetic import synthetic_pairs

    from radar_diffusion_ros.lab.training.pairs import BEVPairs

    p = synthetic_pairs(n)
    rng = np.random.default_rng(2)
    attrs = np.where(
        p.mu[:, None] > 0, rng.integers(26, 256, (n, len(POINT_CHANNELS), 64, 64)), 0
    ).astype(np.uint8)
    return BEVPairs(p.mu, p.x0, p.frame_ids, None, None, attrs)


def test_batches_crop_and_mirror_the_attribute_images_with_the_pair_and_drop_them():
    from _synthetic import small_config

    from radar_diffusion_ros.core.bev import extra_channels
    from radar_diffusion_ros.errors import DatasetError
    from radar_diffusion_ros.lab.training.pairs import BEVPairs
    from radar_diffusion_ros.lab.training.train import PairBatcher

    pairs = attribute_pairs(6)
    with pytest.raises(DatasetError, match="attributes"):
        BEVPairs(pairs.mu, pairs.x0, pairs.frame_ids, None, None, pairs.attrs[:, :1])
    assert BEVPairs.concat([pairs, pairs]).attrs.shape == (12, len(POINT_CHANNELS), 64, 64)
    extra = extra_channels(("doppler", "rcs"), small_config("unused").bev)
    args = (pairs, 32, 32, True)
    batcher = PairBatcher(*args, seed=0, extra=extra, attribute_channels={0: 1, 1: 0})
    cond, _ = batcher()
    assert cond.shape == (32, 3, 32, 32)
    occupied = cond[:, 0] > 0
    # every attribute pixel is a radar pixel of the same crop and mirror, in its own slot
    assert ((cond[:, 1] > 0) <= occupied).all() and ((cond[:, 2] > 0) <= occupied).all()
    assert ((cond[:, 1] > 0) == occupied).all() and ((cond[:, 2] > 0) == occupied).all()
    dropped = PairBatcher(
        *args, seed=0, extra=extra, attribute_channels={0: 1, 1: 0}, attribute_dropout=0.5
    )
    cond, _ = dropped()
    has = [(cond[k, ch] > 0).any().item() for k in range(32) for ch in (1, 2)]
    assert 0 < sum(has) < len(has)  # some blanked, some kept
    # the buffer's own images are known for every cloud: never dropped
    hits = PairBatcher(
        *args, seed=0, extra=extra, attribute_channels={0: 2, 1: 0}, attribute_dropout=1.0
    )
    cond, _ = hits()
    assert ((cond[:, 1] > 0) == (cond[:, 0] > 0)).all() and not (cond[:, 2] > 0).any()


def test_an_attribute_model_trains_exports_and_reads_rcs_and_doppler(tmp_path):
    from test_mount_channel import mount_config

    from radar_diffusion_ros.lab.training.checkpoint import export_checkpoint
    from radar_diffusion_ros.lab.training.train import fit
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    channels = ("range", "rcs", "doppler")
    cfg = mount_config(str(tmp_path / "a"), channels, iterations=20, log_every=10)
    pairs = attribute_pairs(6)
    result = fit(cfg, pairs, progress=False)
    path, _ = export_checkpoint(result.last_checkpoint, tmp_path / "a.ts")
    enh = Enhancer.from_file(path)
    assert enh.config.model.input_channels == channels and enh.uses_attributes
    mu = pairs.mu[0]
    with_attrs = enh.predict(mu, attributes=pairs.attrs[0])[1]
    without = enh.predict(mu)[1]
    assert with_attrs is not None and without is not None
    assert not np.allclose(with_attrs, without)
    np.testing.assert_array_equal(
        enh.predict(mu, attributes=np.zeros_like(pairs.attrs[0]))[1], without
    )
    # enhance() makes the images from View-of-Delft-layout clouds; x, y, z clouds have none
    xyz, v_r, _ = static_scan(80, np.array([5.0, 0.0, 0.0]), movers=0.3)
    near = xyz[:, 0] < 7
    xyz, v_r = xyz[near], v_r[near]
    vod = np.c_[xyz, np.linspace(-20, 10, len(xyz)), v_r, np.full(len(xyz), np.nan)]
    res = enh.enhance([vod], [np.eye(4)])
    plain = enh.enhance([xyz], [np.eye(4)])
    np.testing.assert_array_equal(res.radar_bev, plain.radar_bev)
    assert not np.allclose(res.occupancy, plain.occupancy)


def test_a_buffer_image_model_sees_how_often_the_frames_hit_the_same_pixels(tmp_path):
    from test_mount_channel import mount_config

    from radar_diffusion_ros.lab.training.checkpoint import export_checkpoint
    from radar_diffusion_ros.lab.training.train import fit
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    channels = ("range", "history", "hits", "recency")
    cfg = mount_config(str(tmp_path / "h"), channels, iterations=20, log_every=10)
    result = fit(cfg, attribute_pairs(6), progress=False)
    enh = Enhancer.from_file(export_checkpoint(result.last_checkpoint, tmp_path / "h.ts")[0])
    assert enh.uses_point_images and not enh.uses_attributes  # no Doppler fit needed
    xyz, _, _ = static_scan(80, np.array([5.0, 0.0, 0.0]), movers=0.0)
    xyz = xyz[xyz[:, 0] < 7]
    # the same points seen by three frames, or by the newest of three alone (the others
    # far outside the window): one radar BEV, different hits
    away = xyz + np.array([50.0, 0.0, 0.0], np.float32)
    again = enh.enhance([xyz, xyz, xyz], [np.eye(4)] * 3)
    once = enh.enhance([away, away, xyz], [np.eye(4)] * 3)
    np.testing.assert_array_equal(again.radar_bev, once.radar_bev)
    assert not np.allclose(again.occupancy, once.occupancy)


def test_node_diagnostics_name_the_attributes_an_attribute_model_misses():
    pytest.importorskip("rclpy")
    from types import SimpleNamespace as NS

    from radar_diffusion_ros.ros.node import EnhancerNode

    node = NS(_enh=NS(input_channels=("range", "rcs", "doppler")))  # any network's
    missing = EnhancerNode._inputs_missing
    assert missing(node, NS(rcs_field="RCS", doppler_field="")) == "doppler"
    assert missing(node, NS(rcs_field="", doppler_field="")) == "rcs, doppler"
    assert missing(node, NS(rcs_field="power", doppler_field="v")) == ""
    plain = NS(_enh=NS(input_channels=("range",)))
    assert missing(plain, NS(rcs_field="", doppler_field="")) == ""


def test_evaluate_can_feed_xyz_only_as_a_driver_without_the_fields(tmp_path):
    from radar_diffusion_ros.cli import main
    from radar_diffusion_ros.datasets import open_dataset
    from radar_diffusion_ros.lab.evaluation import evaluate_dataset

    sim = tmp_path / "sim"
    assert main(["simulate", "--out", str(sim), "--frames", "2", "--seed", "1", "--quiet"]) == 0
    ds = open_dataset(sim)
    seen: list[int] = []

    def method(sample):
        seen.extend(c.shape[1] for c in sample.clouds)
        return sample.radar

    cfg = Config.from_dict({})
    evaluate_dataset(ds, cfg, {"m": method}, progress=False)
    assert set(seen) == {7}  # the dataset's View-of-Delft layout, RCS and Doppler included
    seen.clear()
    evaluate_dataset(ds, cfg, {"m": method}, progress=False, attributes=False)
    assert set(seen) == {3}


def test_realism_statistics_of_the_attributes():
    from radar_diffusion_ros.core.realism import aggregate_stats, frame_stats

    lidar = np.array([[5.0, 0.0, 0.0], [6.0, 0.0, 0.0]])
    radar = np.array([[5.1, 0.0, 0.0], [6.1, 0.0, 0.0], [5.0, 9.0, 0.0], [6.0, -9.0, 0.0]])
    # near points strong (ranks 3/4, 4/4), far ghosts weak (1/4, 2/4); one of four moving
    attrs = np.array([[10.0, 0.0], [20.0, 0.1], [-5.0, 2.0], [0.0, -0.2]])
    s = frame_stats(radar, lidar, 0.0, attrs)
    assert s["moving_share"] == pytest.approx(0.25)
    assert s["rcs_rank_gap"] == pytest.approx((1 / 4 + 2 / 4) / 2 - (3 / 4 + 4 / 4) / 2)
    unknown = frame_stats(radar, lidar, 0.0, np.full((4, 2), np.nan))
    assert np.isnan(unknown["moving_share"]) and np.isnan(unknown["rcs_rank_gap"])
    agg = aggregate_stats("x", [s, unknown, frame_stats(radar, lidar)])
    assert agg.values["moving_share"] == pytest.approx(0.25)  # over the frames that know it


def test_no_ego_motion_fit_for_a_model_that_does_not_read_doppler():
    pytest.importorskip("sensor_msgs")
    from builtin_interfaces.msg import Time

    from radar_diffusion_ros.ros.pointcloud2 import make_cloud
    from radar_diffusion_ros.runtime.ingest import Ingest
    from radar_diffusion_ros.runtime.pipeline import radar_input_points

    xyz, v_r, _ = static_scan(100, np.array([6.0, 0.0, 0.0]), movers=0.1)
    msg = make_cloud(np.c_[xyz, v_r], "radar", Time(sec=1), ("x", "y", "z", "v_r"))
    lazy = Ingest(compensate=False)
    assert lazy.radar(msg, 0.0).accepted and lazy.doppler_field == "v_r"
    pts = lazy.buffer.frames[-1].points
    np.testing.assert_array_equal(pts[:, 4], v_r)
    assert np.isnan(pts[:, 5]).all()
    cfg = Config.from_dict({}).bev
    assert np.isnan(radar_input_points([pts], [np.eye(4)], cfg, attributes=False)[:, 3:5]).all()
    assert np.isfinite(radar_input_points([pts], [np.eye(4)], cfg)[:, 4]).all()  # fitted here
