"""TorchScript model files that describe themselves.

An exported file is a frozen TorchScript network plus two extra files inside the archive:
``radar_diffusion/config.json`` (the whole :class:`Config`) and ``radar_diffusion/meta.json``
(format version, model kind, training step). Loading validates both, so a wrong, corrupt or
mismatched file fails with one clear message instead of producing nonsense.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from radar_diffusion_ros.config import BEVConfig, Config
from radar_diffusion_ros.errors import ConfigError, ModelError
from radar_diffusion_ros.io_utils import atomic_path

__all__ = [
    "CONFIG_KEY",
    "FORMAT_VERSION",
    "META_KEY",
    "LoadedModel",
    "export_model",
    "load_checkpoint_network",
    "load_model",
    "validate_embedded",
]

FORMAT_VERSION = 1
_CONFIG = CONFIG_KEY = "radar_diffusion/config.json"
_META = META_KEY = "radar_diffusion/meta.json"


@dataclass(frozen=True)
class LoadedModel:
    """A loaded network and the configuration it was trained with."""

    module: torch.jit.ScriptModule
    config: Config
    meta: dict[str, Any]
    path: Path


def export_model(
    net: torch.nn.Module,
    config: Config,
    path: str | Path,
    meta: dict[str, Any] | None = None,
    freeze: bool = True,
) -> Path:
    """Script (and freeze) ``net`` in eval mode and write it atomically with its config.

    Weights are stored channels_last: oneDNN's convolutions then skip a layout reorder on
    every call (``radar-diffusion benchmark`` measured ~5 % per step on this CPU in bf16).
    """
    path = Path(path)
    net = copy.deepcopy(net).eval().to(memory_format=torch.channels_last)
    try:
        scripted = torch.jit.script(net)
        if freeze:
            scripted = torch.jit.freeze(scripted)
    except Exception as exc:  # TorchScript raises many types; all mean the same here
        raise ModelError(f"cannot export {type(net).__name__} to TorchScript: {exc}") from exc
    info = {"format_version": FORMAT_VERSION, "kind": config.model.kind, **(meta or {})}
    extra = {_CONFIG: config.to_json(), _META: json.dumps(info, sort_keys=True)}
    with atomic_path(path) as tmp:
        torch.jit.save(scripted, str(tmp), _extra_files=extra)
    return path


def load_model(
    path: str | Path,
    device: str | torch.device = "cpu",
    expect_kind: str | None = None,
    expect_bev: BEVConfig | None = None,
) -> LoadedModel:
    """Load an exported model; raise :class:`ModelError` with the reason when it is unusable."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    extra = {_CONFIG: "", _META: ""}
    try:
        module = torch.jit.load(str(path), map_location=device, _extra_files=extra)
    except Exception as exc:
        raise ModelError(
            f"{path}: not a readable TorchScript model ({exc.__class__.__name__})"
        ) from exc
    if not extra[_CONFIG] or not extra[_META]:
        raise ModelError(f"{path}: TorchScript file without an embedded radar_diffusion config")
    config, meta = validate_embedded(path, extra[_CONFIG], extra[_META], expect_kind, expect_bev)
    return LoadedModel(module=module.eval(), config=config, meta=meta, path=path)


def validate_embedded(
    path: Path,
    config_json: str,
    meta_json: str,
    expect_kind: str | None = None,
    expect_bev: BEVConfig | None = None,
) -> tuple[Config, dict[str, Any]]:
    """The embedded (config, meta) of a model file, checked as :func:`load_model` checks
    them (also used for the ONNX files of :mod:`radar_diffusion_ros.runtime.export_onnx`)."""
    try:
        meta = json.loads(meta_json)
        config = Config.from_json(config_json)
    except (json.JSONDecodeError, ConfigError) as exc:
        raise ModelError(f"{path}: embedded config is invalid: {exc}") from exc
    if not isinstance(meta, dict):
        raise ModelError(f"{path}: embedded meta is not a JSON object")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ModelError(
            f"{path}: model format {meta.get('format_version')} is not supported "
            f"(this version reads {FORMAT_VERSION})"
        )
    if expect_kind is not None and config.model.kind != expect_kind:
        raise ModelError(f"{path}: a {config.model.kind!r} model, expected {expect_kind!r}")
    if expect_bev is not None and config.bev != expect_bev:
        raise ModelError(
            f"{path}: model BEV geometry {config.bev} does not match the requested {expect_bev}"
        )
    return config, meta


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
