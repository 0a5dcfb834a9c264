"""U-Nets: shapes at odd sizes, conditioning, TorchScript/freeze/channels_last/bf16, learning."""

from __future__ import annotations

import copy

import pytest
import torch
from torch import nn

from radar_diffusion_ros.config import NETWORK_PRESETS, Config, ModelConfig
from radar_diffusion_ros.core.networks import (
    ConditionalUNet,
    RadarHDUNet,
    UNetBackbone,
    build_network,
    count_parameters,
    pad_to_multiple,
)

# torch 2.13 deprecates TorchScript; the ROS node still deploys through it.
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit:DeprecationWarning")

SMALL = {"nf": 8, "ch_mult": (1, 2, 2), "num_res_blocks": 1, "attention": True}


def _randomise_head(net: nn.Module) -> nn.Module:
    """The zero-initialised head makes every output constant; tests need real outputs."""
    torch.manual_seed(1)
    nn.init.normal_(net.backbone.head.weight, std=0.1)
    return net


def _cond(h: int = 32, w: int = 32, b: int = 2) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(0)
    x_t = torch.rand(b, 1, h, w, generator=g)
    mu = torch.rand(b, 1, h, w, generator=g)
    t = torch.tensor([3, 77][:b] + [50] * max(0, b - 2))
    return x_t, mu, t


@pytest.fixture(scope="module")
def cond_net() -> ConditionalUNet:
    torch.manual_seed(0)
    return _randomise_head(ConditionalUNet(**SMALL)).eval()


@pytest.fixture(scope="module")
def radarhd_net() -> RadarHDUNet:
    torch.manual_seed(0)
    return _randomise_head(RadarHDUNet(**SMALL)).eval()


def test_pad_to_multiple_reflects_and_falls_back() -> None:
    x = torch.arange(15.0).reshape(1, 1, 5, 3)
    p = pad_to_multiple(x, 4)
    assert p.shape == (1, 1, 8, 4)
    assert torch.equal(p[..., :5, :3], x)
    assert torch.equal(p[0, 0, 5, :3], x[0, 0, 3])  # reflect: row 5 mirrors row 3
    assert torch.equal(p[0, 0, :5, 3], x[0, 0, :, 1])
    tiny = torch.rand(1, 1, 3, 2)
    q = pad_to_multiple(tiny, 8)  # pad 5 >= size 3: replicate
    assert q.shape == (1, 1, 8, 8)
    assert torch.equal(q[0, 0, 7, 7], tiny[0, 0, 2, 1])
    assert pad_to_multiple(x[..., :4, :], 4) is not x  # already a multiple: unchanged values
    assert torch.equal(pad_to_multiple(x[..., :4, :2], 2), x[..., :4, :2])


@pytest.mark.parametrize("size", [(100, 75), (32, 32), (5, 3), (64, 48)])
def test_conditional_unet_any_size(cond_net: ConditionalUNet, size: tuple[int, int]) -> None:
    x_t, mu, t = _cond(*size)
    with torch.no_grad():
        out = cond_net(x_t, mu, t)
    assert out.shape == (2, 1, *size)
    assert out.dtype == torch.float32
    assert torch.isfinite(out).all()
    assert out.std() > 0


def test_conditional_unet_uses_time_and_condition(cond_net: ConditionalUNet) -> None:
    x_t, mu, t = _cond()
    with torch.no_grad():
        ref = cond_net(x_t, mu, t)
        assert not torch.allclose(ref, cond_net(x_t, mu, t + 20), atol=1e-4)
        assert not torch.allclose(ref, cond_net(x_t, mu.flip(-1), t), atol=1e-4)
        # integer and float time, batch and scalar time, all agree
        assert torch.allclose(ref, cond_net(x_t, mu, t.float()), atol=1e-6)
        one = cond_net(x_t, mu, torch.tensor(3))
        assert torch.allclose(one[0], ref[0], atol=1e-6)
        # samples in a batch are independent
        assert torch.allclose(cond_net(x_t[1:], mu[1:], t[1:]), ref[1:], atol=1e-5)


def test_zero_init_head_and_radarhd_prior() -> None:
    x_t, mu, t = _cond()
    with torch.no_grad():
        assert torch.count_nonzero(ConditionalUNet(**SMALL)(x_t, mu, t)) == 0
        out = RadarHDUNet(**SMALL)(mu)
    assert out.shape == (2, 2, 32, 32)
    assert torch.allclose(torch.sigmoid(out[:, 0]), torch.full((2, 32, 32), 0.0474), atol=1e-3)
    assert torch.allclose(out[:, 1], torch.full((2, 32, 32), 0.5))


def test_radarhd_any_size_and_height_range(radarhd_net: RadarHDUNet) -> None:
    mu = torch.rand(3, 1, 100, 75) * 4  # out-of-range input: height must stay in [0, 1]
    with torch.no_grad():
        out = radarhd_net(mu)
    assert out.shape == (3, 2, 100, 75)
    assert out[:, 1].min() >= 0 and out[:, 1].max() <= 1
    assert out[:, 0].std() > 0 and out[:, 1].std() > 0


def test_shared_backbone() -> None:
    a, b = ConditionalUNet(**SMALL), RadarHDUNet(**SMALL)
    assert isinstance(a.backbone, UNetBackbone) and isinstance(b.backbone, UNetBackbone)
    assert type(a.backbone.encoder[0]) is type(b.backbone.encoder[0])


def _script_checks(net: nn.Module, args: tuple[torch.Tensor, ...]) -> None:
    with torch.no_grad():
        ref = net(*args)
        scripted = torch.jit.script(net)
        assert torch.allclose(scripted(*args), ref, atol=1e-5)
        frozen = torch.jit.freeze(torch.jit.script(net.eval()))
        for _ in range(3):  # the profiling executor optimises after the first runs
            assert torch.allclose(frozen(*args), ref, atol=1e-4)
        cl = tuple(
            a.contiguous(memory_format=torch.channels_last) if a.dim() == 4 else a for a in args
        )
        assert torch.allclose(frozen(*cl), ref, atol=1e-4)
        assert torch.allclose(net(*cl), ref, atol=1e-4)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            eager_bf16 = net(*args)
            script_bf16 = frozen(*cl)
            script_bf16 = frozen(*cl)
        assert script_bf16.dtype == torch.float32
        scale = ref.abs().max()
        assert (eager_bf16 - ref).abs().max() < 0.1 * scale
        assert (script_bf16 - ref).abs().max() < 0.1 * scale
        assert (script_bf16 - eager_bf16).abs().max() < 0.05 * scale


def test_torchscript_conditional(cond_net: ConditionalUNet) -> None:
    _script_checks(cond_net, _cond(64, 48))


def test_torchscript_radarhd(radarhd_net: RadarHDUNet) -> None:
    _script_checks(radarhd_net, (torch.rand(2, 1, 64, 48),))


def test_nhwc_inference_switch_keeps_results(cond_net: ConditionalUNet) -> None:
    args = _cond(40, 56)
    nchw = copy.deepcopy(cond_net)
    nchw.backbone.channels_last_inference = False
    with torch.no_grad():
        assert torch.allclose(nchw(*args), cond_net(*args), atol=1e-5)
        assert torch.allclose(torch.jit.script(nchw)(*args), cond_net(*args), atol=1e-5)


def test_torchscript_save_load_roundtrip(cond_net: ConditionalUNet, tmp_path) -> None:
    path = tmp_path / "net.pt"
    torch.jit.save(torch.jit.freeze(torch.jit.script(cond_net)), str(path))
    loaded = torch.jit.load(str(path))
    args = _cond(40, 24)
    with torch.no_grad():
        assert torch.allclose(loaded(*args), cond_net(*args), atol=1e-4)


def test_gradients_reach_every_parameter() -> None:
    torch.manual_seed(0)
    net = _randomise_head(ConditionalUNet(**SMALL)).train()
    x_t, mu, t = _cond(32, 24)
    net(x_t, mu, t).square().mean().backward()
    missing = [n for n, p in net.named_parameters() if p.grad is None or p.grad.abs().sum() == 0]
    assert not missing


@pytest.mark.parametrize("kind", ["diffusion", "radarhd"])
def test_adam_learns_easy_regression(kind: str) -> None:
    """A few Adam steps fit a smooth function of the inputs (the net can learn at all)."""
    torch.manual_seed(0)
    cfg = {"nf": 8, "ch_mult": (1, 2), "num_res_blocks": 1, "attention": False}
    net = ConditionalUNet(**cfg) if kind == "diffusion" else RadarHDUNet(**cfg)
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(0)
    mu = torch.rand(4, 1, 24, 24, generator=g)
    x_t = mu + 0.1 * torch.randn(4, 1, 24, 24, generator=g)
    t = torch.tensor([1, 30, 60, 90])
    target = 0.5 * mu + 0.25  # inside the sigmoid range of the RadarHD height channel

    def loss_fn() -> torch.Tensor:
        out = net(x_t, mu, t) if kind == "diffusion" else net(mu)[:, 1:]
        return (out - target).square().mean()

    first = loss_fn().item()
    for _ in range(40):
        opt.zero_grad()
        loss_fn().backward()
        opt.step()
    assert loss_fn().item() < 0.1 * first


def test_build_network_and_presets() -> None:
    tiny = build_network(ModelConfig(kind="diffusion", preset="tiny"))
    assert isinstance(tiny, ConditionalUNet)
    n_tiny = count_parameters(tiny)
    assert 1_000_000 <= n_tiny <= 3_500_000
    hd = build_network(ModelConfig(kind="radarhd", preset="tiny"))
    assert isinstance(hd, RadarHDUNet)
    custom = ModelConfig(preset="custom", **SMALL)
    custom.validate()
    assert count_parameters(build_network(custom)) == count_parameters(ConditionalUNet(**SMALL))
    assert count_parameters(build_network(ModelConfig(preset="tiny", nf=8))) < n_tiny
    # the crop constraint of Config agrees with the padding multiple
    cfg = Config()
    assert cfg.train.crop % build_network(cfg.model).multiple == 0


def test_base_preset_is_paper_scale() -> None:
    assert NETWORK_PRESETS["base"]["nf"] == 64
    net = build_network(ModelConfig(preset="base"))
    assert 20_000_000 <= count_parameters(net) <= 150_000_000
    frozen = count_parameters(net, trainable_only=False)
    assert frozen == count_parameters(net)


def test_stem_stride_keeps_pixels_and_cuts_compute() -> None:
    """Space-to-depth at the input: any size in, same size out, each output pixel its own
    value, the prior at init on every occupancy sub-pixel, a quarter of the FLOPs."""
    from torch.utils.flop_counter import FlopCounterMode

    full = ConditionalUNet(**SMALL, occupancy_head=True)
    strided = ConditionalUNet(**SMALL, occupancy_head=True, stem_stride=2)
    assert strided.multiple == 2 * full.multiple
    x_t, mu, t = _cond(37, 50)
    with torch.no_grad():
        out = strided(x_t, mu, t)
    assert out.shape == (2, 2, 37, 50)
    assert torch.allclose(torch.sigmoid(out[:, 1]), torch.full((2, 37, 50), 0.0474), atol=1e-3)
    _randomise_head(strided).eval()
    with torch.no_grad():
        out = strided(x_t, mu, t)
    # a 2 x 2 block's four pixels differ: the output is not a nearest-upsampled half image
    assert (out[:, 0, 0:2, 0:2].std(dim=(-1, -2)) > 0).all()
    flops = []
    for net in (full, strided):
        with torch.no_grad(), FlopCounterMode(display=False) as counter:
            net(*_cond(64, 64))
        flops.append(counter.get_total_flops())
    assert flops[1] < 0.35 * flops[0]
    cfg = ModelConfig(preset="custom", **SMALL, stem_stride=2)
    cfg.validate()
    assert build_network(cfg).multiple == cfg.multiple == 2 * 2 ** (len(SMALL["ch_mult"]) - 1)
    torch.jit.script(strided)  # deployable


def test_occupancy_base_starts_as_the_dilation() -> None:
    """``occupancy_base``: at init the occupancy is the k x k dilation of the radar's occupied
    pixels (p = 1/2 inside, the prior outside), in eager and frozen TorchScript alike."""
    net = ConditionalUNet(**SMALL, occupancy_head=True, occupancy_base=5).eval()
    mu = torch.zeros(1, 1, 32, 32)
    mu[0, 0, 10, 20] = 0.4
    x_t = torch.zeros_like(mu)
    t = torch.tensor([50])
    with torch.no_grad():
        p = torch.sigmoid(net(x_t, mu, t)[0, 1])
    inside = torch.zeros(32, 32, dtype=torch.bool)
    inside[8:13, 18:23] = True
    assert torch.allclose(p[inside], torch.full_like(p[inside], 0.5))
    assert torch.allclose(p[~inside], torch.full_like(p[~inside], 0.0474), atol=1e-3)
    frozen = torch.jit.freeze(torch.jit.script(net))
    with torch.no_grad():
        assert torch.allclose(torch.sigmoid(frozen(x_t, mu, t)[0, 1]), p)
    with pytest.raises(Exception, match="occupancy_base"):
        ModelConfig(occupancy_head=True, occupancy_base=4).validate()
    with pytest.raises(Exception, match="occupancy_base"):
        ModelConfig(occupancy_head=False, occupancy_base=5).validate()
