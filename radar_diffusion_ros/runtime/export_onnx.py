"""ONNX model files that describe themselves, like the TorchScript ones of :mod:`.export`.

An exported file is the network as an ONNX graph (opset 18) with the same two documents as
the TorchScript archive in its ``metadata_props``: ``radar_diffusion/config.json`` (the whole
:class:`Config`) and ``radar_diffusion/meta.json`` (format version, kind, step, ...; here
also ``"format": "onnx"``, the input names and ``multiple``). :func:`load_onnx_model`
validates both exactly as :func:`~radar_diffusion_ros.runtime.export.load_model` does.

Graph signature (all float32, ``B``, ``H``, ``W`` dynamic):

- diffusion: ``x_t (B, C, H, W)``, ``mu (B, C, H, W)``, ``t (B,)`` -> ``out (B, C', H, W)``
  (``C' = C + 1`` with ``model.occupancy_head``: the last channel is the occupancy logit);
- radarhd: ``mu (B, C, H, W)`` -> ``out (B, 2, H, W)``.

``H`` and ``W`` must be multiples of ``meta["multiple"]`` (``2**depth``): the networks pad
other sizes with a shape-dependent branch that a traced graph cannot keep, so the graph is
traced on an unpadded size and :mod:`radar_diffusion_ros.runtime.backends` pads the inputs before
the call and crops the output after it (the same reflect/replicate padding, so results are
the same as the TorchScript module's at any size). ``t`` is a float (B,) vector: the
backends convert an integer or one-element ``t`` (the network itself only uses ``t.float()``).

The graph is the network in an export form with the same maths (checked against the network
at export): OpenVINO's CPU plugin runs the convolutions channels-last (NHWC) and has to
reorder a tensor to planar and back around every reshape that splits its channels. So
GroupNorm is exported as 4-D reductions and broadcasts (:class:`ChannelsLastGroupNorm`), not
as the exporter's reshape to ``(B, groups, -1)`` + InstanceNormalization (in OpenVINO's
profile those reorders cost about as much as the convolutions), and the linear attention
works on ``(B, H*W, C)`` tokens, the NHWC memory order itself (:class:`TokenLinearAttention`).

Needs the optional ``onnx`` package (``pip install radar_diffusion_ros[fast]``).
"""

from __future__ import annotations

import copy
import io
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from radar_diffusion_ros.config import BEVConfig, Config
from radar_diffusion_ros.core.networks import LinearAttention
from radar_diffusion_ros.errors import ModelError
from radar_diffusion_ros.io_utils import atomic_path
from radar_diffusion_ros.runtime.export import (
    CONFIG_KEY,
    FORMAT_VERSION,
    META_KEY,
    validate_embedded,
)

__all__ = [
    "OPSET",
    "ChannelsLastGroupNorm",
    "OnnxModel",
    "TokenLinearAttention",
    "export_onnx_model",
    "input_names",
    "load_onnx_model",
    "network_multiple",
]

OPSET = 18


@dataclass(frozen=True)
class OnnxModel:
    """A validated ONNX model file: its serialised graph and the config it was trained with."""

    path: Path
    config: Config
    meta: dict[str, Any]
    data: bytes  # the file's bytes, ready for onnxruntime / OpenVINO

    @property
    def multiple(self) -> int:
        return int(self.meta.get("multiple", 1))

    @property
    def inputs(self) -> list[str]:
        return list(self.meta.get("inputs", input_names(self.config.model.kind)))


class ChannelsLastGroupNorm(nn.Module):
    """``nn.GroupNorm`` as per-channel spatial means, a mean over each group's channels of
    those (tiny (B, C, 1, 1) tensors) and broadcasts: the big tensor is only ever reduced
    over H, W or combined element-wise, which a channels-last runtime does in place."""

    def __init__(self, norm: nn.GroupNorm) -> None:
        super().__init__()
        self.groups, self.eps = norm.num_groups, norm.eps
        self.weight = norm.weight  # the module's own parameters (None without affine)
        self.bias = norm.bias

    def _group_mean(self, t: torch.Tensor) -> torch.Tensor:
        """(B, C, 1, 1) per-channel values -> each group's mean, broadcast to its channels."""
        b, c = t.shape[0], t.shape[1]
        g = t.reshape(b, self.groups, c // self.groups).mean(-1, keepdim=True)
        return g.expand(b, self.groups, c // self.groups).reshape(b, c, 1, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mean = self._group_mean(x.mean(dim=(2, 3), keepdim=True))
        d = x - mean
        scale = torch.rsqrt(self._group_mean((d * d).mean(dim=(2, 3), keepdim=True)) + self.eps)
        if self.weight is not None:
            scale = scale * self.weight[None, :, None, None]
        # One multiply-add on the big tensor with per-channel (B, C, 1, 1) factors: a single
        # rounding under bf16 inference, as a fused normalisation kernel would do.
        shift = -mean * scale
        if self.bias is not None:
            shift = shift + self.bias[None, :, None, None]
        return x * scale + shift


class TokenLinearAttention(nn.Module):
    """:class:`~radar_diffusion_ros.core.networks.LinearAttention` on ``(B, H*W, C)`` tokens.

    The per-head contexts ``k_h v_h^T`` are the diagonal blocks of one ``(C, C)`` product
    (the rest masked to zero), applied to the queries as one matmul; the key softmax over
    positions is spatial reductions of the 4-D tensor; q, k and v are three 1x1 convs (the
    rows of the module's qkv weight) instead of one conv and a split.
    """

    def __init__(self, attn: LinearAttention) -> None:
        super().__init__()
        self.heads, self.dim_head, self.scale = attn.heads, attn.dim_head, attn.scale
        self.norm, self.out = attn.norm, attn.out
        self.q, self.k, self.v = (_conv1x1(w) for w in attn.qkv.weight.detach().chunk(3, dim=0))
        block = torch.ones(self.dim_head, self.dim_head)
        self.register_buffer("heads_mask", torch.block_diag(*[block] * self.heads))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, h, w = x.shape[0], x.shape[2], x.shape[3]
        hidden = self.heads * self.dim_head
        n = self.norm(x)

        def tokens(t: torch.Tensor) -> torch.Tensor:
            return t.permute(0, 2, 3, 1).reshape(b, h * w, hidden)

        k = self.k(n)
        k = torch.exp(k - k.amax(dim=(2, 3), keepdim=True))
        k = k / k.sum(dim=(2, 3), keepdim=True)  # softmax over the positions
        q = tokens(self.q(n)).reshape(b, h * w, self.heads, self.dim_head).softmax(dim=-1)
        q = q.reshape(b, h * w, hidden) * self.scale
        context = torch.matmul(tokens(k).transpose(1, 2), tokens(self.v(n))) * self.heads_mask
        y = torch.matmul(q, context).reshape(b, h, w, hidden).permute(0, 3, 1, 2)
        return x + self.out(y)


def _conv1x1(weight: torch.Tensor) -> nn.Conv2d:
    conv = nn.Conv2d(weight.shape[1], weight.shape[0], 1, bias=False)
    with torch.no_grad():
        conv.weight.copy_(weight)
    return conv


def _export_form(net: nn.Module) -> nn.Module:
    """A copy of ``net`` in its export form (the same maths): every LinearAttention a
    :class:`TokenLinearAttention`, then every GroupNorm (those the new attention modules
    took over included) a :class:`ChannelsLastGroupNorm`."""
    net = copy.deepcopy(net)
    _replace_modules(net, LinearAttention, TokenLinearAttention)
    _replace_modules(net, nn.GroupNorm, ChannelsLastGroupNorm)
    return net


def _replace_modules(net: nn.Module, kind: type, make: Any) -> None:
    """Replace every ``kind`` submodule of ``net`` by ``make(module)``, in place."""
    for parent in list(net.modules()):
        for name, child in list(parent.named_children()):
            if isinstance(child, kind):
                setattr(parent, name, make(child))


def input_names(kind: str) -> list[str]:
    """Graph input names of a model kind, in call order."""
    return ["mu"] if kind == "radarhd" else ["x_t", "mu", "t"]


def network_multiple(net: torch.nn.Module) -> int:
    """The size multiple a network pads its inputs to (``2**depth``)."""
    return int(getattr(net, "multiple", 1))


def _require_onnx() -> Any:
    try:
        import onnx
    except ImportError as exc:
        raise ModelError(
            "ONNX export/loading needs the 'onnx' package: pip install 'radar_diffusion_ros[fast]'"
        ) from exc
    return onnx


def _write_file(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (a module-level seam, so tests can fail it half-way)."""
    with open(path, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _trace_inputs(
    kind: str, channels: int, multiple: int, extra: int = 0
) -> tuple[torch.Tensor, ...]:
    """Batch 2 (so no batch-1 special case is traced), a size that needs no padding."""
    size = max(64, 2 * multiple)
    size += (-size) % multiple
    gen = torch.Generator().manual_seed(0)
    mu = torch.rand(2, channels + extra, size, size, generator=gen)
    if kind == "radarhd":
        return (mu,)
    x_t = torch.rand(2, channels, size, size, generator=gen)
    return (x_t, mu, torch.tensor([37.0, 81.0]))


def _onnx_bytes(net: torch.nn.Module, kind: str, channels: int, extra: int = 0) -> bytes:
    multiple = network_multiple(net)
    args = _trace_inputs(kind, channels, multiple, extra)
    names = input_names(kind)
    image = {0: "batch", 2: "height", 3: "width"}
    axes: dict[str, dict[int, str]] = {n: dict(image) for n in names if n != "t"}
    if "t" in names:
        axes["t"] = {0: "batch"}
    axes["out"] = dict(image)
    buf = io.BytesIO()
    try:
        with warnings.catch_warnings(), torch.no_grad():
            warnings.simplefilter("ignore")  # TracerWarnings about shape branches: see above
            torch.onnx.export(
                net,
                args,
                buf,
                dynamo=False,
                input_names=names,
                output_names=["out"],
                dynamic_axes=axes,
                opset_version=OPSET,
                do_constant_folding=False,  # the runtimes fold; the exporter's folding
                # dropped an initializer still in use (the per-channel norm factors)
            )
    except Exception as exc:  # the exporter raises many types; all mean the same here
        raise ModelError(f"cannot export {type(net).__name__} to ONNX: {exc}") from exc
    return buf.getvalue()


def _check_against_torch(
    data: bytes, net: torch.nn.Module, kind: str, channels: int, extra: int = 0
) -> None:
    """Run the graph with onnxruntime (when installed) at another batch and size than the
    traced one and compare with the network; a silent mis-export must not be written."""
    try:
        import onnxruntime as ort
    except ImportError:
        return
    multiple = network_multiple(net)
    gen = torch.Generator().manual_seed(1)
    h, w = 3 * multiple, 5 * multiple
    mu = torch.rand(3, channels + extra, h, w, generator=gen)
    args: tuple[torch.Tensor, ...] = (mu,)
    if kind != "radarhd":
        args = (torch.rand(3, channels, h, w, generator=gen), mu, torch.tensor([0.0, 5.0, 99.0]))
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])
    feed = {n: a.numpy() for n, a in zip(input_names(kind), args, strict=True)}
    got = torch.from_numpy(sess.run(None, feed)[0])
    with torch.no_grad():
        want = net(*args).float()
    diff = (got - want).abs().max().item() if got.shape == want.shape else float("inf")
    if not diff <= 1e-3:
        raise ModelError(f"ONNX export differs from the network by {diff:.3g}")


def export_onnx_model(
    net: torch.nn.Module,
    config: Config,
    path: str | Path,
    meta: dict[str, Any] | None = None,
) -> Path:
    """Export ``net`` (eval mode, fp32) to ONNX with its config, written atomically: a temp
    file next to ``path`` renamed over it on success; nothing is left behind on failure."""
    onnx = _require_onnx()
    path = Path(path)
    kind = config.model.kind
    channels = 1  # the networks' default in_channels; build_network uses it
    extra = len(config.model.input_channels)  # mu carries the model's extra input channels
    net = copy.deepcopy(net).float().eval()
    data = _onnx_bytes(_export_form(net), kind, channels, extra)
    _check_against_torch(data, net, kind, channels, extra)
    info = {
        "format_version": FORMAT_VERSION,
        "kind": kind,
        **(meta or {}),
        "format": "onnx",
        "opset": OPSET,
        "inputs": input_names(kind),
        "multiple": network_multiple(net),
    }
    model = onnx.load_model_from_string(data)
    for key, value in (
        (CONFIG_KEY, config.to_json()),
        (META_KEY, json.dumps(info, sort_keys=True)),
    ):
        prop = model.metadata_props.add()
        prop.key, prop.value = key, value
    model.producer_name = "radar_diffusion_ros"
    data = model.SerializeToString()
    with atomic_path(path) as tmp:
        _write_file(tmp, data)
    return path


def load_onnx_model(
    path: str | Path,
    expect_kind: str | None = None,
    expect_bev: BEVConfig | None = None,
) -> OnnxModel:
    """Load and validate an exported ONNX model; :class:`ModelError` with the reason when it
    is unusable (missing, not ONNX, no or invalid embedded config, wrong kind or BEV)."""
    onnx = _require_onnx()
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    data = path.read_bytes()
    try:
        model = onnx.load_model_from_string(data)
        onnx.checker.check_model(model)
    except Exception as exc:  # protobuf DecodeError, checker errors, ...
        raise ModelError(f"{path}: not a readable ONNX model ({exc.__class__.__name__})") from exc
    props = {p.key: p.value for p in model.metadata_props}
    if not props.get(CONFIG_KEY) or not props.get(META_KEY):
        raise ModelError(f"{path}: ONNX file without an embedded radar_diffusion config")
    config, meta = validate_embedded(
        path, props[CONFIG_KEY], props[META_KEY], expect_kind, expect_bev
    )
    if config.inference.routed:  # one graph per file: routes live in .ts files
        raise ModelError(
            f"{path}: inference.route_from_* needs a second network, which ONNX files "
            "do not carry; route TorchScript files (`radar-diffusion route`)"
        )
    graph_inputs = [i.name for i in model.graph.input]
    if graph_inputs != input_names(config.model.kind):
        raise ModelError(
            f"{path}: graph inputs {graph_inputs} do not fit a {config.model.kind!r} model "
            f"(expected {input_names(config.model.kind)})"
        )
    return OnnxModel(path=path, config=config, meta=meta, data=data)
