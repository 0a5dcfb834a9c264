"""Inference backends: one network callable, several runtimes.

Every backend is a :class:`Backend` (an ``nn.Module`` without parameters, so it drops in
where the loaded TorchScript module goes: ``Enhancer.net``, ``generate(net, ...)``) with the
signature and output of the TorchScript module:

- diffusion: ``backend(x_t, mu, t) -> Tensor`` with ``x_t``, ``mu`` (B, C, H, W) and ``t``
  a (B,), (1,) or scalar step, integer or float;
- radarhd: ``backend(mu) -> Tensor``;

the output is a float32 CPU tensor (B, C', H, W) as the module returns it. Each backend
runs at a fixed number of threads (``threads``), so comparisons are fair; each decides its
own precision (a bf16 backend runs bf16 even without an outer autocast, an fp32 backend
disables an outer one).

========================  =================================================================
name                      what runs
========================  =================================================================
``eager``                 the eager ``nn.Module`` (rebuilt from the model), fp32: reference
``eager-bf16``            the same under bf16 autocast
``torchscript``           the TorchScript module as loaded, fp32
``torchscript-bf16``      the same under bf16 autocast (asked for by name on a CPU; the
                          default on a CUDA device with bf16)
``compile``               ``torch.compile`` (inductor, weight freezing) of the eager network
``compile-bf16``          the same under bf16 autocast
``ort``                   onnxruntime CPU, fp32, all graph optimisations
``ort-int8``              onnxruntime, static int8 (QDQ, per-channel weights; 7-bit weights
                          without VNNI), calibrated on inputs the caller gives
``openvino``              OpenVINO CPU, ``INFERENCE_PRECISION_HINT`` f32
``openvino-bf16``         OpenVINO CPU, bf16 inference precision (by name: 1.2-3x faster
                          than f32 on AMX / AVX512-BF16, outside the benchmark's tolerance)
``openvino-int8``         OpenVINO CPU after NNCF post-training int8 quantisation (needs
                          ``nncf`` and calibration inputs)
========================  =================================================================

The ONNX-based backends (``ort*``, ``openvino*``) need the optional extra ``fast``
(``onnx``, ``onnxruntime``, ``openvino``); they run on CPU only. They take the graph of
:mod:`radar_diffusion_ros.runtime.export_onnx` (for a TorchScript model: exported once and
cached by the file's content, :func:`onnx_cache_path`), pad inputs to the network's size
multiple like the network does, and crop the output. OpenVINO compiles the graph for each
new input shape (static shapes are faster than dynamic ones in its CPU plugin) and keeps
the last few compiled models.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.generate import with_extra_channels
from radar_diffusion_ros.errors import InputError, ModelError
from radar_diffusion_ros.io_utils import atomic_write_bytes
from radar_diffusion_ros.machine import bf16_inference, cpu_capabilities
from radar_diffusion_ros.runtime.backend_base import (
    Backend,
    CompiledBackend,
    TorchBackend,
    check_threads,
    time_vector,
)
from radar_diffusion_ros.runtime.backend_names import BACKENDS
from radar_diffusion_ros.runtime.backends_onnx import (
    OnnxRuntimeBackend,
    OpenVINOBackend,
)
from radar_diffusion_ros.runtime.export import LoadedModel, load_model

__all__ = [
    "BACKENDS",
    "Backend",
    "BackendChoice",
    "CompiledBackend",
    "ModelSource",
    "SelfCheck",
    "TorchBackend",
    "available_backends",
    "check_threads",
    "choose_backend",
    "make_backend",
    "onnx_cache_path",
    "open_backend",
    "open_network",
    "preferred_backend",
    "runs_bf16",
    "self_check",
    "self_check_inputs",
    "time_vector",
    "torchscript_name",
]


# --- ONNX-based backends (runtime.backends_onnx): what they are built from ----------------


@dataclass
class ModelSource:
    """What the backends are built from: a TorchScript model and/or an ONNX graph, and the
    eager network when it can be had (rebuilt from the frozen TorchScript graph, or from a
    training checkpoint). Parts are made on demand and kept."""

    config: Config
    scripted: LoadedModel | None = None
    onnx: Any = None  # export_onnx.OnnxModel
    eager: nn.Module | None = None
    checkpoint: Path | None = None

    @classmethod
    def open(cls, path: str | Path, checkpoint: str | Path | None = None) -> ModelSource:
        """From an exported ``.ts`` or ``.onnx`` file (``checkpoint``: a training checkpoint
        with the same weights, used for the eager network if the TorchScript graph cannot be
        mapped back)."""
        path = Path(path)
        ckpt = Path(checkpoint) if checkpoint is not None else None
        if path.suffix == ".onnx":
            from radar_diffusion_ros.runtime.export_onnx import load_onnx_model

            onnx_model = load_onnx_model(path)
            return cls(config=onnx_model.config, onnx=onnx_model, checkpoint=ckpt)
        loaded = load_model(path)
        return cls(config=loaded.config, scripted=loaded, checkpoint=ckpt)

    @property
    def kind(self) -> str:
        return self.config.model.kind

    def eager_network(self) -> nn.Module:
        if self.eager is None:
            self.eager = self._rebuild_eager()
        return self.eager

    def _rebuild_eager(self) -> nn.Module:
        errors = []
        if self.scripted is not None:
            try:
                from radar_diffusion_ros.runtime.eager import eager_network_from_script

                return eager_network_from_script(self.scripted.module, self.config.model)
            except (ImportError, ModelError) as exc:
                errors.append(str(exc))
        if self.checkpoint is not None:
            from radar_diffusion_ros.runtime.export import load_checkpoint_network

            net, cfg, _ = load_checkpoint_network(self.checkpoint)
            if cfg.model != self.config.model:
                raise ModelError(f"{self.checkpoint}: its network differs from the model's")
            return net
        raise ModelError(
            "no eager network: " + ("; ".join(errors) or "an ONNX model needs a checkpoint")
        )

    def torchscript(self) -> nn.Module:
        if self.scripted is None:
            raise ModelError("the torchscript backends need a TorchScript model (.ts)")
        return self.scripted.module

    def onnx_model(self) -> Any:
        """The ONNX graph: the given one, else the content cache's for this TorchScript
        file (:func:`onnx_cache_path`), exported from the eager network on a miss."""
        if self.onnx is None:
            from radar_diffusion_ros.runtime.export_onnx import export_onnx_model, load_onnx_model

            scripted = self.scripted
            cached = onnx_cache_path(scripted.path, scripted.part) if scripted is not None else None
            if cached is not None and cached.is_file():
                try:
                    self.onnx = load_onnx_model(cached)
                    return self.onnx
                except Exception:  # a damaged entry (any parse error): made again below
                    cached.unlink(missing_ok=True)
            meta = dict(self.scripted.meta) if self.scripted is not None else {}
            meta.pop("format_version", None)
            with tempfile.TemporaryDirectory(prefix="rd_onnx_") as tmp:
                path = export_onnx_model(  # one graph is one network
                    self.eager_network(),
                    self.config.without_route(),
                    Path(tmp) / "model.onnx",
                    meta=meta,
                )
                if cached is not None:
                    with contextlib.suppress(OSError):  # a read-only cache only costs time
                        cached.parent.mkdir(parents=True, exist_ok=True)
                        atomic_write_bytes(cached, path.read_bytes())
                self.onnx = dataclasses.replace(
                    load_onnx_model(path), path=cached or Path("<memory>")
                )
        return self.onnx


def onnx_cache_path(model_path: str | Path, part: str = "") -> Path | None:
    """Where the ONNX graph of a TorchScript model file is cached: named by the file's
    SHA-256 (and the ONNX export's format), under ``$RADAR_DIFFUSION_CACHE`` or
    ``$XDG_CACHE_HOME/radar_diffusion_ros`` (``~/.cache``), so a node start after the first
    loads the graph instead of rebuilding and exporting the network. ``part``: which network
    of a routed file (``LoadedModel.part``; "" the outer one). None if the file cannot be
    read."""
    from radar_diffusion_ros.runtime.export import FORMAT_VERSION

    try:
        digest = hashlib.sha256(Path(model_path).read_bytes()).hexdigest()[:32]
    except OSError:
        return None
    root = os.environ.get("RADAR_DIFFUSION_CACHE")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        root = str(Path(base) / "radar_diffusion_ros")
    name = f"{digest}-{part}" if part else digest
    return Path(root) / "onnx" / f"{name}-v{FORMAT_VERSION}.onnx"


def available_backends() -> list[str]:
    """Backend names whose runtime is importable here (not a promise that they compile)."""
    import importlib.util

    have = {m: importlib.util.find_spec(m) is not None for m in ("onnx", "onnxruntime", "openvino")}
    have["nncf"] = importlib.util.find_spec("nncf") is not None
    names = []
    for name in BACKENDS:
        if name.startswith("ort") and not (have["onnx"] and have["onnxruntime"]):
            continue
        if name.startswith("openvino") and not (have["onnx"] and have["openvino"]):
            continue
        if name == "openvino-int8" and not have["nncf"]:
            continue
        names.append(name)
    return names


def preferred_backend(config: Config, available: Sequence[str] | None = None) -> str:
    """The backend to run a model with by default (:func:`choose_backend` without the why)."""
    return choose_backend(config, available)[0]


def choose_backend(config: Config, available: Sequence[str] | None = None) -> tuple[str, str]:
    """``(backend name, why)``, from what this CPU does natively and what is installed.

    fp32 on every CPU (:mod:`radar_diffusion_ros.machine`): emulated bf16 is ~10x slower
    than fp32 on AVX2, and native bf16 (AMX, AVX512-BF16), though faster, leaves the
    benchmark's tolerance, so it runs only when asked for by name. OpenVINO f32 where
    installed, the fastest correct runtime measured (``docs/backends.md``); else the
    TorchScript module.
    """
    names = available_backends() if available is None else list(available)
    caps = cpu_capabilities()
    if not config.inference.bf16:
        precision = "fp32: the model's inference.bf16 is false"
    elif caps.native_bf16:
        precision = (
            f"fp32: bf16 is native on {caps.describe()} but outside the benchmark's tolerance "
            "(backend openvino-bf16 asks for it)"
        )
    else:
        precision = f"fp32: no native bf16 on {caps.describe()}"
    if "openvino" in names:
        return "openvino", f"{precision}; OpenVINO installed"
    return "torchscript", f"{precision}; OpenVINO not installed"


def runs_bf16(config: Config, device: str = "cpu") -> bool:
    """The one inference precision rule: bf16 where the model allows it (``inference.bf16``)
    and :func:`machine.bf16_inference` says the device runs it by default (never a CPU)."""
    return bool(config.inference.bf16) and bf16_inference(device)


def torchscript_name(config: Config, device: str = "cpu") -> str:
    """The TorchScript backend a model runs as: bf16 autocast only where :func:`runs_bf16`."""
    return "torchscript-bf16" if runs_bf16(config, device) else "torchscript"


@dataclass(frozen=True)
class SelfCheck:
    """A backend's output against the fp32 TorchScript module on one fixed input."""

    backend: str
    relative_error: float  # ||got - fp32|| / ||fp32||
    max_error: float  # max |got - fp32| / max |fp32|
    finite: bool
    tolerance: float

    @property
    def passed(self) -> bool:
        return self.finite and self.relative_error <= self.tolerance

    def describe(self) -> str:
        verdict = "passed" if self.passed else "FAILED"
        return (
            f"self-check {verdict}: {self.backend} vs fp32 TorchScript, relative error "
            f"{self.relative_error:.4f} (tolerance {self.tolerance}), max {self.max_error:.4f}"
        )


# bf16 runtimes sit at 0.5-2 % relative error on the shipped models; a runtime that is wrong
# on this CPU (saturated int8, a broken kernel) is off by tens of percent.
SELF_CHECK_TOLERANCE = 0.05


def self_check_inputs(config: Config, seed: int = 0) -> tuple[Tensor, ...]:
    """A fixed network input in the model's geometry: a sparse radar-like BEV (seeded blobs
    of heights) and, for diffusion models, ``x_T`` of the SDE prior at ``t = T``. Pure: no
    simulator or dataset, so every start checks the same input."""
    gen = torch.Generator().manual_seed(seed)
    h, w = config.bev.height, config.bev.width
    occupied = torch.rand(1, 1, h, w, generator=gen) < 0.02
    mu = occupied * (0.2 + 0.8 * torch.rand(1, 1, h, w, generator=gen))
    cond = with_extra_channels(mu, config)
    if config.model.kind == "radarhd":
        return (cond,)
    x_t = mu + config.sde.lambda_ * torch.randn(1, 1, h, w, generator=gen)
    return x_t, cond, torch.tensor([config.sde.T])


def self_check(
    net: nn.Module, reference: nn.Module, config: Config, name: str, bf16: bool = False
) -> SelfCheck:
    """``net`` (a backend, or the TorchScript module run under bf16 autocast with ``bf16``)
    against ``reference`` (the fp32 TorchScript module) on :func:`self_check_inputs`."""
    args = self_check_inputs(config)
    with torch.inference_mode():
        want = reference(*args).float()
        with torch.autocast("cpu", torch.bfloat16, enabled=bf16):
            got = net(*args).float()
    finite = bool(torch.isfinite(got).all())
    diff = (got - want).nan_to_num(nan=1e6, posinf=1e6, neginf=-1e6)
    scale = max(float(want.norm()), 1e-6)
    rel = float(diff.norm()) / scale
    mx = float(diff.abs().max()) / max(float(want.abs().max()), 1e-6)
    return SelfCheck(name, rel, mx, finite, SELF_CHECK_TOLERANCE)


@dataclass(frozen=True)
class BackendChoice:
    """What runs a model: the network callable, its backend name, why it was chosen, and a
    warning when the wanted one could not run here (unavailable, or failed its self-check)."""

    net: nn.Module
    name: str
    why: str
    warning: str | None = None


def open_network(
    model: LoadedModel,
    backend: str = "auto",
    threads: int | None = None,
    device: str = "cpu",
    check: bool = True,
) -> BackendChoice:
    """What the Enhancer runs a loaded model with.

    ``backend``: ``auto`` (:func:`choose_backend` on CPU, falling back to the TorchScript
    module if that backend cannot be built here), ``torchscript`` (the loaded module, bf16
    autocast where the model allows it and the CPU has native bf16: the portable path), or
    any other :data:`BACKENDS` name (an error if it cannot be built). ``threads``: the
    backend's thread count (default: torch's). With ``check``, anything other than the fp32
    module is compared with it on a fixed input first (:func:`self_check`); a backend that
    fails is replaced by the fp32 module with a warning, never used.
    """
    if backend != "auto" and backend not in BACKENDS:
        valid = ", ".join(["auto", *BACKENDS])
        raise InputError(f"unknown backend {backend!r}; valid: {valid}")
    if device != "cpu":
        if backend in ("auto", "torchscript", "torchscript-bf16"):
            name = torchscript_name(model.config, device)
            return BackendChoice(model.module, name, f"the TorchScript module on {device}")
        raise InputError(f"backend {backend!r} runs on CPU only, not on {device}")
    if backend == "auto":
        want, why = choose_backend(model.config)
    elif backend == "torchscript":
        want, why = torchscript_name(model.config), f"asked for; {cpu_capabilities().describe()}"
    else:
        want, why = backend, f"asked for by name; {cpu_capabilities().describe()}"
    if want in ("torchscript", "torchscript-bf16"):
        net: nn.Module = model.module
    else:
        n = check_threads(torch.get_num_threads() if threads is None else threads)
        try:
            net = make_backend(want, ModelSource(config=model.config, scripted=model), n)
        except (ImportError, ModelError, RuntimeError, OSError) as exc:
            if backend != "auto":
                raise ModelError(f"backend {want!r} cannot run this model here: {exc}") from exc
            fallback = torchscript_name(model.config)
            return BackendChoice(
                model.module, fallback, why, f"{want} unavailable ({exc}); running {fallback}"
            )
    if not check or want == "torchscript":
        return BackendChoice(net, want, why)
    result = self_check(net, model.module, model.config, want, bf16=want == "torchscript-bf16")
    if result.passed:
        return BackendChoice(net, want, f"{why}; {result.describe()}")
    return BackendChoice(
        model.module,
        "torchscript",
        why,
        f"{result.describe()}; running fp32 torchscript instead",
    )


def make_backend(
    name: str,
    source: ModelSource,
    threads: int = 1,
    calibration: Sequence[Sequence[Tensor]] | None = None,
) -> Backend:
    """The backend ``name`` (see :data:`BACKENDS`) of a model at ``threads`` threads."""
    if name not in BACKENDS:
        raise InputError(f"unknown backend {name!r}; valid: {', '.join(BACKENDS)}")
    kind, cfg = source.kind, source.config
    builders: dict[str, Callable[[], Backend]] = {
        "eager": lambda: TorchBackend(source.eager_network(), kind, threads, False, name, cfg),
        "eager-bf16": lambda: TorchBackend(source.eager_network(), kind, threads, True, name, cfg),
        "torchscript": lambda: TorchBackend(source.torchscript(), kind, threads, False, name, cfg),
        "torchscript-bf16": lambda: TorchBackend(
            source.torchscript(), kind, threads, True, name, cfg
        ),
        "compile": lambda: CompiledBackend(source.eager_network(), kind, threads, False, name, cfg),
        "compile-bf16": lambda: CompiledBackend(
            source.eager_network(), kind, threads, True, name, cfg
        ),
        "ort": lambda: OnnxRuntimeBackend(source.onnx_model(), threads),
        "ort-int8": lambda: OnnxRuntimeBackend(
            source.onnx_model(), threads, int8=True, calibration=calibration
        ),
        "openvino": lambda: OpenVINOBackend(source.onnx_model(), threads, "f32"),
        "openvino-bf16": lambda: OpenVINOBackend(source.onnx_model(), threads, "bf16"),
        "openvino-int8": lambda: OpenVINOBackend(
            source.onnx_model(), threads, "bf16", int8=True, calibration=calibration
        ),
    }
    try:
        return builders[name]()
    except ImportError as exc:
        raise ModelError(
            f"backend {name!r} needs an optional package ({exc.name or exc}): "
            "pip install 'radar_diffusion_ros[fast]'"
        ) from exc


def open_backend(
    path: str | Path,
    name: str | None = None,
    threads: int = 1,
    checkpoint: str | Path | None = None,
) -> Backend:
    """Load a model file (``.ts`` or ``.onnx``) and build one backend of it (default:
    :func:`preferred_backend`); the backend's ``config`` is the model's embedded config."""
    source = ModelSource.open(path, checkpoint)
    return make_backend(name or preferred_backend(source.config), source, threads)
