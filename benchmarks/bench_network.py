"""Forward latency of the U-Nets on CPU, and one training iteration, as JSON.

    python benchmarks/bench_network.py --preset tiny --size 256 --threads 2

Figures: parameters; median ms per forward (batch 1, no grad) for fp32 eager, TorchScript
fp32 (scripted + frozen), TorchScript under bf16 autocast, the same with channels_last input
and module, and an all-NCHW reference (the backbone runs NHWC on CPU at inference by
default); and seconds per training iteration (batch 8, crop 128, bf16 autocast,
forward + L1 backward + Lion step). Keep runs short: the machine's cores are shared.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import json
import os
import statistics
import time
from collections.abc import Callable

import torch

from radar_diffusion_ros.config import ModelConfig
from radar_diffusion_ros.core.networks import build_network, count_parameters


def _interleaved_median_ms(
    variants: dict[str, Callable[[], object]], iters: int, rounds: int = 5
) -> dict[str, float]:
    """Median ms per call of each variant, timed round-robin so drift hits all alike."""
    samples: dict[str, list[float]] = {name: [] for name in variants}
    for fn in variants.values():  # warm-up: oneDNN primitives, TorchScript profiling runs
        for _ in range(3):
            fn()
    per_round = max(1, iters // rounds)
    for _ in range(rounds):
        for name, fn in variants.items():
            for _ in range(per_round):
                t0 = time.perf_counter()
                fn()
                samples[name].append((time.perf_counter() - t0) * 1e3)
    out = {name: round(statistics.median(v), 2) for name, v in samples.items()}
    # The minimum approximates an unloaded machine: other jobs only ever add time.
    out.update({f"{name[:-3]}_min_ms": round(min(v), 2) for name, v in samples.items()})
    return out


def _inputs(kind: str, batch: int, size: int, channels_last: bool) -> tuple[torch.Tensor, ...]:
    fmt = torch.channels_last if channels_last else torch.contiguous_format
    mu = torch.rand(batch, 1, size, size).contiguous(memory_format=fmt)
    if kind == "radarhd":
        return (mu,)
    x_t = torch.rand(batch, 1, size, size).contiguous(memory_format=fmt)
    return (x_t, mu, torch.randint(1, 101, (batch,)))


def _model_cfg(args: argparse.Namespace) -> ModelConfig:
    overrides = {
        "nf": args.nf,
        "ch_mult": tuple(args.ch_mult) if args.ch_mult else None,
        "num_res_blocks": args.num_res_blocks,
        "attention": None if args.attention is None else args.attention == "on",
    }
    cfg = ModelConfig(kind=args.kind, preset=args.preset, **overrides)
    cfg.validate()
    return cfg


def bench_forward(args: argparse.Namespace) -> dict[str, float]:
    net = build_network(_model_cfg(args)).eval()
    # Random head weights: a zero-initialised last conv would make outputs trivially zero.
    torch.nn.init.normal_(net.backbone.head.weight, std=0.01)
    x = _inputs(args.kind, 1, args.size, channels_last=False)
    x_cl = _inputs(args.kind, 1, args.size, channels_last=True)

    def bf16(fn: Callable[..., object], *a: torch.Tensor) -> Callable[[], object]:
        def call() -> object:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                return fn(*a)

        return call

    with torch.inference_mode():
        scripted = torch.jit.freeze(torch.jit.script(net))
        # Reference layout: NCHW throughout (the backbone's NHWC switch off).
        net_nchw = copy.deepcopy(net)
        net_nchw.backbone.channels_last_inference = False
        scripted_nchw = torch.jit.freeze(torch.jit.script(net_nchw))
        # channels_last weights and inputs as well (the activations are NHWC either way).
        net_cl = copy.deepcopy(net).to(memory_format=torch.channels_last)
        scripted_cl = torch.jit.freeze(torch.jit.script(net_cl))
        variants: dict[str, Callable[[], object]] = {
            "fp32_eager_ms": lambda: net(*x),
            "fp32_eager_nchw_ms": lambda: net_nchw(*x),
            "bf16_eager_ms": bf16(net, *x),
            "script_fp32_ms": lambda: scripted(*x),
            "script_bf16_ms": bf16(scripted, *x),
            "script_bf16_nchw_ms": bf16(scripted_nchw, *x),
            "script_fp32_channels_last_ms": lambda: scripted_cl(*x_cl),
            "script_bf16_channels_last_ms": bf16(scripted_cl, *x_cl),
        }
        return _interleaved_median_ms(variants, args.iters)


def bench_train(args: argparse.Namespace) -> dict[str, float]:
    from lion_pytorch import Lion

    net = build_network(_model_cfg(args)).train()
    opt = Lion(net.parameters(), lr=4e-5)
    fmt = torch.channels_last if args.train_channels_last else torch.contiguous_format
    if args.train_channels_last:
        net = net.to(memory_format=fmt)
    inputs = _inputs(args.kind, args.batch, args.crop, args.train_channels_last)
    target = torch.rand(args.batch, 1 if args.kind == "diffusion" else 2, args.crop, args.crop)

    def step() -> None:
        opt.zero_grad(set_to_none=True)
        ctx = torch.autocast("cpu", dtype=torch.bfloat16) if args.bf16 else contextlib.nullcontext()
        with ctx:
            pred = net(*inputs)
        loss = (pred.float() - target).abs().mean()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()

    for _ in range(2):
        step()
    times = []
    for _ in range(args.train_iters):
        t0 = time.perf_counter()
        step()
        times.append(time.perf_counter() - t0)
    return {
        "train_iter_s": round(statistics.median(times), 3),
        "train_iter_min_s": round(min(times), 3),
        "train_batch": args.batch,
        "train_crop": args.crop,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="tiny", choices=["tiny", "base", "custom"])
    parser.add_argument("--kind", default="diffusion", choices=["diffusion", "radarhd"])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--iters", type=int, default=20, help="timed forwards per variant")
    parser.add_argument("--nf", type=int)
    parser.add_argument("--ch-mult", type=int, nargs="+")
    parser.add_argument("--num-res-blocks", type=int)
    parser.add_argument("--attention", choices=["on", "off"])
    parser.add_argument("--train-iters", type=int, default=5, help="0 skips the training test")
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--crop", type=int, default=128)
    parser.add_argument("--no-bf16", dest="bf16", action="store_false")
    parser.add_argument("--train-channels-last", action="store_true")
    parser.add_argument("--no-forward", dest="forward", action="store_false")
    args = parser.parse_args()

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    cfg = _model_cfg(args)
    result: dict[str, object] = {
        "kind": args.kind,
        "preset": args.preset,
        "net": cfg.resolved(),
        "params": count_parameters(build_network(cfg)),
        "size": args.size,
        "threads": args.threads,
        "torch": torch.__version__,
        "loadavg_1min_before": os.getloadavg()[0],  # other jobs on the cores skew timings
    }
    if args.forward:
        result.update(bench_forward(args))
    if args.train_iters > 0:
        result.update(bench_train(args))
    result["loadavg_1min_after"] = os.getloadavg()[0]
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
