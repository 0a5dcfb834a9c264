"""Per-stage latency, memory and output agreement of the inference path, per model variant.

Every measurement goes through :class:`~radar_diffusion_ros.enhancer.Enhancer` exactly as
the node calls it (aggregate, rasterise, sample, decode), plus the PointCloud2 message the
node publishes. Variants differ only in the network module handed to the Enhancer and in
``inference.bf16``, so a speed-up measured here is a speed-up of the real path. fp32 eager is
always run: it is the speed and correctness reference. A variant counts as *correct* when its
output BEV agrees with fp32 eager's (same input, same seed) within :class:`Tolerance`; only
correct variants can be called fastest.

Memory (what is measured, per configuration, in one untimed frame after warm-up):

- ``rss_peak_mib``: the process's resident-set high-water mark (``VmHWM``) after resetting it
  through ``/proc/self/clear_refs``; it includes torch's CPU tensors and oneDNN scratch
  (torch allocates CPU memory with malloc/mmap), numpy, and every loaded variant's weights.
  ``rss_increase_mib`` is that peak minus the RSS just before the frame: the working memory of
  one frame. Where the reset is refused, ``rss_peak_mib`` is the never-reset
  ``getrusage(RUSAGE_SELF).ru_maxrss`` and ``rss_peak_reset`` is false.
- ``tracemalloc_peak_mib``: peak of Python + numpy allocations (numpy reports its buffers to
  tracemalloc; torch tensors are not seen), from a second untimed frame.
- on CUDA ``cuda_max_allocated_mib``: ``torch.cuda.max_memory_allocated`` over the frame.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import math
import os
import platform
import resource
import sys
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from radar_diffusion_ros.config import Config, ModelConfig
from radar_diffusion_ros.enhancer import Enhancer, default_model_path, resolve_device
from radar_diffusion_ros.errors import InputError, ModelError
from radar_diffusion_ros.export import LoadedModel, load_model
from radar_diffusion_ros.io_utils import atomic_path, atomic_write_text
from radar_diffusion_ros.pipeline import radar_bev

__all__ = [
    "DEFAULT_VARIANTS",
    "STAGES",
    "VARIANTS",
    "Tolerance",
    "agreement",
    "eager_network_from_script",
    "enhancer_default_variant",
    "fastest_correct",
    "format_table",
    "machine_info",
    "run_benchmark",
    "summarise",
    "synthetic_windows",
    "write_json",
    "write_plot",
]

REFERENCE = "fp32-eager"
VARIANTS: dict[str, str] = {
    "fp32-eager": "eager nn.Module rebuilt from the model, fp32 (reference)",
    "bf16-eager": "eager nn.Module under bf16 autocast",
    "torchscript": "the frozen TorchScript file as loaded, fp32",
    "torchscript-bf16": "the frozen TorchScript file as loaded, bf16 autocast",
    "torchscript-cl": "eager rebuild -> channels_last weights -> script + freeze; "
    "channels_last inputs, fp32",
    "torchscript-bf16-cl": "eager rebuild -> channels_last weights -> script + freeze; "
    "channels_last inputs, bf16 autocast",
}
DEFAULT_VARIANTS = ("fp32-eager", "torchscript", "torchscript-bf16", "torchscript-bf16-cl")
# Stages in ms per frame; "step" = sample / steps, "sampler_update" = step - network_forward.
STAGES = (
    "aggregate",
    "rasterise",
    "sample",
    "step",
    "network_forward",
    "sampler_update",
    "decode",
    "pointcloud2",
    "end_to_end",
)
_MIB = 1024.0 * 1024.0


@dataclass(frozen=True)
class Tolerance:
    """When a variant's output BEV counts as the same as fp32 eager's (worst frame).

    ``occupancy_mismatch``: pixels occupied (>= the Enhancer threshold) in exactly one of the
    two BEVs, over the pixels occupied in either; it decides which points are published.
    ``mean_abs_diff``: mean |difference| in grey levels over those occupied pixels (1 grey
    level is 1 cm of height). The defaults, 2 % and 2 grey levels, sit more than 10x below
    the spread of fp32 eager itself between two sampling seeds (7-45 % and 14-84 grey
    levels on the shipped model at 1-10 steps; every run records it as ``seed_spread``).
    """

    occupancy_mismatch: float = 0.02
    mean_abs_diff: float = 2.0

    def accepts(self, agree: dict[str, float]) -> bool:
        return (
            agree["occupancy_mismatch"] <= self.occupancy_mismatch
            and agree["mean_abs_diff"] <= self.mean_abs_diff
        )


# --- networks -------------------------------------------------------------------------------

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
    x_t, mu = torch.rand(size, generator=gen), torch.rand(size, generator=gen)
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


def _load(path: Path, device: torch.device) -> tuple[LoadedModel, nn.Module]:
    """(TorchScript model, eager network) from an exported ``.ts`` or a training ``.pt``."""
    if path.suffix == ".pt":
        from radar_diffusion_ros.training.checkpoint import load_checkpoint_network

        eager, cfg, state = load_checkpoint_network(path)
        scripted = torch.jit.freeze(torch.jit.script(copy.deepcopy(eager).eval()))
        meta = {"kind": cfg.model.kind, "step": int(state.get("step", 0)), "weights": "ema"}
        return LoadedModel(module=scripted, config=cfg, meta=meta, path=path), eager
    loaded = load_model(path)
    return loaded, eager_network_from_script(loaded.module, loaded.config.model)


class _Timed(nn.Module):
    """Wraps a network: records each forward's wall time (CUDA-synchronised) and optionally
    hands it channels_last inputs."""

    def __init__(self, net: nn.Module, channels_last: bool) -> None:
        super().__init__()
        self.net = net
        self.channels_last = channels_last
        self.times: list[float] = []

    def forward(self, *args: Tensor) -> Tensor:
        if self.channels_last:
            args = tuple(
                a.contiguous(memory_format=torch.channels_last) if a.dim() == 4 else a for a in args
            )
        cuda = args[0].is_cuda
        if cuda:
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        out = self.net(*args)
        if cuda:
            torch.cuda.synchronize()
        self.times.append(time.perf_counter() - t0)
        return out


def _variant_module(
    name: str, loaded: LoadedModel, eager: nn.Module, device: torch.device
) -> tuple[nn.Module, bool, bool]:
    """(network, bf16, channels_last inputs) of a variant."""
    if name in ("fp32-eager", "bf16-eager"):
        return eager.to(device), name == "bf16-eager", False
    if name in ("torchscript", "torchscript-bf16"):
        return loaded.module.to(device), name == "torchscript-bf16", False
    if name in ("torchscript-cl", "torchscript-bf16-cl"):
        net = copy.deepcopy(eager).to(device).to(memory_format=torch.channels_last).eval()
        try:
            scripted = torch.jit.freeze(torch.jit.script(net))
        except Exception as exc:  # TorchScript raises many types
            raise ModelError(f"cannot script the channels_last network: {exc}") from exc
        return scripted, name == "torchscript-bf16-cl", True
    raise InputError(f"unknown variant {name!r}; valid: {', '.join(VARIANTS)}")


def enhancer_default_variant(config: Config) -> str:
    """The variant ``Enhancer.from_file`` runs today: the loaded TorchScript file, bf16 as
    the model's ``inference.bf16`` says, no channels_last weights or inputs."""
    return "torchscript-bf16" if config.inference.bf16 else "torchscript"


# --- pure helpers ---------------------------------------------------------------------------


def summarise(samples_ms: Sequence[float]) -> dict[str, float | int]:
    """Median and p90 (linear interpolation) of samples in ms."""
    ms = np.asarray(samples_ms, dtype=np.float64)
    if ms.size == 0:
        return {"median_ms": math.nan, "p90_ms": math.nan, "n": 0}
    return {
        "median_ms": round(float(np.median(ms)), 3),
        "p90_ms": round(float(np.percentile(ms, 90)), 3),
        "n": int(ms.size),
    }


def agreement(reference: np.ndarray, output: np.ndarray, threshold: float) -> dict[str, float]:
    """How far ``output`` is from ``reference`` (float BEVs in [0, 1]), in grey levels."""
    ref, out = reference.astype(np.float64) * 255.0, output.astype(np.float64) * 255.0
    diff = np.abs(ref - out)
    occ_ref, occ_out = ref >= threshold, out >= threshold
    union = occ_ref | occ_out
    n_union = int(union.sum())
    return {
        "max_abs_diff": float(diff.max()) if diff.size else 0.0,
        "mean_abs_diff": float(diff[union].mean()) if n_union else 0.0,
        "occupancy_mismatch": float((occ_ref ^ occ_out).sum() / n_union) if n_union else 0.0,
        "occupied_reference": int(occ_ref.sum()),
        "occupied_output": int(occ_out.sum()),
    }


_AGREE_KEYS = ("max_abs_diff", "mean_abs_diff", "occupancy_mismatch")


def _worst(agreements: Sequence[dict[str, float]]) -> dict[str, float]:
    return {k: max(a[k] for a in agreements) for k in _AGREE_KEYS}


def fastest_correct(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (threads, steps): the correct variant with the lowest median end-to-end latency,
    its speed-up over fp32 eager, and how the Enhancer's default variant compares."""
    cells: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for r in results:
        cells.setdefault((r["threads"], r["steps"]), []).append(r)
    summary = []
    for (threads, steps), rows in sorted(cells.items()):
        by_name = {r["variant"]: r for r in rows}
        ref = by_name.get(REFERENCE)
        ok = [r for r in rows if r["correct"]]
        if ref is None or not ok:
            continue
        best = min(ok, key=lambda r: r["stages"]["end_to_end"]["median_ms"])
        ref_ms = ref["stages"]["end_to_end"]["median_ms"]
        best_ms = best["stages"]["end_to_end"]["median_ms"]
        entry = {
            "threads": threads,
            "steps": steps,
            "fastest_correct": best["variant"],
            "end_to_end_median_ms": best_ms,
            "fp32_eager_median_ms": ref_ms,
            "speedup_vs_fp32_eager": round(ref_ms / best_ms, 3),
            "incorrect": sorted(r["variant"] for r in rows if not r["correct"]),
        }
        default = next((r for r in rows if r.get("enhancer_default")), None)
        if default is not None:
            d_ms = default["stages"]["end_to_end"]["median_ms"]
            entry["enhancer_default"] = default["variant"]
            entry["enhancer_default_median_ms"] = d_ms
            entry["enhancer_default_correct"] = default["correct"]
            entry["enhancer_default_is_fastest"] = default["variant"] == best["variant"]
            entry["fastest_vs_default_speedup"] = round(d_ms / best_ms, 3)
        summary.append(entry)
    return summary


# --- inputs and machine ---------------------------------------------------------------------


def synthetic_windows(
    frames: int, num_frames: int, seed: int = 7
) -> list[tuple[list[np.ndarray], list[np.ndarray]]]:
    """``frames`` inputs of ``num_frames`` consecutive simulated radar scans with odometry
    poses (one drive, sliding window), so no dataset is needed."""
    from radar_diffusion_ros.datasets.simulator import iter_frames

    if frames < 1:
        raise InputError(f"benchmark: frames must be >= 1, got {frames}")
    sim = list(iter_frames(frames + num_frames - 1, seed=seed))
    clouds = [f.radar for f in sim]
    poses = [f.T_odom_radar for f in sim]
    return [(clouds[i : i + num_frames], poses[i : i + num_frames]) for i in range(frames)]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _cpu_flags() -> list[str]:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                flags = set(line.split(":", 1)[1].split())
                return sorted(f for f in flags if f.startswith(("avx512", "amx", "avx2")))
    except OSError:
        pass
    return []


def machine_info(device: torch.device) -> dict[str, Any]:
    """What the numbers were measured on."""
    try:
        affinity = sorted(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        affinity = []
    info: dict[str, Any] = {
        "cpu_model": _cpu_model(),
        "cpu_flags": _cpu_flags(),
        "logical_cores": os.cpu_count(),
        "cpu_affinity": affinity,
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "numpy": np.__version__,
        "mkldnn": bool(torch.backends.mkldnn.is_available()),
        "device": str(device),
        "loadavg_1min": os.getloadavg()[0],
    }
    if device.type == "cuda":
        info["cuda_device"] = torch.cuda.get_device_name(device)
        info["cuda_version"] = torch.version.cuda
    return info


# --- memory ---------------------------------------------------------------------------------


def _status_kib(key: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return None


def _reset_rss_peak() -> bool:
    """Reset VmHWM to the current RSS (Linux >= 4.0); False where not allowed."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _measure_memory(frame_fn: Callable[[], object], device: torch.device) -> dict[str, Any]:
    """Peak memory of one call of ``frame_fn`` (see the module docstring)."""
    out: dict[str, Any] = {}
    if device.type == "cuda":
        torch.cuda.synchronize(device)
        torch.cuda.reset_peak_memory_stats(device)
    reset = _reset_rss_peak()
    before = _status_kib("VmRSS")
    frame_fn()
    if reset and before is not None and (peak := _status_kib("VmHWM")) is not None:
        out.update(rss_peak_mib=peak / 1024, rss_increase_mib=(peak - before) / 1024)
    else:
        out.update(rss_peak_mib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
        out["rss_increase_mib"] = None
    out["rss_peak_reset"] = reset
    if device.type == "cuda":
        out["cuda_max_allocated_mib"] = torch.cuda.max_memory_allocated(device) / _MIB
    tracemalloc.start()
    try:
        frame_fn()
        out["tracemalloc_peak_mib"] = tracemalloc.get_traced_memory()[1] / _MIB
    finally:
        tracemalloc.stop()
    return {k: round(v, 2) if isinstance(v, float) else v for k, v in out.items()}


# --- the run --------------------------------------------------------------------------------


def _cloud_builder() -> Callable[[np.ndarray], object] | None:
    """make_cloud as the node calls it (header with frame and stamp); None without rclpy."""
    try:
        from builtin_interfaces.msg import Time

        from radar_diffusion_ros.ros.pointcloud2 import make_cloud
    except ImportError:
        return None
    stamp = Time(sec=1_700_000_000, nanosec=123_456_789)
    return lambda points: make_cloud(points, frame_id="radar", stamp=stamp)


def _frame(
    enh: Enhancer,
    timed: _Timed,
    window: tuple[list[np.ndarray], list[np.ndarray]],
    build_cloud: Callable[[np.ndarray], object] | None,
) -> dict[str, float]:
    """One frame through the real path; stage seconds."""
    timed.times.clear()
    t0 = time.perf_counter()
    result = enh.enhance(*window)
    t1 = time.perf_counter()
    if build_cloud is not None:
        build_cloud(result.points)
    t2 = time.perf_counter()
    stages = dict(result.timings)
    steps = max(len(timed.times), 1)
    stages["step"] = stages["sample"] / steps
    stages["network_forward"] = sum(timed.times) / steps
    stages["sampler_update"] = stages["step"] - stages["network_forward"]
    if build_cloud is not None:
        stages["pointcloud2"] = t2 - t1
    stages["end_to_end"] = t2 - t0
    return stages


def _enhancers(
    nets: dict[str, tuple[nn.Module, bool, bool]],
    loaded: LoadedModel,
    device: torch.device,
    steps: int,
    seed: int,
) -> dict[str, tuple[Enhancer, _Timed]]:
    """One Enhancer per variant: its network (timed) and its bf16 flag, all else the model's."""
    cfg = loaded.config
    out = {}
    for name, (net, bf16, channels_last) in nets.items():
        timed = _Timed(net, channels_last)
        variant_cfg = cfg.replace(inference=dataclasses.replace(cfg.inference, bf16=bf16))
        lm = dataclasses.replace(loaded, module=timed, config=variant_cfg)
        out[name] = (Enhancer(lm, device=str(device), steps=steps, seed=seed), timed)
    return out


def _agreements(
    enhancers: dict[str, tuple[Enhancer, _Timed]], mus: Sequence[np.ndarray]
) -> tuple[dict[str, list[dict[str, float]]], list[dict[str, float]]]:
    """Per variant, per frame: agreement with fp32 eager; plus fp32 eager against itself
    with the next seed (the scale of sampling noise the tolerance is judged against)."""
    outputs = {name: [enh.enhance_bev(mu) for mu in mus] for name, (enh, _) in enhancers.items()}
    ref_enh = enhancers[REFERENCE][0]
    seed = ref_enh.seed
    ref_enh.seed = seed + 1
    try:
        other = [ref_enh.enhance_bev(mu) for mu in mus]
    finally:
        ref_enh.seed = seed
    ref = outputs[REFERENCE]
    thr = ref_enh.threshold
    per_variant = {
        name: [agreement(a, b, thr) for a, b in zip(ref, outs, strict=True)]
        for name, outs in outputs.items()
    }
    return per_variant, [agreement(a, b, thr) for a, b in zip(ref, other, strict=True)]


def run_benchmark(
    model: str | Path | None = None,
    steps: Sequence[int] = (1, 5, 10),
    threads: Sequence[int] = (1, 2),
    variants: Sequence[str] = DEFAULT_VARIANTS,
    frames: int = 4,
    repeats: int = 5,
    warmup: int = 2,
    device: str = "cpu",
    seed: int = 0,
    sim_seed: int = 7,
    tolerance: Tolerance | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Measure every (threads, steps, variant); returns the JSON-ready result.

    Per (threads, steps): warm-up frames, the agreement pass, one memory frame per variant,
    then ``repeats`` timed passes interleaved (repeat -> variant -> frame) so that drift from
    other load on the machine spreads over all variants alike.
    """
    from tqdm import tqdm

    tol = tolerance or Tolerance()
    for label, values in (("steps", steps), ("threads", threads)):
        if not values or any(int(v) < 1 for v in values):
            raise InputError(f"benchmark: {label} must be positive integers, got {list(values)}")
    if repeats < 1 or warmup < 0:
        raise InputError(f"benchmark: need repeats >= 1 and warmup >= 0 (got {repeats}, {warmup})")
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise InputError(f"benchmark: unknown variant(s) {unknown}; valid: {', '.join(VARIANTS)}")
    names = [REFERENCE, *dict.fromkeys(v for v in variants if v != REFERENCE)]
    dev = resolve_device(device)
    path = Path(model) if model is not None else default_model_path()
    loaded, eager = _load(path, dev)
    cfg = loaded.config
    default_variant = enhancer_default_variant(cfg)
    windows = synthetic_windows(frames, cfg.bev.num_frames, seed=sim_seed)
    mus = [radar_bev(clouds, poses, cfg.bev) for clouds, poses in windows]
    nets = {name: _variant_module(name, loaded, eager, dev) for name in names}
    build_cloud = _cloud_builder()
    threads_before = torch.get_num_threads()
    machine = machine_info(dev)
    results: list[dict[str, Any]] = []
    seed_spread: list[dict[str, Any]] = []
    total = len(threads) * len(steps) * len(names) * len(windows) * repeats
    bar = tqdm(total=total, desc="benchmark", unit="frame", disable=not progress)
    try:
        for n_threads in threads:
            torch.set_num_threads(int(n_threads))
            for n_steps in steps:
                key = {"threads": int(n_threads), "steps": int(n_steps)}
                enhancers = _enhancers(nets, loaded, dev, int(n_steps), seed)
                for enh, timed in enhancers.values():  # oneDNN primitives, TorchScript profiling
                    for i in range(warmup):
                        _frame(enh, timed, windows[i % len(windows)], build_cloud)
                agree, spread = _agreements(enhancers, mus)
                seed_spread.append(
                    {
                        **key,
                        "min": {k: min(a[k] for a in spread) for k in _AGREE_KEYS},
                        "per_frame": spread,
                    }
                )
                rows: dict[str, dict[str, Any]] = {}
                for name, (enh, timed) in enhancers.items():
                    worst = _worst(agree[name])
                    rows[name] = {
                        **key,
                        "variant": name,
                        "enhancer_default": name == default_variant,
                        "agreement": {**worst, "per_frame": agree[name]},
                        "correct": tol.accepts(worst),
                        "memory": _measure_memory(
                            functools.partial(_frame, enh, timed, windows[0], build_cloud), dev
                        ),
                        "samples_ms": {s: [] for s in STAGES},
                    }
                for _ in range(repeats):
                    for name, (enh, timed) in enhancers.items():
                        for window in windows:
                            stages = _frame(enh, timed, window, build_cloud)
                            for s, v in stages.items():
                                rows[name]["samples_ms"][s].append(round(v * 1e3, 4))
                            bar.update(1)
                for row in rows.values():
                    row["stages"] = {
                        s: summarise(v) if v else None for s, v in row["samples_ms"].items()
                    }
                ref_ms = rows[REFERENCE]["stages"]["end_to_end"]["median_ms"]
                for row in rows.values():
                    e2e = row["stages"]["end_to_end"]["median_ms"]
                    row["speedup_vs_fp32_eager"] = round(ref_ms / e2e, 3)
                    results.append(row)
    finally:
        bar.close()
        torch.set_num_threads(threads_before)
    machine["loadavg_1min_after"] = os.getloadavg()[0]
    return {
        "schema": 1,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": machine,
        "model": {
            "path": str(path),
            "meta": loaded.meta,
            "model": dataclasses.asdict(cfg.model),
            "inference": dataclasses.asdict(cfg.inference),
            "enhancer_default_variant": default_variant,
            "enhancer_default_note": "Enhancer.from_file runs the loaded TorchScript with "
            "bf16 autocast iff the model's inference.bf16; no channels_last weights/inputs "
            "(the backbone itself switches activations to NHWC on CPU in eval mode)",
        },
        "settings": {
            "steps": [int(s) for s in steps],
            "threads": [int(t) for t in threads],
            "variants": names,
            "variant_descriptions": {n: VARIANTS[n] for n in names},
            "frames": len(windows),
            "repeats": repeats,
            "warmup": warmup,
            "seed": seed,
            "input": f"simulated drive, seed {sim_seed}, {cfg.bev.num_frames}-frame windows",
            "tolerance": dataclasses.asdict(tol),
            "pointcloud2": "make_cloud (rclpy message, no DDS)"
            if build_cloud is not None
            else "unavailable: sensor_msgs not importable",
            "stages": "ms per frame; step = sample / steps; network_forward = mean forward "
            "per step (CUDA-synchronised); sampler_update = step - network_forward",
            "memory": "rss_peak_mib: VmHWM after reset via /proc/self/clear_refs over one "
            "frame (torch CPU tensors are in RSS); rss_increase_mib: peak - RSS before; "
            "tracemalloc_peak_mib: Python + numpy only; cuda_max_allocated_mib on CUDA",
        },
        "results": results,
        "seed_spread": seed_spread,
        "fastest": fastest_correct(results),
    }


# --- outputs --------------------------------------------------------------------------------


def _fmt(v: float | None, digits: int = 1) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def format_table(result: dict[str, Any]) -> str:
    """Markdown table of medians (ms) plus the fastest-correct summary lines."""
    head = (
        "| threads | steps | variant | e2e median | e2e p90 | aggregate | rasterise | step "
        "| forward | decode | PointCloud2 | peak RSS MiB (+frame) | abs diff mean / max | occ. "
        "mismatch | correct | speed-up |"
    )
    lines = [head, "|" + "---|" * 16]
    for r in result["results"]:
        st = r["stages"]

        def med(s: str, st: dict[str, Any] = st) -> str:
            return _fmt(st[s]["median_ms"] if st.get(s) else None)

        mem = r["memory"]
        rss = f"{_fmt(mem['rss_peak_mib'], 0)} (+{_fmt(mem.get('rss_increase_mib'), 0)})"
        if "cuda_max_allocated_mib" in mem:
            rss += f", CUDA {_fmt(mem['cuda_max_allocated_mib'], 0)}"
        ag = r["agreement"]
        name = r["variant"] + (" (default)" if r["enhancer_default"] else "")
        cells = [
            str(r["threads"]),
            str(r["steps"]),
            name,
            med("end_to_end"),
            _fmt(st["end_to_end"]["p90_ms"]),
            med("aggregate"),
            med("rasterise"),
            med("step"),
            med("network_forward"),
            med("decode"),
            med("pointcloud2"),
            rss,
            f"{ag['mean_abs_diff']:.2f} / {ag['max_abs_diff']:.1f}",
            f"{100 * ag['occupancy_mismatch']:.2f} %",
            "yes" if r["correct"] else "NO",
            f"{r['speedup_vs_fp32_eager']:.2f}x",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    tol = result["settings"]["tolerance"]
    lines.append("")
    lines.append(
        f"correct = worst frame within {100 * tol['occupancy_mismatch']:g} % occupancy "
        f"mismatch and {tol['mean_abs_diff']:g} grey levels mean |diff| vs fp32-eager; "
        "(default) = what Enhancer.from_file runs today"
    )
    for sp in result.get("seed_spread", []):
        m = sp["min"]
        lines.append(
            f"scale: fp32-eager seed {result['settings']['seed']} vs +1, threads "
            f"{sp['threads']}, {sp['steps']} steps: occupancy mismatch >= "
            f"{100 * m['occupancy_mismatch']:.1f} %, mean |diff| >= {m['mean_abs_diff']:.1f}"
        )
    for f in result["fastest"]:
        line = (
            f"threads {f['threads']}, {f['steps']} steps: fastest correct {f['fastest_correct']}"
            f" {f['end_to_end_median_ms']:.1f} ms, {f['speedup_vs_fp32_eager']:.2f}x vs "
            f"fp32-eager ({f['fp32_eager_median_ms']:.1f} ms)"
        )
        if "enhancer_default" in f:
            line += (
                "; it is the Enhancer default"
                if f["enhancer_default_is_fastest"]
                else f"; Enhancer default {f['enhancer_default']} "
                f"{f['enhancer_default_median_ms']:.1f} ms "
                f"({f['fastest_vs_default_speedup']:.2f}x slower than the fastest)"
            )
        if f["incorrect"]:
            line += f"; not correct: {', '.join(f['incorrect'])}"
        lines.append(line)
    return "\n".join(lines)


def write_json(result: dict[str, Any], path: str | Path) -> Path:
    """The whole result (every sample) as JSON, written atomically."""
    return atomic_write_text(Path(path), json.dumps(result, indent=1, allow_nan=False) + "\n")


def write_plot(result: dict[str, Any], path: str | Path) -> Path:
    """End-to-end median latency vs steps, one line per variant, one panel per thread count;
    bars reach the p90; hollow markers are variants that are not correct."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    threads = result["settings"]["threads"]
    names = result["settings"]["variants"]
    fig, axes = plt.subplots(
        1, len(threads), figsize=(5.2 * len(threads), 3.8), squeeze=False, sharey=True
    )
    for ax, n_threads in zip(axes[0], threads, strict=True):
        for k, name in enumerate(names):
            rows = sorted(
                (
                    r
                    for r in result["results"]
                    if r["threads"] == n_threads and r["variant"] == name
                ),
                key=lambda r: r["steps"],
            )
            if not rows:
                continue
            xs = np.array([r["steps"] for r in rows], dtype=float)
            med = np.array([r["stages"]["end_to_end"]["median_ms"] for r in rows])
            p90 = np.array([r["stages"]["end_to_end"]["p90_ms"] for r in rows])
            color = f"C{k}"
            ax.errorbar(
                xs, med, yerr=[np.zeros_like(med), p90 - med], color=color, capsize=3, label=name
            )
            for x, y, r in zip(xs, med, rows, strict=True):
                ax.plot(x, y, "o", color=color, mfc=color if r["correct"] else "none")
        ax.set_title(f"{n_threads} thread{'s' if n_threads > 1 else ''}")
        ax.set_xlabel("sampling steps")
        ax.set_xticks(sorted({r["steps"] for r in result["results"]}))
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("end-to-end ms per frame (median, bar to p90)")
    axes[0][0].legend(fontsize=8)
    m = result["machine"]
    fig.suptitle(
        f"{m['cpu_model']} | {m['device']} | cores {m['cpu_affinity']} | hollow marker: "
        "output not within tolerance of fp32-eager",
        fontsize=8,
    )
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=90)
    finally:
        plt.close(fig)
    return path
