"""Inference backends and the ONNX export: same outputs as TorchScript, config round trip,
atomic writes. Backends whose runtime is not installed are skipped."""

from __future__ import annotations

import pytest
import torch
from _synthetic import TINY_NET, small_config

from radar_diffusion_ros.cli import main
from radar_diffusion_ros.config import BEVConfig, Config
from radar_diffusion_ros.core.networks import build_network
from radar_diffusion_ros.errors import InputError, ModelError
from radar_diffusion_ros.machine import CpuCapabilities
from radar_diffusion_ros.runtime import export_onnx
from radar_diffusion_ros.runtime.backends import (
    BACKENDS,
    ModelSource,
    TorchBackend,
    choose_backend,
    make_backend,
    open_backend,
    preferred_backend,
)
from radar_diffusion_ros.runtime.export import export_model, load_model

pytest.importorskip("onnx")

KINDS = ("diffusion", "occupancy", "range", "radarhd")


def _config(tmp_path, kind: str) -> Config:
    cfg = small_config(str(tmp_path))
    if kind == "diffusion":
        return cfg
    d = cfg.to_dict()
    if kind == "occupancy":
        d["model"] = {**TINY_NET, "occupancy_head": True}
    elif kind == "range":  # the default model's shape: occupancy head, a range channel in mu,
        # linear attention (exported as TokenLinearAttention)
        d["model"] = {
            **TINY_NET,
            "occupancy_head": True,
            "input_channels": ["range"],
            "attention": True,
        }
    else:
        d["model"] = {**TINY_NET, "kind": "radarhd"}
        d["inference"] = {**d["inference"], "steps": 1}
    return Config.from_dict(d)


def _random_network(cfg: Config) -> torch.nn.Module:
    """The config's network with random weights everywhere (the head starts at zero)."""
    torch.manual_seed(3)
    net = build_network(cfg.model)
    with torch.no_grad():
        net.backbone.head.weight.normal_(0.0, 0.2)
        net.backbone.head.bias.normal_(0.0, 0.2)
    return net.eval()


@pytest.fixture(scope="module", params=KINDS)
def exported(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp(request.param)
    cfg = _config(tmp, request.param)
    net = _random_network(cfg)
    meta = {"step": 5, "weights": "ema"}
    ts = export_model(net, cfg, tmp / "model.ts", meta=meta)
    onnx_path = export_onnx.export_onnx_model(net, cfg, tmp / "model.onnx", meta=meta)
    return cfg, net, ts, onnx_path


def _inputs(cfg: Config, batch: int, h: int, w: int, t: torch.Tensor) -> tuple:
    g = torch.Generator().manual_seed(batch * 1000 + h + w)
    mu = torch.rand(batch, 1 + len(cfg.model.input_channels), h, w, generator=g)
    if cfg.model.kind == "radarhd":
        return (mu,)
    return (torch.rand(batch, 1, h, w, generator=g), mu, t)


CASES = [  # (batch, H, W, t): the size that matters, a batch with a (B,) t, odd sizes
    (1, 64, 64, torch.tensor([100])),
    (2, 32, 48, torch.tensor([3, 77])),
    (1, 30, 21, torch.tensor(50)),
    (3, 17, 40, torch.tensor([12.0])),
]


def _source(ts, onnx_path) -> ModelSource:
    src = ModelSource.open(ts)
    return ModelSource(
        config=src.config, scripted=src.scripted, onnx=export_onnx.load_onnx_model(onnx_path)
    )


def test_embedded_config_round_trips(exported):
    cfg, _, ts, onnx_path = exported
    model = export_onnx.load_onnx_model(onnx_path, expect_kind=cfg.model.kind)
    assert model.config == cfg == load_model(ts).config
    assert model.meta["kind"] == cfg.model.kind and model.meta["step"] == 5
    assert model.meta["format"] == "onnx" and model.meta["multiple"] == 2
    assert model.inputs == export_onnx.input_names(cfg.model.kind)
    other = "radarhd" if cfg.model.kind == "diffusion" else "diffusion"
    with pytest.raises(ModelError, match=f"expected {other!r}"):
        export_onnx.load_onnx_model(onnx_path, expect_kind=other)
    with pytest.raises(ModelError, match="does not match"):
        export_onnx.load_onnx_model(onnx_path, expect_bev=BEVConfig())


@pytest.mark.parametrize("name", ["ort", "openvino"])
def test_fp32_backends_match_torchscript(exported, name):
    pytest.importorskip("onnxruntime" if name == "ort" else "openvino")
    cfg, net, ts, onnx_path = exported
    src = _source(ts, onnx_path)
    reference = make_backend("torchscript", src, threads=1)
    backend = make_backend(name, src, threads=2)
    assert backend.threads == 2 and backend.config == cfg
    for batch, h, w, t in CASES:
        args = _inputs(cfg, batch, h, w, t)
        want = reference(*args)
        got = backend(*args)
        assert got.dtype == torch.float32 and got.shape == want.shape
        assert want.shape[1] == (2 if cfg.model.kind == "radarhd" else 1 + cfg.model.occupancy_head)
        torch.testing.assert_close(got, want, atol=1e-4, rtol=0)
        with torch.no_grad():  # and the eager network itself
            torch.testing.assert_close(got, net(*args), atol=1e-4, rtol=0)


def test_bf16_backends_agree_loosely(exported):
    pytest.importorskip("openvino")
    cfg, _, ts, onnx_path = exported
    src = _source(ts, onnx_path)
    reference = make_backend("torchscript", src, threads=1)
    args = _inputs(cfg, *CASES[0])
    want = reference(*args)
    scale = max(1.0, want.abs().max().item())
    for name in ("openvino-bf16", "torchscript-bf16"):
        got = make_backend(name, src, threads=1)(*args)
        assert got.dtype == torch.float32 and got.shape == want.shape
        assert (got - want).abs().max().item() <= 0.05 * scale, name
        assert (got - want).abs().mean().item() <= 0.01 * scale, name


def test_ort_int8_runs(exported):
    pytest.importorskip("onnxruntime")
    cfg, _, ts, onnx_path = exported
    src = _source(ts, onnx_path)
    args = _inputs(cfg, *CASES[0])
    calibration = [_inputs(cfg, *CASES[0]), _inputs(cfg, 1, 64, 64, torch.tensor([7]))]
    got = make_backend("ort-int8", src, threads=1, calibration=calibration)(*args)
    want = make_backend("torchscript", src, threads=1)(*args)
    assert got.shape == want.shape and torch.isfinite(got).all()
    assert (got - want).abs().mean().item() <= 0.1 * max(1.0, want.abs().max().item())


def test_threads_are_honoured(exported):
    cfg, _, ts, onnx_path = exported
    src = _source(ts, onnx_path)
    before = torch.get_num_threads()
    try:
        b = make_backend("torchscript", src, threads=2)
        b(*_inputs(cfg, *CASES[0]))
        assert torch.get_num_threads() == 2
        if pytest.importorskip("onnxruntime"):
            ort_b = make_backend("ort", src, threads=2)
            assert ort_b._session.get_session_options().intra_op_num_threads == 2
    finally:
        torch.set_num_threads(before)
    with pytest.raises(InputError, match="threads"):
        make_backend("torchscript", src, threads=0)


def test_backend_is_a_drop_in_module(exported):
    cfg, _, ts, _ = exported
    b = open_backend(ts, "torchscript", threads=1)
    assert isinstance(b, TorchBackend) and b.to("cpu") is b and b.config == cfg
    wrong = (torch.zeros(1, 1, 8, 8),) * (3 if cfg.model.kind == "radarhd" else 1)
    with pytest.raises(InputError, match="called as"):
        b(*wrong)
    with pytest.raises(InputError, match="unknown backend"):
        make_backend("tensorrt", ModelSource.open(ts))
    assert set(BACKENDS) >= {"torchscript-bf16", "ort", "openvino-bf16"}


def test_onnx_backend_from_a_torchscript_file(exported):
    """ORT from a .ts: the eager network is rebuilt from the frozen graph and exported."""
    pytest.importorskip("onnxruntime")
    cfg, _, ts, _ = exported
    args = _inputs(cfg, *CASES[1])
    want = open_backend(ts, "torchscript")(*args)
    torch.testing.assert_close(open_backend(ts, "ort")(*args), want, atol=1e-4, rtol=0)


def test_bad_onnx_files_are_rejected(tmp_path, exported):
    import onnx

    _, _, ts, onnx_path = exported
    with pytest.raises(ModelError, match="not found"):
        export_onnx.load_onnx_model(tmp_path / "nope.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"\x00not a model" * 100)
    with pytest.raises(ModelError, match="not a readable ONNX model"):
        export_onnx.load_onnx_model(junk)
    with pytest.raises(ModelError, match="not a readable ONNX model"):
        export_onnx.load_onnx_model(ts)
    bare = onnx.load(str(onnx_path))
    del bare.metadata_props[:]
    plain = tmp_path / "plain.onnx"
    onnx.save(bare, str(plain))
    with pytest.raises(ModelError, match="without an embedded radar_diffusion config"):
        export_onnx.load_onnx_model(plain)
    tampered = onnx.load(str(onnx_path))
    for p in tampered.metadata_props:
        if p.key == export_onnx.META_KEY:
            p.value = p.value.replace('"format_version": 1', '"format_version": 99')
    bad = tmp_path / "tampered.onnx"
    onnx.save(tampered, str(bad))
    with pytest.raises(ModelError, match="format 99 is not supported"):
        export_onnx.load_onnx_model(bad)


def test_failed_onnx_export_leaves_nothing(tmp_path, monkeypatch):
    cfg = _config(tmp_path, "diffusion")
    net = _random_network(cfg)
    out = tmp_path / "out"
    out.mkdir()

    def partial(path, data):
        with open(path, "wb") as f:
            f.write(data[: len(data) // 3])
        raise OSError("disk full")

    monkeypatch.setattr(export_onnx, "_write_file", partial)
    with pytest.raises(OSError, match="disk full"):
        export_onnx.export_onnx_model(net, cfg, out / "model.onnx")
    assert list(out.iterdir()) == []
    # an existing model is not touched by a failed export over it
    (out / "model.onnx").write_bytes(b"old")
    with pytest.raises(OSError, match="disk full"):
        export_onnx.export_onnx_model(net, cfg, out / "model.onnx")
    assert list(out.iterdir()) == [out / "model.onnx"]
    assert (out / "model.onnx").read_bytes() == b"old"


def test_export_command_writes_onnx(tmp_path):
    cfg = _config(tmp_path, "occupancy")
    net = _random_network(cfg)
    weights = {f"module.{k}": v for k, v in net.state_dict().items()}
    weights["n_averaged"] = torch.tensor(3)
    ckpt = tmp_path / "last.pt"
    torch.save({"config": cfg.to_dict(), "ema": weights, "net": net.state_dict(), "step": 9}, ckpt)
    out = tmp_path / "m.onnx"
    assert main(["export", str(ckpt), str(out), "--format", "onnx", "--threshold", "12"]) == 0
    model = export_onnx.load_onnx_model(out)
    assert model.config.inference.threshold == 12 and model.meta["step"] == 9
    assert model.meta["weights"] == "ema"
    ts_args = ["export", str(ckpt), str(tmp_path / "m.ts"), "--threshold", "12"]
    assert main(ts_args) == 0  # torchscript is the default
    assert load_model(tmp_path / "m.ts").config == model.config


AMX = CpuCapabilities("test Xeon", frozenset({"avx2", "avx512f", "avx512_vnni", "amx_bf16"}))
AVX2 = CpuCapabilities("test EPYC", frozenset({"avx2"}))
ZEN4 = CpuCapabilities(
    "test EPYC Zen 4", frozenset({"avx2", "avx512f", "avx512_bf16", "avx512_vnni"})
)


@pytest.fixture(params=[AMX, AVX2, ZEN4], ids=["amx", "avx2", "avx512-bf16"])
def cpu(request, monkeypatch):
    """Each test runs as if on an AMX Xeon, an AVX2-only EPYC and an AVX512-BF16 EPYC."""
    from radar_diffusion_ros.runtime import backends

    monkeypatch.setattr(backends, "cpu_capabilities", lambda: request.param)
    return request.param


def test_cpu_capabilities_follow_flags_and_the_isa_cap():
    assert AMX.native_bf16 and AMX.vnni and AMX.isa == "AVX512_CORE_AMX"
    assert not AVX2.native_bf16 and not AVX2.vnni and AVX2.isa == "AVX2"
    capped = CpuCapabilities(AMX.model, AMX.flags, "AVX2")
    assert not capped.native_bf16 and not capped.vnni and capped.isa == "AVX2"
    assert "capped by ONEDNN_MAX_CPU_ISA=AVX2" in capped.describe()
    assert CpuCapabilities(AMX.model, AMX.flags, "AVX512_CORE_VNNI").vnni
    assert not CpuCapabilities(AMX.model, AMX.flags, "AVX512_CORE_VNNI").native_bf16
    assert AMX.amx and not AVX2.amx and not capped.amx
    # bf16 in hardware (training autocasts there) without AMX
    assert ZEN4.native_bf16 and ZEN4.vnni and not ZEN4.amx and ZEN4.isa == "AVX512_CORE_BF16"
    assert "AMX" in AMX.describe() and "AMX" not in ZEN4.describe()


def test_preferred_backend_is_fp32_on_every_cpu(tmp_path, cpu):
    """Emulated bf16 is slower than fp32; native bf16 (AMX, AVX512-BF16) is faster but
    outside the benchmark's tolerance: a CPU runs fp32 unless bf16 is asked for by name."""
    cfg = _config(tmp_path, "diffusion")
    assert cfg.inference.bf16
    assert preferred_backend(cfg, list(BACKENDS)) == "openvino"
    assert preferred_backend(cfg, ["torchscript", "openvino-bf16"]) == "torchscript"
    assert preferred_backend(cfg, ["torchscript", "torchscript-bf16"]) == "torchscript"
    why = choose_backend(cfg, ["torchscript"])[1]
    assert cpu.model in why and ("native" in why)
    assert ("openvino-bf16 asks for it" in why) == cpu.native_bf16
    fp32 = Config.from_dict({**cfg.to_dict(), "inference": {"steps": 2, "bf16": False}})
    assert preferred_backend(fp32, list(BACKENDS)) == "openvino"
    assert preferred_backend(fp32, ["torchscript", "torchscript-bf16"]) == "torchscript"


def test_open_network_picks_falls_back_and_refuses(tmp_path, monkeypatch, cpu):
    """What the Enhancer runs: TorchScript when asked (fp32: bf16 only by name), the
    preferred backend with ``auto`` (TorchScript with a warning when it cannot be built), an
    error for a named one that fails."""
    from radar_diffusion_ros.runtime import backends
    from radar_diffusion_ros.runtime.backends import open_network
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    cfg = _config(tmp_path, "range")
    assert cfg.inference.bf16
    ts_name = "torchscript"  # bf16 only by name on a CPU
    loaded = load_model(export_model(_random_network(cfg), cfg, tmp_path / "m.ts"))
    choice = open_network(loaded, "torchscript")
    assert choice.net is loaded.module and choice.name == ts_name and choice.warning is None
    assert cpu.model in choice.why
    assert open_network(loaded, "auto", device="cuda").net is loaded.module
    with pytest.raises(InputError, match="unknown backend"):
        open_network(loaded, "tensorrt")
    with pytest.raises(InputError, match="CPU only"):
        open_network(loaded, "ort", device="cuda")
    want = preferred_backend(cfg)
    choice = open_network(loaded, "auto", threads=1)
    assert choice.name == want and choice.warning is None
    assert "self-check passed" in choice.why or want == "torchscript"
    enh = Enhancer.from_file(tmp_path / "m.ts", threads=1)  # from_file: auto
    assert enh.backend_name == want
    assert Enhancer(loaded).backend_name == ts_name  # the constructor: as given

    def broken(*args, **kwargs):
        raise ModelError("no graph")

    monkeypatch.setattr(backends, "make_backend", broken)
    monkeypatch.setattr(backends, "choose_backend", lambda config: ("ort", "test"))
    choice = open_network(loaded, "auto")
    assert choice.net is loaded.module and choice.name == ts_name and "no graph" in choice.warning
    with pytest.raises(ModelError, match="cannot run this model"):
        open_network(loaded, "ort")


class _Wrong(torch.nn.Module):
    """A backend that runs but is wrong (as saturated int8 or a broken kernel would be)."""

    def __init__(self, module):
        super().__init__()
        self.module = module

    def forward(self, *args):
        out = self.module(*args)
        return out + 0.5 * out.abs().max() * torch.rand_like(out)


def test_self_check_replaces_a_wrong_backend_with_fp32(tmp_path, monkeypatch):
    from radar_diffusion_ros.runtime import backends
    from radar_diffusion_ros.runtime.backends import open_network, self_check

    cfg = _config(tmp_path, "range")
    loaded = load_model(export_model(_random_network(cfg), cfg, tmp_path / "m.ts"))
    good = self_check(loaded.module, loaded.module, cfg, "torchscript")
    assert good.passed and good.relative_error == 0.0
    assert not self_check(_Wrong(loaded.module), loaded.module, cfg, "wrong").passed
    monkeypatch.setattr(backends, "make_backend", lambda *a, **k: _Wrong(loaded.module))
    choice = open_network(loaded, "ort", threads=1)
    assert choice.net is loaded.module and choice.name == "torchscript"
    assert "self-check FAILED" in choice.warning and "running fp32 torchscript" in choice.warning
    choice = open_network(loaded, "ort", threads=1, check=False)  # the benchmark's raw path
    assert isinstance(choice.net, _Wrong)


@pytest.mark.parametrize(
    ("groups", "channels", "affine"), [(1, 8, True), (4, 16, True), (2, 6, False)]
)
def test_channels_last_group_norm_is_group_norm(groups, channels, affine):
    norm = torch.nn.GroupNorm(groups, channels, affine=affine)
    if affine:
        with torch.no_grad():
            norm.weight.uniform_(0.5, 2.0)
            norm.bias.uniform_(-1.0, 1.0)
    x = torch.randn(3, channels, 5, 7, generator=torch.Generator().manual_seed(0)) * 3 + 1
    got = export_onnx.ChannelsLastGroupNorm(norm)(x)
    torch.testing.assert_close(got, norm(x), atol=1e-5, rtol=0)


def test_onnx_graph_has_no_planar_group_norm(exported):
    import onnx

    cfg, _, _, onnx_path = exported
    ops = {n.op_type for n in onnx.load(str(onnx_path)).graph.node}
    assert "InstanceNormalization" not in ops and "GroupNormalization" not in ops
    assert "ReduceMean" in ops and "Conv" in ops
    if cfg.model.resolved()["attention"]:  # q, k, v are three convs, not one conv and a split
        assert "Split" not in ops and "Softmax" in ops


def test_token_linear_attention_is_linear_attention():
    from radar_diffusion_ros.core.networks import LinearAttention

    attn = LinearAttention(24, heads=3, dim_head=8).eval()
    with torch.no_grad():
        for p in attn.parameters():
            p.normal_(0.0, 0.5)
    x = torch.randn(2, 24, 6, 10, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        torch.testing.assert_close(
            export_onnx.TokenLinearAttention(attn)(x), attn(x), atol=1e-5, rtol=0
        )
