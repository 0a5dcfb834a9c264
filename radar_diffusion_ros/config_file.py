"""YAML config files: ``load_config(path, overrides)`` -> a validated :class:`Config`.

A file may start from another: ``extends: other.yaml`` (relative to the file) takes that
file's settings and lays its own over them. Sections merge key by key; any other value,
a list included, replaces the base's whole. What is validated, trained and embedded in
checkpoints and model files is the merged config, so a model file still describes itself.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.errors import ConfigError

__all__ = ["load_config"]


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Config:
    """Load a YAML config file (or the defaults), apply dotted ``overrides``, validate."""
    data: dict[str, Any] = {} if path is None else _read(Path(path), ())
    for dotted, value in (overrides or {}).items():
        node = data
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {dotted}: {key} is not a section")
        node[leaf] = value
    try:
        return Config.from_dict(data)
    except ConfigError as exc:
        where = f"{path}: " if path is not None else ""
        raise ConfigError(f"{where}{exc}") from None


def _read(p: Path, chain: tuple[Path, ...]) -> dict[str, Any]:
    """The file's mapping with its ``extends`` chain resolved (``chain``: the files below it)."""
    import yaml

    if not p.is_file():
        below = f" (extended by {chain[-1]})" if chain else ""
        raise ConfigError(f"config file not found: {p}{below}")
    if p.resolve() in (c.resolve() for c in chain):
        loop = " -> ".join(str(c) for c in (*chain, p))
        raise ConfigError(f"config files extend each other in a loop: {loop}")
    try:
        loaded = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from exc
    if loaded is not None and not isinstance(loaded, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(loaded).__name__}")
    data = dict(loaded or {})
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{p}: extends: expected the file name of a config, got {base!r}")
    return _merge(_read(p.parent / base, (*chain, p)), data)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` laid over ``base``: mappings merge key by key, anything else replaces."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out
