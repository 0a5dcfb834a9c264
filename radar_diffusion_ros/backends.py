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
``torchscript-bf16``      the same under bf16 autocast (what ``generate`` does with
                          ``inference.bf16``: today's Enhancer default)
``compile``               ``torch.compile`` (inductor, weight freezing) of the eager network
``compile-bf16``          the same under bf16 autocast
``ort``                   onnxruntime CPU, fp32, all graph optimisations
``ort-int8``              onnxruntime, static int8 (QDQ, per-channel weights) calibrated on
                          simulated frames
``openvino``              OpenVINO CPU, ``INFERENCE_PRECISION_HINT`` f32
``openvino-bf16``         OpenVINO CPU, bf16 inference precision (AMX / AVX512-BF16 CPUs)
``openvino-int8``         OpenVINO CPU after NNCF post-training int8 quantisation (needs
                          ``nncf``)
========================  =================================================================

The ONNX-based backends (``ort*``, ``openvino*``) need the optional extra ``fast``
(``onnx``, ``onnxruntime``, ``openvino``); they run on CPU only. They take the graph of
:mod:`radar_diffusion_ros.export_onnx` (or export one from a TorchScript model on the fly),
pad inputs to the network's size multiple like the network does, and crop the output.
OpenVINO compiles the graph for each new input shape (static shapes are faster than
dynamic ones in its CPU plugin) and keeps the last few compiled models.
"""

from __future__ import annotations

import copy
import dataclasses
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from radar_diffusion_ros.backend_names import BACKENDS
from radar_diffusion_ros.config import Config
from radar_diffusion_ros.errors import InputError, ModelError
from radar_diffusion_ros.export import LoadedModel, load_model

__all__ = [
    "BACKENDS",
    "Backend",
    "CompiledBackend",
    "ModelSource",
    "TorchBackend",
    "available_backends",
    "calibration_inputs",
    "check_threads",
    "make_backend",
    "open_backend",
    "open_network",
    "preferred_backend",
    "time_vector",
]


def check_threads(threads: int) -> int:
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise InputError(f"backend threads must be a positive integer, got {threads!r}")
    return int(threads)


def _set_torch_threads(threads: int) -> None:
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)


def time_vector(t: Tensor | float | int, batch: int) -> Tensor:
    """``t`` as the float32 (B,) vector the ONNX graph takes (the network uses t.float())."""
    t = torch.as_tensor(t).detach().cpu().float().reshape(-1)
    if t.numel() == 1:
        return t.expand(batch).contiguous()
    if t.numel() != batch:
        raise InputError(f"t has {t.numel()} elements for a batch of {batch}")
    return t


class Backend(nn.Module):
    """A network callable with the TorchScript module's signature and float32 output."""

    name: str = "backend"

    def __init__(self, kind: str, threads: int, config: Config | None = None) -> None:
        super().__init__()
        if kind not in ("diffusion", "radarhd"):
            raise InputError(f"unknown model kind {kind!r}")
        self.kind = kind
        self.threads = check_threads(threads)
        self.config = config

    def _check_args(self, args: Sequence[Any]) -> None:
        want = 1 if self.kind == "radarhd" else 3
        if len(args) != want:
            sig = "(mu)" if self.kind == "radarhd" else "(x_t, mu, t)"
            raise InputError(f"a {self.kind} backend is called as net{sig}, got {len(args)} args")

    def extra_repr(self) -> str:
        return f"name={self.name!r}, kind={self.kind!r}, threads={self.threads}"


class TorchBackend(Backend):
    """A torch module (TorchScript or eager) at a thread count, in fp32 or bf16 autocast."""

    def __init__(
        self,
        module: nn.Module,
        kind: str,
        threads: int = 1,
        bf16: bool = False,
        name: str | None = None,
        config: Config | None = None,
    ) -> None:
        super().__init__(kind, threads, config)
        self.module = module.eval()
        self.bf16 = bool(bf16)
        self.name = name or ("torch-bf16" if bf16 else "torch")

    def forward(self, *args: Tensor) -> Tensor:
        self._check_args(args)
        _set_torch_threads(self.threads)
        device = args[0].device.type
        with torch.inference_mode(), torch.autocast(device, torch.bfloat16, enabled=self.bf16):
            return self.module(*args).float()


class CompiledBackend(TorchBackend):
    """``torch.compile`` of an eager network (inductor, ``freezing``: weights folded as
    constants and prepacked for oneDNN). Compiles on the first call per input shape (tens
    of seconds on 2 cores); ``dynamic=False`` so each shape gets a specialised kernel.
    The other arguments are :class:`TorchBackend`'s."""

    def __init__(self, net: nn.Module, *args: Any, **kwargs: Any) -> None:
        net = copy.deepcopy(net).float().eval()
        for p in net.parameters():
            p.requires_grad_(False)
        super().__init__(
            torch.compile(net, dynamic=False, options={"freezing": True}), *args, **kwargs
        )


# --- ONNX-based backends --------------------------------------------------------------------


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
            from radar_diffusion_ros.export_onnx import load_onnx_model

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
                from radar_diffusion_ros.benchmark import eager_network_from_script

                return eager_network_from_script(self.scripted.module, self.config.model)
            except (ImportError, ModelError) as exc:
                errors.append(str(exc))
        if self.checkpoint is not None:
            from radar_diffusion_ros.training.checkpoint import load_checkpoint_network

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
        """The ONNX graph; exported from the eager network (in a temp folder) if needed."""
        if self.onnx is None:
            from radar_diffusion_ros.export_onnx import export_onnx_model, load_onnx_model

            meta = dict(self.scripted.meta) if self.scripted is not None else {}
            meta.pop("format_version", None)
            with tempfile.TemporaryDirectory(prefix="rd_onnx_") as tmp:
                path = export_onnx_model(
                    self.eager_network(), self.config, Path(tmp) / "model.onnx", meta=meta
                )
                self.onnx = dataclasses.replace(load_onnx_model(path), path=Path("<memory>"))
        return self.onnx


def calibration_inputs(
    config: Config, frames: int = 8, seed: int = 11, sim_seed: int = 5
) -> list[tuple[Tensor, ...]]:
    """Network inputs for int8 calibration from a simulated drive in the model's BEV
    geometry: radar BEVs ``mu`` and, for diffusion models, ``x_t`` from the forward SDE of
    the simulated LiDAR BEV (``q_sample``) at steps spread over ``[1, T]``, half of them
    the prior at ``t = T`` (the sampler's first evaluation; with 1 step the only one)."""
    from radar_diffusion_ros.core.sde import MeanRevertingSDE
    from radar_diffusion_ros.datasets.simulator import iter_frames
    from radar_diffusion_ros.pipeline import lidar_bev, radar_bev

    def image(a: np.ndarray) -> Tensor:
        return torch.from_numpy(a).float().div(255.0)[None, None]

    n = config.bev.num_frames
    sim = list(iter_frames(frames + n - 1, seed=sim_seed))
    clouds, poses = [f.radar for f in sim], [f.T_odom_radar for f in sim]
    bev = config.bev.in_radar_frame()
    mus = [image(radar_bev(clouds[i : i + n], poses[i : i + n], bev)) for i in range(frames)]
    if config.model.kind == "radarhd":
        return [(mu,) for mu in mus]
    sde = MeanRevertingSDE(config.sde)
    gen = torch.Generator().manual_seed(seed)
    T = config.sde.T
    out = []
    for i, mu in enumerate(mus):
        if i % 2 == 0:
            t = torch.tensor([T])
            x_t = sde.prior_sample(mu, gen)
        else:
            f = sim[i + n - 1]
            x0 = image(lidar_bev(f.lidar, f.T_radar_lidar, bev, config.ground))
            t = torch.tensor([max(1, round(T * i / frames))])
            noise = torch.randn(mu.shape, generator=gen)
            x_t = sde.q_sample(x0, mu, t, noise)
        out.append((x_t, mu, t))
    return out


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
    """The backend to run a model with by default: ``openvino-bf16`` for models that run in
    bf16 (``inference.bf16``) when OpenVINO is installed (the fastest correct backend
    measured on the project's 2-core AMX CPU, ``docs/backends.md``), else today's
    ``torchscript-bf16``; fp32 models keep ``torchscript``."""
    names = available_backends() if available is None else list(available)
    if not config.inference.bf16:
        return "torchscript"
    return "openvino-bf16" if "openvino-bf16" in names else "torchscript-bf16"


def open_network(
    model: LoadedModel, backend: str = "auto", threads: int | None = None, device: str = "cpu"
) -> tuple[nn.Module, str, str | None]:
    """``(network, backend name, note)``: what the Enhancer runs a loaded model with.

    ``backend``: ``auto`` (:func:`preferred_backend` on CPU, falling back to the TorchScript
    module if that backend cannot be built here; ``note`` then says why), ``torchscript``
    (the loaded module, bf16 autocast as the model's ``inference.bf16`` says: the portable
    path), or any other :data:`BACKENDS` name (an error if it cannot be built). ``threads``:
    the backend's thread count (default: torch's).
    """
    ts_name = "torchscript-bf16" if model.config.inference.bf16 else "torchscript"
    if backend in ("torchscript", ts_name):
        return model.module, ts_name, None
    if backend != "auto" and backend not in BACKENDS:
        valid = ", ".join(["auto", *BACKENDS])
        raise InputError(f"unknown backend {backend!r}; valid: {valid}")
    if device != "cpu":
        if backend == "auto":
            return model.module, ts_name, None
        raise InputError(f"backend {backend!r} runs on CPU only, not on {device}")
    want = preferred_backend(model.config) if backend == "auto" else backend
    if want == ts_name:
        return model.module, ts_name, None
    n = check_threads(torch.get_num_threads() if threads is None else threads)
    try:
        return make_backend(want, ModelSource(config=model.config, scripted=model), n), want, None
    except (ImportError, ModelError, RuntimeError, OSError) as exc:
        if backend != "auto":
            raise ModelError(f"backend {want!r} cannot run this model here: {exc}") from exc
        return model.module, ts_name, f"{want} unavailable ({exc}); running {ts_name}"


def make_backend(
    name: str,
    source: ModelSource,
    threads: int = 1,
    calibration: Sequence[Sequence[Tensor]] | None = None,
) -> Backend:
    """The backend ``name`` (see :data:`BACKENDS`) of a model at ``threads`` threads."""
    from radar_diffusion_ros.backends_onnx import OnnxRuntimeBackend, OpenVINOBackend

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
