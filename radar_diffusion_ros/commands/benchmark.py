"""`radar-diffusion benchmark`: per-stage latency, memory and agreement of model variants."""

from __future__ import annotations

import argparse

from radar_diffusion_ros.runtime.backend_names import RUNTIME_BACKENDS

# Kept here so that --help needs no torch; test_benchmark checks them against the library.
VARIANT_NAMES = (
    "fp32-eager",
    "bf16-eager",
    "torchscript",
    "torchscript-bf16",
    "torchscript-cl",
    "torchscript-bf16-cl",
    *RUNTIME_BACKENDS,  # the inference backends of radar_diffusion_ros.runtime.backends
)
DEFAULT_VARIANTS = ("fp32-eager", "torchscript", "torchscript-bf16", "openvino", "openvino-bf16")
DEFAULT_MAX_MISMATCH = 0.02
DEFAULT_MAX_MEAN_DIFF = 2.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "benchmark",
        help="per-stage latency, peak memory and output agreement of inference backends "
        "(eager, TorchScript, bf16, OpenVINO, ONNX Runtime, ...) at several step and thread "
        "counts",
        description="Runs the Enhancer's real path (aggregate, rasterise, sampling, decode) "
        "plus the PointCloud2 message on simulated 5-frame inputs (no dataset needed), for "
        "each thread count, step count and variant; median and p90 over repeats after "
        "warm-up. fp32-eager is always run as the speed and correctness reference. Writes "
        "OUT/benchmark.json (machine, settings, every sample) and OUT/benchmark.png, and "
        "prints a table with the fastest variant whose output agrees with fp32-eager "
        "(-cl variants: the network re-scripted with channels_last weights and inputs).",
    )
    p.add_argument("--model", default=None, help="exported .ts or training .pt (default: shipped)")
    p.add_argument(
        "--steps", type=int, nargs="+", default=None, help="sampling steps (default 1 5 10)"
    )
    p.add_argument(
        "--threads", type=int, nargs="+", default=None, help="thread counts (default 1 2)"
    )
    p.add_argument(
        "--node",
        action="store_true",
        help="time the radar_enhancer node as its own process instead (DDS on loopback): "
        "latency from radar publish to enhanced cloud, rates, dropped frames and the node's "
        "per-stage medians from /diagnostics, per --rates; writes OUT/node.json",
    )
    p.add_argument("--rates", type=float, nargs="+", default=[13.0], help="--node: input Hz")
    pin = "--node: pin the node to N CPUs (and threads), the client to the rest; its CPU time"
    p.add_argument("--cores", type=int, default=0, help=pin + " per frame is reported")
    p.add_argument("--duration", type=float, default=10.0, help="--node: seconds per rate")
    p.add_argument("--backend", default="auto", help="--node: the node's backend parameter")
    p.add_argument(
        "--latency-budget",
        type=float,
        default=0.0,
        help="--node: the node's latency_budget in s (0: off); with --steps N the governor "
        "runs up to N steps and lowers them under load; node.json says how many ran",
    )
    p.add_argument(
        "--variants",
        nargs="+",
        default=list(DEFAULT_VARIANTS),
        choices=VARIANT_NAMES,
        metavar="VARIANT",
        help=f"backends to time (default: {' '.join(DEFAULT_VARIANTS)}; a default one whose "
        "runtime is not installed is left out)",
    )
    p.add_argument("--frames", type=int, default=4, help="distinct input frames per repeat")
    p.add_argument("--repeats", type=int, default=5, help="timed passes over the frames")
    p.add_argument("--warmup", type=int, default=2, help="untimed frames per configuration")
    p.add_argument("--out", default="benchmark_output", help="output folder")
    p.add_argument("--device", default="cpu", help="cpu or cuda[:N]")
    p.add_argument("--seed", type=int, default=0, help="sampling seed (same for all variants)")
    p.add_argument("--sim-seed", type=int, default=7, help="seed of the simulated drive")
    p.add_argument(
        "--max-mismatch",
        type=float,
        default=DEFAULT_MAX_MISMATCH,
        help="correct: worst-frame fraction of occupied pixels that differ (default %(default)s)",
    )
    p.add_argument(
        "--max-mean-diff",
        type=float,
        default=DEFAULT_MAX_MEAN_DIFF,
        help="correct: worst-frame mean |diff| in grey levels on occupied pixels "
        "(default %(default)s)",
    )
    p.add_argument(
        "--quiet",
        "--no-progress",
        dest="progress",
        action="store_false",
        help="no progress bar (--quiet, as in the other commands)",
    )
    p.set_defaults(func=run)


def run_node(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    from radar_diffusion_ros.errors import InputError

    if args.duration <= 0 or any(r <= 0 for r in args.rates):
        raise InputError("benchmark --node: rates and duration must be positive")
    if args.cores < 0:
        raise InputError("benchmark --node: --cores must be >= 0 (0: not pinned)")
    if not args.latency_budget >= 0:
        raise InputError("benchmark --node: --latency-budget must be >= 0 s")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # before rclpy starts
    domain = int(os.environ.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 30)))

    from radar_diffusion_ros.ros.node_bench import (
        format_node_table,
        run_node_benchmark,
        write_node_report,
    )

    results = run_node_benchmark(
        domain,
        model=args.model,
        rates=args.rates,
        duration=args.duration,
        steps=(args.steps or [0])[0],
        threads=(args.threads or [0])[0],
        backend=args.backend,
        latency_budget=args.latency_budget,
        progress=print if args.progress else None,
        cores=args.cores,
    )
    out = write_node_report(results, Path(args.out) / "node.json")
    from radar_diffusion_ros.machine import cpu_capabilities

    print(f"CPU: {cpu_capabilities().describe()}")
    print(format_node_table(results))
    print(f"wrote {out}")
    return 0


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    if args.node:
        return run_node(args)

    from radar_diffusion_ros.lab.benchmark import (
        format_table,
        run_benchmark,
        write_json,
        write_plot,
    )
    from radar_diffusion_ros.lab.benchmark.stats import Tolerance

    result = run_benchmark(
        model=args.model,
        steps=args.steps or [1, 5, 10],
        threads=args.threads or [1, 2],
        variants=args.variants,
        frames=args.frames,
        repeats=args.repeats,
        warmup=args.warmup,
        device=args.device,
        seed=args.seed,
        sim_seed=args.sim_seed,
        tolerance=Tolerance(args.max_mismatch, args.max_mean_diff),
        progress=args.progress,
    )
    out = Path(args.out)
    write_json(result, out / "benchmark.json")
    write_plot(result, out / "benchmark.png")
    m = result["machine"]
    print(
        f"{m['cpu_model']} ({m['cpu_isa']}, flags {' '.join(m['cpu_flags'])}), "
        f"{m['logical_cores']} logical cores (affinity {m['cpu_affinity']}), "
        f"torch {m['torch']}, device {m['device']}"
    )
    mod = result["model"]
    print(
        f"model {mod['path']}: {mod['network_gflop']} GFLOP per forward; Enhancer default "
        f"backend {mod['enhancer_default_variant']} ({mod['enhancer_default_why']})"
    )
    print(format_table(result))
    print(f"wrote {out / 'benchmark.json'} and {out / 'benchmark.png'}")
    return 0
