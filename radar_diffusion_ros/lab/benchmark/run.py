"""The benchmark run: every (threads, steps, variant) through the real Enhancer path."""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.errors import InputError, ModelError
from radar_diffusion_ros.lab.benchmark.memory import measure_memory
from radar_diffusion_ros.lab.benchmark.stats import (
    AGREE_KEYS,
    BACKEND_VARIANTS,
    DEFAULT_VARIANTS,
    REFERENCE,
    STAGES,
    VARIANTS,
    Tolerance,
    agreement,
    fastest_correct,
    summarise,
    worst,
)
from radar_diffusion_ros.machine import machine_info
from radar_diffusion_ros.runtime.eager import load_with_eager
from radar_diffusion_ros.runtime.enhancer import Enhancer, default_model_path, resolve_device
from radar_diffusion_ros.runtime.export import LoadedModel
from radar_diffusion_ros.runtime.pipeline import radar_bev

__all__ = ["enhancer_default_variant", "network_gflop", "run_benchmark", "synthetic_windows"]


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


def network_gflop(net: nn.Module, config: Config) -> float:
    """GFLOP of one network forward on the model's whole BEV (torch's FlopCounterMode:
    convolutions and matrix products, 2 FLOP per multiply-add)."""
    from torch.utils.flop_counter import FlopCounterMode

    from radar_diffusion_ros.runtime.backends import self_check_inputs

    device = next(net.parameters()).device
    counter = FlopCounterMode(display=False)
    with torch.inference_mode(), counter:
        net(*(a.to(device) for a in self_check_inputs(config)))
    return round(counter.get_total_flops() / 1e9, 3)


def enhancer_default_variant(config: Config) -> str:
    """The backend ``Enhancer.from_file`` runs (``backend="auto"``): the preferred one
    installed here, else the loaded TorchScript file (bf16 as ``inference.bf16`` says)."""
    from radar_diffusion_ros.runtime.backends import preferred_backend

    return preferred_backend(config)


def choose_backend(config: Config) -> tuple[str, str]:
    from radar_diffusion_ros.runtime.backends import choose_backend as choose

    return choose(config)


def _backend_variant(name: str, source: Any, threads: int) -> tuple[nn.Module, bool, bool]:
    """(network, bf16, channels_last) of a backend: it sets its own precision and threads.
    ``source`` (a backends.ModelSource) keeps the ONNX graph, exported once for all."""
    from radar_diffusion_ros.lab.calibration import make_measured_backend

    return make_measured_backend(name, source, threads), False, False


def _installed(names: Sequence[str]) -> list[str]:
    from radar_diffusion_ros.runtime.backends import available_backends

    have = set(available_backends())
    return [n for n in names if n not in BACKEND_VARIANTS or n in have]


def synthetic_windows(
    frames: int, num_frames: int, seed: int = 7
) -> list[tuple[list[np.ndarray], list[np.ndarray]]]:
    """``frames`` inputs of ``num_frames`` consecutive simulated radar scans with odometry
    poses (one drive, sliding window), so no dataset is needed."""
    from radar_diffusion_ros.lab.simulator import iter_frames

    if frames < 1:
        raise InputError(f"benchmark: frames must be >= 1, got {frames}")
    sim = list(iter_frames(frames + num_frames - 1, seed=seed))
    clouds = [f.radar for f in sim]
    poses = [f.T_odom_radar for f in sim]
    return [(clouds[i : i + num_frames], poses[i : i + num_frames]) for i in range(frames)]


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
        build_cloud(result.with_confidence())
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
        # Each variant runs as named (bf16 autocast even where emulated), unchecked: the
        # benchmark measures it against fp32 itself.
        backend = "torchscript-bf16" if bf16 else "torchscript"
        enh = Enhancer(lm, str(device), steps=steps, seed=seed, backend=backend, self_check=False)
        out[name] = (enh, timed)
    return out


def _agreements(
    enhancers: dict[str, tuple[Enhancer, _Timed]], mus: Sequence[np.ndarray]
) -> tuple[dict[str, list[dict[str, float]]], list[dict[str, float]]]:
    """Per variant, per frame: agreement with fp32 eager; plus fp32 eager against itself
    with the next seed (the scale of sampling noise the tolerance is judged against)."""
    outputs = {name: [enh.enhance_bev(mu) for mu in mus] for name, (enh, _) in enhancers.items()}
    ref_enh = enhancers[REFERENCE][0]
    next_seed = ref_enh.with_settings(seed=ref_enh.seed + 1)  # per call, nothing to restore
    other = [ref_enh.enhance_bev(mu, next_seed) for mu in mus]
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
    installed = _installed(variants)
    if tuple(variants) == DEFAULT_VARIANTS:  # a default backend not installed: left out
        variants = installed
    missing = [v for v in variants if v not in installed]
    if missing:
        raise InputError(f"benchmark: {missing} not installed here (pip install -e '.[fast]')")
    names = [REFERENCE, *dict.fromkeys(v for v in variants if v != REFERENCE)]
    dev = resolve_device(device)
    path = Path(model) if model is not None else default_model_path()
    loaded, eager = load_with_eager(path, dev)
    cfg = loaded.config
    default_variant = enhancer_default_variant(cfg)
    default_why = choose_backend(cfg)[1]
    windows = synthetic_windows(frames, cfg.bev.num_frames, seed=sim_seed)
    bev = cfg.bev.in_radar_frame()  # the model's own mount (ground-referenced models)
    mus = [radar_bev(clouds, poses, bev) for clouds, poses in windows]
    nets = {
        name: _variant_module(name, loaded, eager, dev)
        for name in names
        if name not in BACKEND_VARIANTS
    }
    from radar_diffusion_ros.runtime.backends import ModelSource

    source = ModelSource(config=cfg, scripted=loaded, eager=eager)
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
            made = {
                n: _backend_variant(n, source, int(n_threads))
                for n in names
                if n in BACKEND_VARIANTS
            }
            nets_here = {n: nets[n] if n in nets else made[n] for n in names}
            for n_steps in steps:
                key = {"threads": int(n_threads), "steps": int(n_steps)}
                enhancers = _enhancers(nets_here, loaded, dev, int(n_steps), seed)
                for enh, timed in enhancers.values():  # oneDNN primitives, TorchScript profiling
                    for i in range(warmup):
                        _frame(enh, timed, windows[i % len(windows)], build_cloud)
                agree, spread = _agreements(enhancers, mus)
                seed_spread.append(
                    {
                        **key,
                        "min": {k: min(a[k] for a in spread) for k in AGREE_KEYS},
                        "per_frame": spread,
                    }
                )
                rows: dict[str, dict[str, Any]] = {}
                for name, (enh, timed) in enhancers.items():
                    bad = worst(agree[name])
                    rows[name] = {
                        **key,
                        "variant": name,
                        "backend": name,
                        "enhancer_default": name == default_variant,
                        "agreement": {**bad, "per_frame": agree[name]},
                        "correct": tol.accepts(bad),
                        "memory": measure_memory(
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
            # a routed file is timed through its full-buffer network (load_with_eager)
            "network": loaded.part or "the model's one network",
            "meta": loaded.meta,
            "model": dataclasses.asdict(cfg.model),
            "inference": dataclasses.asdict(cfg.inference),
            "enhancer_default_variant": default_variant,
            "enhancer_default_why": default_why,
            "enhancer_default_note": "Enhancer.from_file (backend auto) runs "
            "backends.choose_backend: fp32 on every CPU (bf16 only by name), OpenVINO where "
            "installed, else the loaded TorchScript",
            "network_gflop": network_gflop(eager, cfg),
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
