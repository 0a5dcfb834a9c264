"""Training checkpoints -> networks and exported models."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

from radar_diffusion_ros.config import Config, ModelConfig
from radar_diffusion_ros.errors import ModelError
from radar_diffusion_ros.runtime.export import load_checkpoint_network

__all__ = ["EXPORT_FORMATS", "export_checkpoint", "load_checkpoint_network"]


EXPORT_FORMATS = ("torchscript", "onnx")


def added_channels(base: ModelConfig, model: ModelConfig) -> bool | None:
    """Whether ``model`` takes ``base``'s input channels plus more after them (True), the same
    ones (False), or others (None: its first layer's weights cannot come from ``base``)."""
    names, base_names = model.input_channels, base.input_channels
    if names == base_names:
        return False
    return True if names[: len(base_names)] == base_names else None


def adapted_state(
    saved: dict[str, torch.Tensor], net: torch.nn.Module
) -> tuple[dict[str, torch.Tensor], dict[str, int]]:
    """``saved`` weights for ``net``: its first layer may take more input channels (the new
    input columns start at zero, so it computes what the saved network computed) and it may
    lack modules ``saved`` has (attention). Also returns, for each weight that grew, its
    first new input column."""
    out, grew = {}, {}
    for key, new in net.state_dict().items():
        old = saved[key]
        if old.shape != new.shape:
            grown = torch.zeros_like(new)
            grown[:, : old.shape[1]] = old
            grew[key] = int(old.shape[1])
            old = grown
        out[key] = old
    return out, grew


def export_checkpoint(
    checkpoint: str | Path,
    output: str | Path,
    ema: bool = True,
    inference: dict[str, Any] | None = None,
    format: str = "torchscript",
) -> tuple[Path, dict[str, Any]]:
    """Export a checkpoint; ``inference`` overrides the embedded run-time defaults (the
    steps, threshold and sampler chosen by measurement after training). ``format`` is
    ``torchscript`` (frozen, :func:`~radar_diffusion_ros.runtime.export.export_model`) or
    ``onnx`` (:func:`~radar_diffusion_ros.runtime.export_onnx.export_onnx_model`, needs the
    ``onnx`` extra)."""
    from radar_diffusion_ros.core.networks import count_parameters
    from radar_diffusion_ros.runtime.export import export_model

    if format not in EXPORT_FORMATS:
        raise ModelError(f"export format {format!r} unknown; valid: {', '.join(EXPORT_FORMATS)}")
    net, cfg, state = load_checkpoint_network(checkpoint, ema=ema)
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
    if format == "onnx":
        from radar_diffusion_ros.runtime.export_onnx import export_onnx_model

        return export_onnx_model(net, cfg, output, meta=meta), meta
    return export_model(net, cfg, output, meta=meta), meta
