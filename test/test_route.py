"""Model files of several networks (``radar-diffusion route``): one file, two networks (three
under a mount route) and one flat table, the network to run picked by the frame count and
the mount before any backend runs; files of the earlier nested layout load as the same
table."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from test_mount_channel import mount_config

from radar_diffusion_ros.cli import main
from radar_diffusion_ros.core.networks import build_network
from radar_diffusion_ros.errors import ConfigError, ModelError
from radar_diffusion_ros.runtime.enhancer import Enhancer
from radar_diffusion_ros.runtime.export import (
    export_model,
    load_model,
    route_models,
)

BASE_CHANNELS = ("range", "mount", "history")
FULL_CHANNELS = ("range", "mount", "history", "hits", "recency")


def _model(
    tmp_path: Path, name: str, channels: tuple[str, ...], seed: int, p: float, nf: int = 0
) -> Path:
    """An exported random network (weights jittered so no output layer is all zero) at the
    occupancy threshold ``p`` for every mount and frame count; ``nf`` > 0 sets its width."""
    cfg = mount_config(str(tmp_path / name), channels)
    if nf:
        cfg = cfg.replace(model=dataclasses.replace(cfg.model, nf=nf))
    cfg = cfg.replace(inference=dataclasses.replace(cfg.inference, occupancy_threshold=p))
    torch.manual_seed(seed)
    net = build_network(cfg.model)
    with torch.no_grad():
        for w in net.parameters():
            w.add_(0.05 * torch.randn_like(w))
    return export_model(net, cfg, tmp_path / f"{name}.ts", meta={"step": seed})


@pytest.fixture(scope="module")
def pair(tmp_path_factory) -> tuple[Path, Path, Path]:
    tmp = tmp_path_factory.mktemp("route")
    base = _model(tmp, "base", BASE_CHANNELS, 1, 0.04)
    full = _model(tmp, "full", FULL_CHANNELS, 2, 0.05)
    routed = route_models(base, full, tmp / "routed.ts", 5)
    return base, full, routed


def _clouds(n: int, seed: int = 0) -> tuple[list[np.ndarray], list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    low, high = (1.0, -3.0, 0.0), (7.0, 3.0, 1.0)  # x, y, z in the radar frame
    clouds = [rng.uniform(low, high, (60, 3)) for _ in range(n)]
    poses = []
    for i in range(n):
        pose = np.eye(4)
        pose[0, 3] = 0.1 * i
        poses.append(pose)
    return clouds, poses


def test_below_the_switch_the_routed_file_is_the_base_model_bit_for_bit(pair):
    base, _, routed = pair
    enh, plain = Enhancer.from_file(routed), Enhancer.from_file(base)
    assert len(enh.networks) == 2 and [r.network for r in enh.table] == [0, 1]
    assert enh.table[1].frames == (5, 5) and enh.table[0].frames == (1, 4)
    assert enh.networks[1].config.model.input_channels == FULL_CHANNELS
    assert enh.input_channels == FULL_CHANNELS  # what the node checks the clouds for
    for n in (1, 2, 3, 4):
        clouds, poses = _clouds(n, seed=n)
        a, b = enh.enhance(clouds, poses, 0.47), plain.enhance(clouds, poses, 0.47)
        assert len(a.points) > 20  # not vacuous: both publish points
        np.testing.assert_array_equal(a.points, b.points)
        np.testing.assert_array_equal(a.bev_float, b.bev_float)
        np.testing.assert_array_equal(a.confidence, b.confidence)
        assert enh.occupancy_threshold_for(0.47, None, n) == pytest.approx(0.04)


def test_a_full_buffer_runs_the_full_buffer_network_at_its_own_operating_point(pair):
    base, full, routed = pair
    enh, other, plain = (
        Enhancer.from_file(routed),
        Enhancer.from_file(full),
        Enhancer.from_file(base),
    )
    for n in (5, 7):  # more clouds than the buffer: still the last five
        clouds, poses = _clouds(n, seed=10 + n)
        a, b = enh.enhance(clouds, poses, 0.47), other.enhance(clouds, poses, 0.47)
        assert len(a.points) > 20
        np.testing.assert_array_equal(a.bev_float, b.bev_float)
        np.testing.assert_array_equal(a.points, b.points)
        assert not np.array_equal(a.bev_float, plain.enhance(clouds, poses, 0.47).bev_float)
    assert enh.occupancy_threshold_for(0.47, None, 5) == pytest.approx(0.05)
    assert enh.occupancy_threshold_for(0.47) == pytest.approx(0.05)  # None: a full buffer
    # a call's own settings reach the full-buffer network too
    clouds, poses = _clouds(5)
    s = enh.with_settings(occupancy_threshold=0.03)
    np.testing.assert_array_equal(
        enh.enhance(clouds, poses, 0.47, s).bev_float,
        other.enhance(clouds, poses, 0.47, other.with_settings(occupancy_threshold=0.03)).bev_float,
    )
    # the lower-level calls route by their frames the same way
    mu = enh.enhance(clouds[:1], poses[:1], 0.47).radar_bev
    h5, o5 = enh.predict(mu, frames=5, radar_height=0.47)
    np.testing.assert_array_equal(h5, other.predict(mu, frames=5, radar_height=0.47)[0])
    np.testing.assert_array_equal(
        enh.compose(h5, o5, 0.05, mu, 0.47, frames=5), other.compose(h5, o5, 0.05, mu, 0.47)
    )
    h1, _ = enh.predict(mu, frames=1, radar_height=0.47)
    np.testing.assert_array_equal(h1, plain.predict(mu, frames=1, radar_height=0.47)[0])


def test_the_two_networks_may_differ_in_width(pair, tmp_path):
    """Stage 7 routes a wider base (nf 18) to a narrower full-buffer network (nf 16): only
    the BEV, SDE, ground and kind must agree."""
    base, full, _ = pair
    width = load_model(base).config.model.nf
    wide = _model(tmp_path, "wide", BASE_CHANNELS, 3, 0.04, nf=width + 4)
    routed = route_models(wide, full, tmp_path / "wide_routed.ts", 5)
    enh = Enhancer.from_file(routed)
    assert enh.config.model.nf == width + 4 and enh.networks[1].config.model.nf == width
    for n, other in ((2, Enhancer.from_file(wide)), (5, Enhancer.from_file(full))):
        clouds, poses = _clouds(n, seed=20 + n)
        a, b = enh.enhance(clouds, poses, 0.47), other.enhance(clouds, poses, 0.47)
        assert len(a.points) > 20
        np.testing.assert_array_equal(a.points, b.points)


def test_the_file_describes_both_networks_and_a_plain_reader_still_sees_the_base(pair):
    base, _, routed = pair
    model = load_model(routed)
    assert model.config.inference.route_from_frames == 0  # the table, not the config, routes
    assert [r["network"] for r in model.meta["networks"]] == [0, 1]
    assert len(model.networks) == 2 and model.networks[1].part == "1"
    assert model.networks[1].meta["step"] == 2 and not model.networks[1].networks
    # the outer network and weights are the base's, unchanged
    torch.jit.load(str(routed))  # any TorchScript reader
    one = load_model(base).module.state_dict()
    for k, v in model.module.state_dict().items():
        torch.testing.assert_close(v, one[k], rtol=0, atol=0)


def test_bad_routes_are_refused_with_a_reason(pair, tmp_path):
    base, full, routed = pair
    with pytest.raises(ModelError, match="several networks already"):
        route_models(routed, full, tmp_path / "x.ts", 5)
    with pytest.raises(ModelError, match=r"from_frames must be 0 or 2\.\.5"):
        route_models(base, full, tmp_path / "x.ts", 6)
    cfg = load_model(base).config
    other = cfg.replace(bev=dataclasses.replace(cfg.bev, x_range=(0.0, 15.0)))  # another window
    wrong = export_model(build_network(other.model), other, tmp_path / "wrong.ts")
    with pytest.raises(ModelError, match="bev section differs"):
        route_models(base, wrong, tmp_path / "x.ts", 5)
    assert not (tmp_path / "x.ts").exists()  # nothing half-written
    # a config that claims a route the file does not carry
    claim = cfg.replace(inference=dataclasses.replace(cfg.inference, route_from_frames=5))
    lying = export_model(build_network(cfg.model), claim, tmp_path / "lying.ts")
    with pytest.raises(ModelError, match="no full-buffer network"):
        load_model(lying)
    with pytest.raises(ConfigError, match="route_from_frames"):
        cfg.replace(inference=dataclasses.replace(cfg.inference, route_from_frames=1))


def test_route_command_writes_a_file_the_enhancer_loads(pair, tmp_path, capsys):
    base, full, _ = pair
    out = tmp_path / "cli.ts"
    assert main(["route", str(base), str(full), str(out), "--from-frames", "3"]) == 0
    assert "1-2 frames, any mount: network 0; 3-5 frames, any mount: network 1" in (
        capsys.readouterr().out
    )
    enh = Enhancer.from_file(out)
    assert (
        enh.select(2) is enh
        and enh.select(3) is enh.networks[1]
        and enh.select(None) is enh.networks[1]
    )
    assert enh.network_index(3) == 1 and enh.network_index(1) == 0
    assert main(["route", str(out), str(full), str(tmp_path / "again.ts")]) == 2
    assert "several networks already" in capsys.readouterr().err


def test_each_network_gets_its_own_onnx_cache_entry(pair):
    from radar_diffusion_ros.runtime.backends import onnx_cache_path

    _, _, routed = pair
    model = load_model(routed)
    outer = onnx_cache_path(model.path, model.part)
    inner = onnx_cache_path(model.networks[1].path, model.networks[1].part)
    assert outer is not None and inner is not None and outer != inner


def test_node_diagnostics_say_which_network_runs_at_which_fill(pair):
    pytest.importorskip("rclpy")
    from types import SimpleNamespace as NS

    from radar_diffusion_ros.ros.node import EnhancerNode

    routed = NS(_enh=Enhancer.from_file(pair[2]))
    assert EnhancerNode._route_text(routed) == (
        "1-4 frames, any mount: network 0; 5 frames, any mount: network 1"
    )
    assert EnhancerNode._route_text(NS(_enh=Enhancer.from_file(pair[0]))) == "one network"
    assert EnhancerNode._route_text(NS(_enh=object())) == "one network"  # an injected stand-in


def test_the_benchmark_times_a_routed_files_full_buffer_network(pair):
    from radar_diffusion_ros.runtime.eager import load_with_eager

    _, _, routed = pair
    loaded, eager = load_with_eager(routed, torch.device("cpu"))
    assert loaded.part == "1" and not loaded.networks
    assert loaded.config.model.input_channels == FULL_CHANNELS
    cond = torch.rand(1, 1 + len(FULL_CHANNELS), 64, 64)
    t = torch.full((1,), 50.0)
    x = torch.rand(1, 1, 64, 64)
    torch.testing.assert_close(eager(x, cond, t), loaded.module(x, cond, t))


def test_export_inference_from_a_routed_file_takes_its_base_operating_point(pair, tmp_path):
    from test_mount_channel import mounted_pairs

    from radar_diffusion_ros.lab.training.train import fit

    _, _, routed = pair
    cfg = mount_config(str(tmp_path / "run"), ("range", "mount"), iterations=2, ckpt_every=2)
    ckpt = fit(cfg, mounted_pairs(4), progress=False).last_checkpoint
    out = tmp_path / "again.ts"
    assert main(["export", str(ckpt), str(out), "--inference-from", str(routed)]) == 0
    inference = load_model(out).config.inference  # loads: no route claimed without a network
    assert inference.route_from_frames == 0
    assert inference.occupancy_threshold == pytest.approx(0.04)  # the base's, not the full's


@pytest.fixture(scope="module")
def mount_routed(pair, tmp_path_factory) -> tuple[Path, Path]:
    """A low-mount base routed by mount to the routed file of ``pair``: three networks."""
    tmp = tmp_path_factory.mktemp("mount_route")
    low = _model(tmp, "low", BASE_CHANNELS, 3, 0.03)
    return low, route_models(low, pair[2], tmp / "mount_routed.ts", 5, from_mount=1.0)


@pytest.fixture(scope="module")
def mount_enhancers(pair, mount_routed) -> dict[str, Enhancer]:
    """The mount-routed file and its three networks as plain files, loaded once."""
    files = {"low": mount_routed[0], "base": pair[0], "full": pair[1], "routed": mount_routed[1]}
    return {k: Enhancer.from_file(v) for k, v in files.items()}


@pytest.mark.parametrize(
    ("height", "frames", "which"),
    [(0.47, 1, "low"), (0.47, 4, "low"), (0.47, 5, "full"), (0.99, 3, "low"),
     (1.0, 2, "base"), (1.55, 1, "base"), (1.55, 4, "base"), (1.55, 5, "full")],
)  # fmt: skip
def test_a_mount_route_runs_each_network_where_it_was_chosen(
    mount_enhancers, height, frames, which
):
    enh, plain = mount_enhancers["routed"], mount_enhancers[which]
    clouds, poses = _clouds(frames, seed=30 + frames)
    a, b = enh.enhance(clouds, poses, height), plain.enhance(clouds, poses, height)
    assert len(a.points) > 20
    np.testing.assert_array_equal(a.bev_float, b.bev_float)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.confidence, b.confidence)
    p = {"low": 0.03, "base": 0.04, "full": 0.05}[which]
    assert enh.occupancy_threshold_for(height, None, frames) == pytest.approx(p)
    mu = a.radar_bev  # the lower-level calls route by frames and mount alike
    h, o = enh.predict(mu, frames=frames, radar_height=height)
    np.testing.assert_array_equal(h, plain.predict(mu, frames=frames, radar_height=height)[0])
    np.testing.assert_array_equal(
        enh.compose(h, o, None, mu, height, frames=frames),
        plain.compose(h, o, p, mu, height),
    )


def test_a_mount_routed_file_describes_its_three_networks(mount_routed, capsys):
    from radar_diffusion_ros.runtime.backends import onnx_cache_path
    from radar_diffusion_ros.runtime.eager import load_with_eager

    _, routed = mount_routed
    model = load_model(routed)
    parts = [m.part for m in model.networks]
    assert parts == ["", "1", "2"]
    caches = {onnx_cache_path(model.path, part) for part in parts}
    assert len(caches) == 3 and None not in caches
    enh = Enhancer.from_file(routed)
    assert len(enh.networks) == 3
    assert enh.input_channels == FULL_CHANNELS
    assert enh.route_text() == (
        "1-4 frames, below 1 m: network 0; 5 frames, below 1 m: network 2; "
        "1-4 frames, from 1 m: network 1; 5 frames, from 1 m: network 2"
    )
    loaded, _ = load_with_eager(routed, torch.device("cpu"))  # the benchmark's: a full buffer
    assert loaded.part == "2"
    assert loaded.config.model.input_channels == FULL_CHANNELS


def test_bad_mount_routes_are_refused_with_a_reason(pair, mount_routed, tmp_path):
    _, full, routed = pair
    low, _ = mount_routed
    with pytest.raises(ModelError, match="only a mount route"):
        route_models(low, routed, tmp_path / "x.ts", 5)  # frames under frames
    with pytest.raises(ModelError, match="from_mount must be >= 0"):
        route_models(low, full, tmp_path / "x.ts", 5, from_mount=-1.0)
    with pytest.raises(ModelError, match="neither a frame count nor a mount"):
        route_models(low, full, tmp_path / "x.ts", 0)
    assert not (tmp_path / "x.ts").exists()
    # mount only: every fill below 1 m runs the base
    only = route_models(low, full, tmp_path / "only.ts", 0, from_mount=1.0)
    enh = Enhancer.from_file(only)
    assert enh.select(5, 0.47) is enh and enh.select(1, 1.2) is enh.networks[1]
    assert enh.route_text() == ("1-5 frames, below 1 m: network 0; 1-5 frames, from 1 m: network 1")


@pytest.mark.parametrize(
    ("height", "frames", "which"), [(0.47, 1, "low"), (1.55, 4, "base"), (0.47, 5, "full")]
)
def test_the_threshold_scale_multiplies_each_networks_own_threshold_once(
    mount_enhancers, height, frames, which
):
    enh, plain = mount_enhancers["routed"], mount_enhancers[which]
    p = {"low": 0.03, "base": 0.04, "full": 0.05}[which]
    scaled = enh.with_settings(occupancy_threshold_scale=2.5)
    assert enh.occupancy_threshold_for(height, scaled, frames) == pytest.approx(2.5 * p)
    assert enh.occupancy_threshold_for(height, None, frames) == pytest.approx(p)  # unchanged
    clouds, poses = _clouds(frames, seed=50 + frames)
    a = enh.enhance(clouds, poses, height, scaled)
    b = plain.enhance(clouds, poses, height, plain.with_settings(occupancy_threshold=2.5 * p))
    np.testing.assert_array_equal(a.points, b.points)
    assert len(a.points) < len(enh.enhance(clouds, poses, height).points)
    # an explicit threshold is scaled too, and the cap keeps it a probability
    both = enh.with_settings(occupancy_threshold=0.2, occupancy_threshold_scale=10)
    assert enh.occupancy_threshold_for(height, both, frames) == pytest.approx(0.999)


def test_bad_threshold_scales_are_refused_with_a_reason(mount_enhancers):
    from radar_diffusion_ros.errors import InputError

    enh = mount_enhancers["routed"]
    for bad in (0.0, -1.0, float("nan"), 10.5):
        with pytest.raises(InputError, match=r"scale .* must be in \(0, 10\]"):
            enh.with_settings(occupancy_threshold_scale=bad)
    assert enh.occupancy_threshold_scale == 1.0  # the refused value changed nothing


def _nested(base: Path, full: Path, out: Path, from_frames: int) -> Path:
    """A file of the earlier nested layout: the base's module and config with
    ``inference.route_from_frames``, the full model file whole inside."""
    import json

    from radar_diffusion_ros.runtime.export import CONFIG_KEY, FULL_BUFFER_KEY, META_KEY

    model = load_model(base)
    cfg = model.config.replace(
        inference=dataclasses.replace(model.config.inference, route_from_frames=from_frames)
    )
    extra = {CONFIG_KEY: cfg.to_json(), META_KEY: json.dumps(model.meta),
             FULL_BUFFER_KEY: full.read_bytes()}  # fmt: skip
    torch.jit.save(model.module, str(out), _extra_files=extra)
    return out


def test_a_file_of_the_nested_layout_loads_as_the_same_table(pair, tmp_path):
    base, full, routed = pair
    old = Enhancer.from_file(_nested(base, full, tmp_path / "nested.ts", 5))
    new = Enhancer.from_file(routed)
    assert old.table == new.table and len(old.networks) == 2
    assert old.config.inference.route_from_frames == 0  # converted: no network routes itself
    for n in (1, 4, 5):
        clouds, poses = _clouds(n, seed=60 + n)
        a, b = old.enhance(clouds, poses, 0.47), new.enhance(clouds, poses, 0.47)
        assert len(a.points) > 20 and a.network == b.network == (n == 5)
        np.testing.assert_array_equal(a.points, b.points)


def test_the_shipped_default_loads_as_a_table_of_its_three_networks():
    from radar_diffusion_ros.runtime.enhancer import default_model_path

    model = load_model(default_model_path())
    assert len(model.networks) >= 3
    assert all(not m.config.inference.routed for m in model.networks)
    from radar_diffusion_ros.runtime.network_table import select

    for mount in (0.47, 1.55):
        for n in range(1, 6):
            assert 0 <= select(model.table, n, mount).network < len(model.networks)


def test_route_command_writes_a_table_row_by_row(pair, tmp_path, capsys):
    base, full, routed = pair
    out = tmp_path / "rows.ts"
    rows = [f"{routed}#1:5:0-1:full buffer", f"{base}:1-4:0-1", f"{full}:1-5:1-:high mount"]
    assert main(["route", str(out), *[a for r in rows for a in ("--network", r)]]) == 0
    assert "5 frames, below 1 m: network 0 (full buffer)" in capsys.readouterr().out
    enh, other = Enhancer.from_file(out), Enhancer.from_file(full)
    assert len(enh.networks) == 3 and enh.network_index(2, 1.55) == 2
    clouds, poses = _clouds(5, seed=70)
    np.testing.assert_array_equal(
        enh.enhance(clouds, poses, 0.47).points, other.enhance(clouds, poses, 0.47).points
    )
    gap = ["--network", f"{base}:1-4:0-1"]  # no row for 5 frames: refused, nothing written
    assert main(["route", str(tmp_path / "gap.ts"), *gap]) == 2
    assert "no network for 5 frames" in capsys.readouterr().err
    assert not (tmp_path / "gap.ts").exists()
    assert main(["route", str(tmp_path / "bad.ts"), "--network", f"{base}:x"]) == 2


def test_a_row_may_feed_its_network_the_newest_frame_alone(pair, tmp_path, capsys):
    base, full, _ = pair
    out = tmp_path / "newest.ts"
    rows = [f"{full}:5:0-1", f"{base}:1-4:0-1", f"{base}:1-5:1-:high mount:newest"]
    assert main(["route", str(out), *[a for r in rows for a in ("--network", r)]]) == 0
    assert "1-5 frames, from 1 m: network 1, the newest frame alone" in capsys.readouterr().out
    enh, plain = Enhancer.from_file(out), Enhancer.from_file(base)
    clouds, poses = _clouds(4, seed=80)
    a = enh.enhance(clouds, poses, 1.55)
    b = plain.enhance(clouds[-1:], poses[-1:], 1.55)
    assert len(a.points) > 20 and a.network == 1
    np.testing.assert_array_equal(a.points, b.points)  # the history left out, one frame's threshold
    assert not np.array_equal(a.points, plain.enhance(clouds, poses, 1.55).points)
    assert enh.occupancy_threshold_for(1.55, None, 4) == plain.occupancy_threshold_for(
        1.55, None, 1
    )
    low = enh.enhance(clouds, poses, 0.47)  # below 1 m the buffer is still used
    np.testing.assert_array_equal(low.points, plain.enhance(clouds, poses, 0.47).points)
    assert main(["route", str(tmp_path / "x.ts"), "--network", f"{base}:1-5:0-:x:oldest"]) == 2


def test_training_may_start_from_one_network_of_a_model_file(pair, tmp_path):
    from test_mount_channel import mounted_pairs

    from radar_diffusion_ros.lab.training.train import TrainingError, fit
    from radar_diffusion_ros.runtime.eager import eager_network_from_script

    base, full, routed = pair
    for part, source in (("1", full), ("0", base)):
        channels = load_model(source).config.model.input_channels
        start = f"{routed}#{part}"
        cfg = mount_config(str(tmp_path / f"run{part}"), channels, iterations=1, ckpt_every=1,
                           init_from=start, lr=1e-12)  # fmt: skip
        ckpt = fit(cfg, mounted_pairs(4), progress=False).last_checkpoint
        state = torch.load(ckpt, map_location="cpu", weights_only=False)["net"]
        want = load_model(source)
        eager = eager_network_from_script(want.module, want.config.model).state_dict()
        for k, v in eager.items():  # one step at lr 1e-12: the file's weights
            torch.testing.assert_close(state[k], v, rtol=0, atol=1e-6)
    cfg = mount_config(str(tmp_path / "bad"), BASE_CHANNELS, iterations=1, init_from=f"{routed}#5")
    with pytest.raises(TrainingError, match="no network '5'"):
        fit(cfg, mounted_pairs(4), progress=False)
    cfg = mount_config(
        str(tmp_path / "other"), BASE_CHANNELS, iterations=1, init_from=f"{routed}#1"
    )
    with pytest.raises(TrainingError, match="another model section"):
        fit(cfg, mounted_pairs(4), progress=False)


def test_a_newest_row_keeps_its_feed_through_a_route_and_must_match_one_frame(
    pair, mount_routed, tmp_path, capsys
):
    base, full, _ = pair
    low, _ = mount_routed
    alone = tmp_path / "alone.ts"  # one network, every fill on the newest frame alone
    assert main(["route", str(alone), "--network", f"{full}:1-5:0-:high:newest"]) == 0
    out = route_models(low, alone, tmp_path / "carried.ts", 0, from_mount=1.0)
    enh, plain = Enhancer.from_file(out), Enhancer.from_file(full)
    row = next(r for r in enh.table if r.mount[0] == 1.0)
    assert row.newest and row.name == "high" and row.network == 1
    clouds, poses = _clouds(4, seed=90)
    np.testing.assert_array_equal(
        enh.enhance(clouds, poses, 1.55).points,
        plain.enhance(clouds[-1:], poses[-1:], 1.55).points,
    )
    # a row feeding the newest frame alone must run what one frame runs there
    rows = [f"{base}:1-4:0-", f"{full}:5:0-:full:newest"]
    assert (
        main(["route", str(tmp_path / "x.ts"), *[a for r in rows for a in ("--network", r)]]) == 2
    )
    assert "one frame there runs network 0" in capsys.readouterr().err
    assert not (tmp_path / "x.ts").exists()
