"""The eager network of an exported model, for the benchmark's eager and channels_last variants.

``export_model`` freezes the TorchScript file, so it has no state_dict: its weights are graph
constants. ``eager_network_from_script`` maps them back onto ``build_network(config)``'s
parameters (checked by kind, shape and output). Exporting the state_dict alongside the frozen
graph would make this a plain ``load_state_dict``; it is not done so that the models already
shipped, which lack it, keep working with one code path.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from radar_diffusion_ros.config import ModelConfig
from radar_diffusion_ros.errors import ModelError
from radar_diffusion_ros.runtime.export import LoadedModel, load_model

__all__ = ["eager_network_from_script", "load_with_eager"]

_PARAM_OPS = {
    nn.Conv2d: "aten::conv2d",
    nn.Linear: "aten::linear",
    nn.GroupNorm: "aten::group_norm",
}


def _graph_parameters(graph: torch.Graph) -> list[tuple[str, Tensor, Tensor | None]]:
    """(op, weight, bias) of every conv/linear/group_norm of a frozen graph, in program order."""
    found: list[tuple[str, Tensor, Tensor | None]] = []

    def walk(block: Any) -> None:
        for node in block.nodes():
            kind = node.kind()
            if kind in _PARAM_OPS.values():
                inputs = list(node.inputs())
                w, b = (inputs[2], inputs[3]) if kind == "aten::group_norm" else inputs[1:3]
                if w.node().kind() != "prim::Constant" or b.node().kind() != "prim::Constant":
                    raise ModelError(f"{kind} with non-constant weights: not a frozen model")
                found.append((kind, w.toIValue(), b.toIValue()))
            for sub in node.blocks():
                walk(sub)

    walk(graph)
    return found


def eager_network_from_script(
    module: torch.jit.ScriptModule, model_cfg: ModelConfig, check_size: int = 64
) -> nn.Module:
    """The eager network of a *frozen* TorchScript model (``export_model`` freezes, so the
    file has no state_dict: its weights are graph constants).

    ``build_network(model_cfg)`` is run once with hooks to get the order its Conv2d, Linear
    and GroupNorm modules execute in; that order matches the frozen graph's program order,
    so the constants map onto parameters one to one (kinds and shapes are checked). The
    rebuilt network must reproduce the TorchScript output, or this raises ModelError.
    """
    from radar_diffusion_ros.core.networks import build_network

    net = build_network(model_cfg).eval()
    names = {mod: name for name, mod in net.named_modules()}
    calls: list[nn.Module] = []
    hooks = [
        m.register_forward_hook(lambda mod, _i, _o: calls.append(mod))
        for m in net.modules()
        if type(m) in _PARAM_OPS
    ]
    gen = torch.Generator().manual_seed(0)
    size = (1, 1, check_size, check_size)
    cond = (1, 1 + len(model_cfg.input_channels), check_size, check_size)  # mu + extras
    x_t, mu = torch.rand(size, generator=gen), torch.rand(cond, generator=gen)
    args = (mu,) if model_cfg.kind == "radarhd" else (x_t, mu, torch.tensor([37]))
    try:
        with torch.no_grad():
            net(*args)
    finally:
        for h in hooks:
            h.remove()
    ops = _graph_parameters(module.graph)
    if len(ops) != len(calls):
        raise ModelError(
            f"TorchScript graph has {len(ops)} conv/linear/norm ops, the {model_cfg.kind} "
            f"network of its config {len(calls)}: cannot rebuild the eager network"
        )
    state: dict[str, Tensor] = {}
    for mod, (kind, w, b) in zip(calls, ops, strict=True):
        name = names[mod]
        if _PARAM_OPS[type(mod)] != kind or tuple(mod.weight.shape) != tuple(w.shape):
            raise ModelError(f"cannot rebuild the eager network: {name} does not match {kind}")
        state[f"{name}.weight"] = w.detach().clone()
        if b is not None:
            state[f"{name}.bias"] = b.detach().clone()
    try:
        net.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ModelError(f"cannot rebuild the eager network: {exc}") from exc
    with torch.no_grad():
        diff = (net(*args) - module(*args)).abs().max().item()
    if not diff <= 1e-4:
        raise ModelError(f"rebuilt eager network differs from the TorchScript by {diff:.3g}")
    return net.eval()


def load_with_eager(path: Path, device: torch.device) -> tuple[LoadedModel, nn.Module]:
    """(TorchScript model, eager network) from an exported ``.ts`` or a training ``.pt``.
    A ``.ts`` of several networks gives the network that runs once a buffer
    is full at the default mount, as a plain model: one network to time."""
    if path.suffix == ".pt":
        from radar_diffusion_ros.runtime.export import load_checkpoint_network

        eager, cfg, state = load_checkpoint_network(path)
        scripted = torch.jit.freeze(torch.jit.script(copy.deepcopy(eager).eval()))
        meta = {"kind": cfg.model.kind, "step": int(state.get("step", 0)), "weights": "ema"}
        return LoadedModel(module=scripted, config=cfg, meta=meta, path=path), eager
    loaded = load_model(path)
    if loaded.table:  # a full buffer at the default mount
        from radar_diffusion_ros.runtime.network_table import select

        cfg = loaded.config
        loaded = loaded.networks[select(loaded.table, cfg.bev.num_frames, cfg.bev.mount()).network]
    return loaded, eager_network_from_script(loaded.module, loaded.config.model)
