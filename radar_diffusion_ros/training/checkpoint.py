"""Training checkpoints -> networks and exported models."""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import torch

from radar_diffusion_ros.config import Config, ModelConfig
from radar_diffusion_ros.errors import ModelError

__all__ = ["EXPORT_FORMATS", "blend_networks", "export_checkpoint", "load_checkpoint_network"]

EXPORT_FORMATS = ("torchscript", "onnx")


def load_checkpoint_network(
    path: str | Path, ema: bool = True
) -> tuple[torch.nn.Module, Config, dict[str, Any]]:
    """The network of a training checkpoint (EMA weights by default), its config and state."""
    from radar_diffusion_ros.core.networks import build_network

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"checkpoint not found: {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
        cfg = Config.from_dict(state["config"])
    except Exception as exc:
        raise ModelError(f"{path}: not a radar_diffusion training checkpoint ({exc})") from exc
    net = build_network(cfg.model)
    if ema:
        # AveragedModel keeps the averaged network under "module." plus a counter.
        weights = {
            k.removeprefix("module."): v for k, v in state["ema"].items() if k.startswith("module.")
        }
    else:
        weights = state["net"]
    net.load_state_dict(weights)
    return net.eval(), cfg, state


def added_channels(base: ModelConfig, model: ModelConfig) -> bool | None:
    """Whether ``model`` takes ``base``'s input channels plus more after them (True), the same
    ones (False), or others (None: its first layer's weights cannot come from ``base``)."""
    names, base_names = model.input_channels, base.input_channels
    if names == base_names:
        return False
    return True if names[: len(base_names)] == base_names else None


def adapted_state(saved: dict[str, torch.Tensor], net: torch.nn.Module) -> dict[str, torch.Tensor]:
    """``saved`` weights for ``net``: its first layer may take more input channels (the new
    input columns start at zero, so it computes what the saved network computed) and it may
    lack modules ``saved`` has (attention)."""
    out = {}
    for key, new in net.state_dict().items():
        old = saved[key]
        if old.shape != new.shape:
            grown = torch.zeros_like(new)
            grown[:, : old.shape[1]] = old
            old = grown
        out[key] = old
    return out


def blend_networks(tuned: torch.nn.Module, base: torch.nn.Module, weight: float) -> torch.nn.Module:
    """``tuned`` with every floating-point weight set to ``weight * tuned + (1 - weight) *
    base``: a weight-space ensemble of a fine-tuned network and the one it started from
    (WiSE-FT, Wortsman et al., CVPR 2022). Fine-tuning towards one domain moves the weights
    away from what served the others; a point on the line between the two keeps part of
    both, at the cost of one network. Both must be the same architecture (same state keys
    and shapes)."""
    if not 0.0 <= weight <= 1.0:
        raise ModelError(f"blend weight must be in [0, 1], got {weight}")
    a, b = tuned.state_dict(), base.state_dict()
    if a.keys() != b.keys() or any(a[k].shape != b[k].shape for k in a):
        raise ModelError("blend: the two networks differ in architecture (weights or shapes)")
    mixed = {
        k: weight * v + (1.0 - weight) * b[k] if v.is_floating_point() else v for k, v in a.items()
    }
    tuned.load_state_dict(mixed)
    return tuned


def export_checkpoint(
    checkpoint: str | Path,
    output: str | Path,
    ema: bool = True,
    inference: dict[str, Any] | None = None,
    format: str = "torchscript",
    blend: tuple[str | Path, float] | None = None,
) -> tuple[Path, dict[str, Any]]:
    """Export a checkpoint; ``inference`` overrides the embedded run-time defaults (the
    steps, threshold and sampler chosen by measurement after training). ``format`` is
    ``torchscript`` (frozen, :func:`~radar_diffusion_ros.export.export_model`) or ``onnx``
    (:func:`~radar_diffusion_ros.export_onnx.export_onnx_model`, needs the ``onnx`` extra).
    ``blend = (BASE, w)`` exports ``w * checkpoint + (1 - w) * BASE`` (:func:`blend_networks`;
    BASE's model section must be the checkpoint's, or the one it was fine-tuned from with
    fewer input channels, which then count with zero weights), recorded in the model's meta."""
    from radar_diffusion_ros.core.networks import build_network, count_parameters
    from radar_diffusion_ros.export import export_model

    if format not in EXPORT_FORMATS:
        raise ModelError(f"export format {format!r} unknown; valid: {', '.join(EXPORT_FORMATS)}")
    net, cfg, state = load_checkpoint_network(checkpoint, ema=ema)
    blend_meta = None
    if blend is not None:
        base_path, weight = blend
        base, base_cfg, base_state = load_checkpoint_network(base_path, ema=ema)
        grown = added_channels(base_cfg.model, cfg.model)
        same = replace(base_cfg.model, input_channels=cfg.model.input_channels) == cfg.model
        if not same or grown is None:
            raise ModelError(f"blend: {base_path} has another model section than {checkpoint}")
        if grown:  # the run started from BASE with zero weights on the added channels
            like = build_network(cfg.model)
            like.load_state_dict(adapted_state(base.state_dict(), like))
            base = like
        net = blend_networks(net, base, float(weight))
        blend_meta = {
            "base": Path(base_path).name,
            "base_step": int(base_state["step"]),
            "weight": float(weight),
        }
    if cfg.model.kind == "radarhd":  # one pass: its only valid step count
        inference = {**(inference or {}), "steps": 1}
    if inference:
        cfg = Config.from_dict(
            {**cfg.to_dict(), "inference": {**asdict(cfg.inference), **inference}}
        )
    meta = {
        "kind": cfg.model.kind,
        "step": int(state["step"]),
        "weights": "ema" if ema else "raw",
        "parameters": count_parameters(net),
        "val": state.get("val", {}),
    }
    if blend_meta is not None:
        meta["blend"] = blend_meta
        meta["val"] = {}  # the run's in-training validation is not this network's
    if format == "onnx":
        from radar_diffusion_ros.export_onnx import export_onnx_model

        return export_onnx_model(net, cfg, output, meta=meta), meta
    return export_model(net, cfg, output, meta=meta), meta
