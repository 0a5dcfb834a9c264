"""TorchScript model files that describe themselves.

An exported file is a frozen TorchScript network plus two extra files inside the archive:
``radar_diffusion/config.json`` (the whole :class:`Config`) and ``radar_diffusion/meta.json``
(format version, model kind, training step). Loading validates both, so a wrong, corrupt or
mismatched file fails with one clear message instead of producing nonsense.

A file with several networks (:func:`write_networks`) carries each further one as such a
file whole, ``radar_diffusion/network_<k>.ts`` with its own config and operating point, and
the table of which runs for which buffer fill and mount in its meta (``networks``,
:mod:`runtime.network_table`). Its outer network, config and weights are network 0's, so a
reader that knows no tables still loads one network as it was. Files of the earlier nested
layout (``radar_diffusion/full_buffer.ts``, ``inference.route_from_*``) load as the same
table.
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
from radar_diffusion_ros.runtime.network_table import (
    NetworkRoute,
    check_table,
    select,
    table_from_function,
    table_from_json,
    table_from_nested,
    table_to_json,
)

__all__ = [
    "CONFIG_KEY",
    "FORMAT_VERSION",
    "FULL_BUFFER_KEY",
    "MAX_NETWORKS",
    "META_KEY",
    "LoadedModel",
    "check_route",
    "export_model",
    "load_checkpoint_network",
    "load_model",
    "route_models",
    "validate_embedded",
    "write_networks",
]

FORMAT_VERSION = 1
_CONFIG = CONFIG_KEY = "radar_diffusion/config.json"
_META = META_KEY = "radar_diffusion/meta.json"
_FULL = FULL_BUFFER_KEY = "radar_diffusion/full_buffer.ts"  # the earlier nested layout
MAX_NETWORKS = 8
_NETWORK = "radar_diffusion/network_{}.ts"


@dataclass(frozen=True)
class LoadedModel:
    """A loaded network and the configuration it was trained with. A file of several
    networks loads as its network 0 with ``networks`` (all of them, network 0 first, each a
    plain LoadedModel) and ``table`` (which runs where, :mod:`runtime.network_table`);
    ``part``: which network of the file at ``path`` this is ("" the outer one, "1", ...)."""

    module: torch.jit.ScriptModule
    config: Config
    meta: dict[str, Any]
    path: Path
    networks: tuple[LoadedModel, ...] = ()
    table: tuple[NetworkRoute, ...] = ()
    part: str = ""

    def network(self, part: str) -> LoadedModel:
        """The network ``part`` of this file: "" or "0" the outer one, "k" network k (a
        nested file's in the order it nests them)."""
        k = int(part) if part.isdigit() else 0 if part == "" else None
        nets = self.networks or (self,)
        if k is None or not 0 <= k < len(nets):
            raise ModelError(f"{self.path}: no network {part!r} (it has {len(nets)})")
        return nets[k]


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
    """Load an exported model; raise :class:`ModelError` with the reason when it is unusable.
    A file of several networks (or of the earlier nested layout) comes with its ``networks``
    and ``table``, checked: every fill at every mount has a network, and every network shares
    network 0's BEV window, SDE, ground handling and model kind."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    model, extra = _load_one(path, str(path), device, expect_kind, expect_bev, "")
    rows = model.meta.get("networks")
    if rows is not None:  # the flat layout
        table = table_from_json(rows, str(path))
        nets = [model]
        for k in range(1, MAX_NETWORKS):
            if not extra[_NETWORK.format(k)]:
                break
            inner, _ = _load_one(path, io.BytesIO(bytes(extra[_NETWORK.format(k)])), device,
                                 expect_kind, expect_bev, str(k))  # fmt: skip
            nets.append(inner)
        return _with_table(model, nets, table)
    if not model.config.inference.routed and not extra[_FULL]:
        return model
    chain, routes = [model], []
    while True:  # the nested layout: each routed file carries the next one whole
        inf = chain[-1].config.inference
        if not inf.routed:
            break
        full = bytes(extra[_FULL])
        if not full:
            raise ModelError(
                f"{path}: inference.route_from_frames is {inf.route_from_frames} and "
                f"route_from_mount {inf.route_from_mount} but the file has no full-buffer "
                f"network ({_FULL}); rebuild it with `radar-diffusion route`"
            )
        routes.append((inf.route_from_frames, inf.route_from_mount))
        inner, extra = _load_one(path, io.BytesIO(full), device, expect_kind, expect_bev,
                                 str(len(chain)))  # fmt: skip
        chain.append(inner)
    if extra[_FULL]:
        raise ModelError(f"{path}: a full-buffer network ({_FULL}) but no inference.route_from_*")
    table = table_from_nested(routes, model.config.bev.num_frames)
    plain = [dataclasses.replace(m, config=m.config.without_route()) for m in chain]
    return _with_table(plain[0], plain, table)


def _with_table(
    model: LoadedModel, nets: list[LoadedModel], table: tuple[NetworkRoute, ...]
) -> LoadedModel:
    for other in nets[1:]:
        try:
            check_route(nets[0].config, other.config)
        except ModelError as exc:
            raise ModelError(f"{model.path}: network {other.part}: {exc}") from None
    try:
        check_table(table, len(nets), model.config.bev.num_frames)
    except ModelError as exc:
        raise ModelError(f"{model.path}: {exc}") from None
    first = nets[0]
    return dataclasses.replace(first, networks=(first, *nets[1:]), table=table)


def _load_one(
    path: Path,
    source: str | io.BytesIO,
    device: str | torch.device,
    expect_kind: str | None,
    expect_bev: BEVConfig | None,
    part: str,
) -> tuple[LoadedModel, dict[str, Any]]:
    """One network of the file at ``path`` (read from ``source``; ``part`` names it) and the
    extra files beside it (the networks it carries)."""
    extra: dict[str, Any] = {_CONFIG: "", _META: "", _FULL: ""}
    extra.update({_NETWORK.format(k): "" for k in range(1, MAX_NETWORKS)})
    try:
        module = torch.jit.load(source, map_location=device, _extra_files=extra)
    except Exception as exc:
        raise ModelError(
            f"{path}: not a readable TorchScript model ({exc.__class__.__name__})"
        ) from exc
    if not extra[_CONFIG] or not extra[_META]:
        raise ModelError(f"{path}: TorchScript file without an embedded radar_diffusion config")
    config, meta = validate_embedded(path, extra[_CONFIG], extra[_META], expect_kind, expect_bev)
    return LoadedModel(module=module.eval(), config=config, meta=meta, path=path, part=part), extra


def check_route(base: Config, other: Config) -> None:
    """ModelError unless network ``other`` can share a file with ``base``: the same BEV
    window, SDE, ground handling and model kind (the Enhancer feeds every network the same
    rasterised input and sampling settings)."""
    for name in ("bev", "sde", "ground"):
        if getattr(base, name) != getattr(other, name):
            raise ModelError(f"its {name} section differs from network 0's")
    if base.model.kind != other.model.kind:
        raise ModelError(f"it is a {other.model.kind!r} model, network 0 a {base.model.kind!r} one")


def _plain_bytes(model: LoadedModel) -> bytes:
    """``model`` as a plain model file (its module, config and meta), in memory."""
    meta = {k: v for k, v in model.meta.items() if k != "networks"}
    buf = io.BytesIO()
    extra = {
        _CONFIG: model.config.without_route().to_json(),
        _META: json.dumps(meta, sort_keys=True),
    }
    torch.jit.save(model.module, buf, _extra_files=extra)
    return buf.getvalue()


def write_networks(
    networks: list[LoadedModel], table: tuple[NetworkRoute, ...], out: str | Path
) -> Path:
    """Write ``out``: one model file holding ``networks`` (network 0 outside, the others as
    plain model files inside) and ``table``, checked as :func:`load_model` checks it."""
    if not 1 <= len(networks) <= MAX_NETWORKS:
        raise ModelError(f"a model file holds 1..{MAX_NETWORKS} networks, got {len(networks)}")
    if any(m.networks[1:] for m in networks):
        raise ModelError("each network must be one network, not a file of several")
    first = networks[0]
    _with_table(first, list(networks), tuple(table))  # ModelError before anything is written
    meta = {**{k: v for k, v in first.meta.items() if k != "full_buffer"},
            "networks": table_to_json(table)}  # fmt: skip
    extra = {
        _CONFIG: first.config.without_route().to_json(),
        _META: json.dumps(meta, sort_keys=True),
    }
    for k, m in enumerate(networks[1:], start=1):
        extra[_NETWORK.format(k)] = _plain_bytes(m)
    out = Path(out)
    with atomic_path(out) as tmp:
        torch.jit.save(first.module, str(tmp), _extra_files=extra)
    return out


def route_models(
    base: str | Path,
    full: str | Path,
    out: str | Path,
    from_frames: int | None = None,
    from_mount: float = 0.0,
) -> Path:
    """Write ``out``: the networks of ``base`` (one network) and of ``full`` (one, or a file
    of several), the latter running from ``from_frames`` aggregated radar frames on (None: a
    full ``bev.num_frames`` buffer; 0: never by frames) and, with ``from_mount`` > 0, for
    every radar at least that high, where ``full``'s own table then applies. ModelError if
    ``base`` holds several networks, or if they do not fit together."""
    base_model, full_model = load_model(base), load_model(full)
    if base_model.networks[1:]:
        raise ModelError(f"{base_model.path}: several networks already; the base must be one")
    n = base_model.config.bev.num_frames
    if from_frames is None:
        from_frames = n
    if not (from_frames or from_mount):
        raise ModelError("cannot route: neither a frame count nor a mount to route from")
    if from_frames and not 2 <= from_frames <= n:
        raise ModelError(f"cannot route: from_frames must be 0 or 2..{n}, got {from_frames}")
    if from_mount < 0:
        raise ModelError(f"cannot route: from_mount must be >= 0 m, got {from_mount}")
    inner = full_model.networks or (full_model,)
    inner_table = full_model.table or (NetworkRoute(0, (1, n), (0.0, float("inf"))),)
    if full_model.networks[1:] and not from_mount:
        raise ModelError("cannot route: only a mount route may carry a file of several networks")

    def rule(frames: int, mount: float) -> tuple[int, str, bool]:
        if (0 < from_frames <= frames) or (0 < from_mount <= mount):
            row = select(inner_table, frames, mount)  # FULL's own row, name and feed
            return 1 + row.network, row.name, row.newest
        return 0, "", False

    cuts = [from_mount, *(m for r in inner_table for m in r.mount if 0 < m < float("inf"))]
    table = table_from_function(rule, n, [c for c in cuts if c > 0])
    return write_networks([base_model, *inner], table, out)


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
