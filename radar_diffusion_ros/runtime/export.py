"""TorchScript model files that describe themselves.

An exported file is a frozen TorchScript network plus two extra files inside the archive:
``radar_diffusion/config.json`` (the whole :class:`Config`) and ``radar_diffusion/meta.json``
(format version, model kind, training step). Loading validates both, so a wrong, corrupt or
mismatched file fails with one clear message instead of producing nonsense.

A routed file (:func:`route_models`, ``inference.route_from_frames``) carries a second such
file whole, ``radar_diffusion/full_buffer.ts``: the network for full buffers (with
``inference.route_from_mount``, also for high mounts, and then maybe routed by frames
itself), with its own config. Its outer network, config and weights stay those of the base
model, so a reader that knows no routes still loads the base model as it was.
"""

from __future__ import annotations

import copy
import dataclasses
import io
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
    "FULL_BUFFER_KEY",
    "META_KEY",
    "LoadedModel",
    "check_route",
    "export_model",
    "load_checkpoint_network",
    "load_model",
    "route_models",
    "validate_embedded",
]

FORMAT_VERSION = 1
_CONFIG = CONFIG_KEY = "radar_diffusion/config.json"
_META = META_KEY = "radar_diffusion/meta.json"
_FULL = FULL_BUFFER_KEY = "radar_diffusion/full_buffer.ts"


@dataclass(frozen=True)
class LoadedModel:
    """A loaded network and the configuration it was trained with; ``full_buffer``: the
    network a routed file runs from ``config.inference.route_from_frames`` frames on (and
    from ``route_from_mount`` m up); ``part``: which network of the file at ``path`` this is
    ("" the outer one, "full_buffer", "full_buffer.full_buffer")."""

    module: torch.jit.ScriptModule
    config: Config
    meta: dict[str, Any]
    path: Path
    full_buffer: LoadedModel | None = None
    part: str = ""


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
    return _load_tree(path, str(path), device, expect_kind, expect_bev, "")


def _load_tree(
    path: Path,
    source: str | io.BytesIO,
    device: str | torch.device,
    expect_kind: str | None,
    expect_bev: BEVConfig | None,
    part: str,
) -> LoadedModel:
    """One network of the file at ``path`` (read from ``source``; ``part`` names it) with
    the routed network it carries, if any (a mount route's may itself be routed by frames:
    :func:`check_route`)."""
    extra = {_CONFIG: "", _META: "", _FULL: ""}
    try:
        module = torch.jit.load(source, map_location=device, _extra_files=extra)
    except Exception as exc:
        raise ModelError(
            f"{path}: not a readable TorchScript model ({exc.__class__.__name__})"
        ) from exc
    if not extra[_CONFIG] or not extra[_META]:
        raise ModelError(f"{path}: TorchScript file without an embedded radar_diffusion config")
    config, meta = validate_embedded(path, extra[_CONFIG], extra[_META], expect_kind, expect_bev)
    model = LoadedModel(module=module.eval(), config=config, meta=meta, path=path, part=part)
    full = bytes(extra[_FULL])
    inf = config.inference
    if not inf.routed and not full:
        return model
    if not inf.routed or not full:
        has = "a full-buffer network" if full else "no full-buffer network"
        raise ModelError(
            f"{path}: inference.route_from_frames is {inf.route_from_frames} and "
            f"route_from_mount {inf.route_from_mount} but the file has {has} ({_FULL}); "
            "rebuild it with `radar-diffusion route`"
        )
    inner_part = f"{part}.full_buffer" if part else "full_buffer"
    inner = _load_tree(path, io.BytesIO(full), device, expect_kind, expect_bev, inner_part)
    try:
        check_route(model.config, inner.config)
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}") from None
    return dataclasses.replace(model, full_buffer=inner)


def check_route(base: Config, full: Config) -> None:
    """ModelError unless ``full`` can take over from ``base`` (with its route set): the same
    BEV window, SDE, ground handling and model kind (the Enhancer feeds both the same
    rasterised input and sampling settings), and no route of its own, except a route by
    frames under a mount route."""
    for name in ("bev", "sde", "ground"):
        if getattr(base, name) != getattr(full, name):
            raise ModelError(f"the full-buffer network's {name} section differs from the base's")
    if base.model.kind != full.model.kind:
        raise ModelError(
            f"the full-buffer network is a {full.model.kind!r} model, the base a "
            f"{base.model.kind!r} one"
        )
    if full.inference.route_from_mount:
        raise ModelError("the full-buffer network routes by mount again (route_from_mount)")
    if full.inference.route_from_frames and not base.inference.route_from_mount:
        raise ModelError(
            "the full-buffer network routes again (inference.route_from_frames); only a "
            "mount route may carry a file routed by frames"
        )


def route_models(
    base: str | Path,
    full: str | Path,
    out: str | Path,
    from_frames: int | None = None,
    from_mount: float = 0.0,
) -> Path:
    """Write ``out``: the model file ``base`` (network, weights and config as they are)
    carrying the model file ``full`` whole, which runs instead from ``from_frames``
    aggregated radar frames on (``inference.route_from_frames``; None: a full
    ``bev.num_frames`` buffer; 0: never by frames) and, with ``from_mount`` > 0, for every
    radar at least that high (``inference.route_from_mount``; ``full`` may then be routed by
    frames itself). ModelError if ``base`` is routed already, or if they do not fit together
    (:func:`check_route`)."""
    base_model, full_model = load_model(base), load_model(full)
    if base_model.full_buffer is not None:
        raise ModelError(f"{base_model.path}: routed already; the base must be a plain model file")
    if from_frames is None:
        from_frames = base_model.config.bev.num_frames
    inference = dataclasses.replace(
        base_model.config.inference, route_from_frames=from_frames, route_from_mount=from_mount
    )
    if not inference.routed:
        raise ModelError("cannot route: neither a frame count nor a mount to route from")
    config = dataclasses.replace(base_model.config, inference=inference)
    try:
        config.validate()
    except ConfigError as exc:
        raise ModelError(f"cannot route: {exc}") from None
    check_route(config, full_model.config)  # a routed FULL only under a mount route
    meta = {
        **base_model.meta,
        "full_buffer": {
            k: full_model.meta.get(k) for k in ("kind", "step") if k in full_model.meta
        },
    }
    extra = {
        _CONFIG: config.to_json(),
        _META: json.dumps(meta, sort_keys=True),
        _FULL: Path(full).read_bytes(),
    }
    out = Path(out)
    with atomic_path(out) as tmp:
        torch.jit.save(base_model.module, str(tmp), _extra_files=extra)
    return out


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
