"""Forward latency and output agreement of the inference backends (:mod:`.backends`).

``compare_backends(model_path)`` times one network forward per backend and thread count on
the inputs the sampler really gives the network (simulated drive, the model's sampler and
step count, recorded from :func:`~radar_diffusion_ros.core.generate.generate`), and compares
every backend with the fp32 eager network:

- forward: the prediction as an x0 BEV in [0, 1] (``sde.x0_from_output``; radarhd: its
  height channel), thresholded at the model's ``inference.threshold`` (grey levels / 255):
  ``pixel_mismatch`` = pixels on one side of the threshold in exactly one of the two, over
  all pixels; ``occupancy_mismatch`` = the same over the pixels occupied in either (the
  ``benchmark`` definition); ``mean_abs_diff`` in grey levels over all pixels and over the
  occupied ones; for models with an occupancy output also the mismatch of
  ``sigmoid(logit) >= inference.occupancy_threshold``;
- end to end: the BEV of ``generate_bev`` (same seed), the way the Enhancer composes it.

A backend is *correct* when the worst frame of both is within the benchmark's
:class:`~radar_diffusion_ros.lab.benchmark.stats.Tolerance` (2 % occupancy mismatch and 2 grey
levels mean |diff| over occupied pixels). Timings are interleaved (repeat -> backend) so
that load from other processes spreads over all backends alike.

Run: ``python -m radar_diffusion_ros.lab.backend_bench [--threads 1 2] [--repeats 30]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.io_utils import atomic_write_text
from radar_diffusion_ros.lab.benchmark.stats import Tolerance, agreement, summarise
from radar_diffusion_ros.lab.calibration import make_measured_backend
from radar_diffusion_ros.runtime.backend_names import RUNTIME_BACKENDS
from radar_diffusion_ros.runtime.backends import BACKENDS, Backend, ModelSource
from radar_diffusion_ros.runtime.enhancer import SIM_MODEL_NAME, default_model_path

__all__ = [
    "BASELINE",
    "DEFAULT_BACKENDS",
    "REFERENCE",
    "Tolerance",
    "compare_backends",
    "format_backend_table",
    "forward_agreement",
    "forward_inputs",
    "main",
    "simulated_mus",
]

REFERENCE = "eager"
BASELINE = "torchscript-bf16"  # what the Enhancer runs today (inference.bf16 models)
# every backend but plain torch.compile (minutes of compilation for no gain, docs/backends.md)
DEFAULT_BACKENDS = (
    "eager",
    "torchscript",
    "torchscript-bf16",
    *(name for name in RUNTIME_BACKENDS if name != "compile"),
)


def _accepts(tol: Tolerance, agree: dict[str, float]) -> bool:
    """The benchmark's tolerance on this module's agreement (mean |diff| over occupied)."""
    return tol.accepts({**agree, "mean_abs_diff": agree["mean_abs_diff_occupied"]})


def simulated_mus(config: Config, frames: int = 4, sim_seed: int = 7) -> list[Tensor]:
    """Radar BEVs ``mu`` (1, 1, H, W) in [0, 1] of ``frames`` windows of a simulated drive."""
    from radar_diffusion_ros.lab.simulator import iter_frames
    from radar_diffusion_ros.runtime.pipeline import radar_bev

    n = config.bev.num_frames
    sim = list(iter_frames(frames + n - 1, seed=sim_seed))
    clouds, poses = [f.radar for f in sim], [f.T_odom_radar for f in sim]
    return [
        torch.from_numpy(
            radar_bev(clouds[i : i + n], poses[i : i + n], config.bev.in_radar_frame())
        )
        .float()
        .div(255.0)[None, None]
        for i in range(frames)
    ]


def forward_inputs(
    source: ModelSource, mus: Sequence[Tensor], seed: int = 0
) -> list[tuple[Tensor, ...]]:
    """The network inputs for the BEVs ``mus``: every call ``generate`` makes with the
    model's sampler and step count (fp32 eager network, seed ``seed``)."""
    from radar_diffusion_ros.core.generate import generate
    from radar_diffusion_ros.core.sde import MeanRevertingSDE

    cfg = source.config
    net = source.eager_network()
    calls: list[tuple[Tensor, ...]] = []

    def recording(*args: Tensor) -> Tensor:
        calls.append(tuple(a.detach().clone() for a in args))
        return net(*args)

    sde = MeanRevertingSDE(cfg.sde) if cfg.model.kind == "diffusion" else None
    for mu in mus:
        gen = torch.Generator().manual_seed(seed)
        generate(recording, sde, cfg, mu, cfg.inference.steps, gen, bf16=False)
    return calls


def _bev_of_output(
    out: Tensor, args: Sequence[Tensor], cfg: Config
) -> tuple[Tensor, Tensor | None]:
    """(x0 BEV in [0, 1], occupancy probability or None) of one raw network output."""
    if cfg.model.kind == "radarhd":
        return out[:, 1:2].clamp(0, 1), torch.sigmoid(out[:, :1])
    from radar_diffusion_ros.core.sde import MeanRevertingSDE

    pred, occ = (
        (out[:, :-1], torch.sigmoid(out[:, -1:])) if cfg.model.occupancy_head else (out, None)
    )
    x_t, mu, t = args
    t = torch.as_tensor(t).reshape(-1).long().expand(x_t.shape[0])
    x0 = MeanRevertingSDE(cfg.sde).x0_from_output(pred, x_t, mu, t, cfg.model.prediction)
    return x0.clamp(0, 1), occ


def _compare(ref: np.ndarray, out: np.ndarray, threshold: float) -> dict[str, float]:
    """Agreement of two BEVs in [0, 1]; ``threshold`` in grey levels: the benchmark's
    :func:`agreement` (occupied pixels) plus the share and mean difference over all pixels."""
    a = agreement(ref, out, threshold)
    grey_ref, grey_out = ref.astype(np.float64) * 255.0, out.astype(np.float64) * 255.0
    return {
        "pixel_mismatch": float(((grey_ref >= threshold) ^ (grey_out >= threshold)).mean()),
        "occupancy_mismatch": a["occupancy_mismatch"],
        "mean_abs_diff": float(np.abs(grey_ref - grey_out).mean()),
        "mean_abs_diff_occupied": a["mean_abs_diff"],
        "max_abs_diff": float(np.abs(grey_ref - grey_out).max()),
        "occupied_reference": a["occupied_reference"],
    }


def forward_agreement(
    ref: Tensor, out: Tensor, args: Sequence[Tensor], config: Config
) -> dict[str, float]:
    """Agreement of one backend's raw forward output with the reference's (see module doc)."""
    ref_x0, ref_occ = _bev_of_output(ref.float(), args, config)
    out_x0, out_occ = _bev_of_output(out.float(), args, config)
    agree = _compare(ref_x0.numpy(), out_x0.numpy(), config.inference.threshold)
    if ref_occ is not None and out_occ is not None:
        # the shipped operating point: the model's mount, a full buffer (as generate_bev)
        thr = config.inference.occupancy_threshold_at(
            config.bev.radar_height, None, config.bev.num_frames
        )
        agree["occupancy_prob_mismatch"] = float(
            ((ref_occ >= thr) ^ (out_occ >= thr)).float().mean()
        )
    return agree


_WORST = (
    "pixel_mismatch",
    "occupancy_mismatch",
    "mean_abs_diff",
    "mean_abs_diff_occupied",
    "max_abs_diff",
    "occupancy_prob_mismatch",
)


def _worst(rows: Sequence[dict[str, float]]) -> dict[str, float]:
    return {k: max(r[k] for r in rows) for k in _WORST if all(k in r for r in rows)}


def _end_to_end(backend: Backend, source: ModelSource, mus: Sequence[Tensor], seed: int) -> list:
    from radar_diffusion_ros.core.generate import generate_bev
    from radar_diffusion_ros.core.sde import MeanRevertingSDE

    cfg = source.config
    sde = MeanRevertingSDE(cfg.sde) if cfg.model.kind == "diffusion" else None
    outs = []
    for mu in mus:
        gen = torch.Generator().manual_seed(seed)
        outs.append(generate_bev(backend, sde, cfg, mu, cfg.inference.steps, gen, bf16=False))
    return outs


def compare_backends(
    model_path: str | Path | None = None,
    threads: Sequence[int] = (1, 2),
    repeats: int = 30,
    backends: Sequence[str] = DEFAULT_BACKENDS,
    checkpoint: str | Path | None = None,
    frames: int = 4,
    warmup: int = 3,
    seed: int = 0,
    tolerance: Tolerance | None = None,
    progress: bool = True,
) -> tuple[list[dict[str, Any]], str]:
    """Time one forward per backend and thread count on the real network inputs, check the
    agreement with fp32 eager; returns (rows, markdown table). A backend that cannot be
    built (missing package, compile failure) gets a row with ``error`` and no timing."""
    tol = tolerance or Tolerance()
    unknown = [b for b in backends if b not in BACKENDS]
    if unknown:
        raise InputError(f"unknown backend(s) {unknown}; valid: {', '.join(BACKENDS)}")
    if repeats < 1 or not threads or any(int(n) < 1 for n in threads):
        raise InputError("need repeats >= 1 and positive thread counts")
    names = [REFERENCE, *dict.fromkeys(b for b in backends if b != REFERENCE)]
    source = ModelSource.open(model_path or default_model_path(SIM_MODEL_NAME), checkpoint)
    cfg = source.config
    threads_before = torch.get_num_threads()
    torch.set_num_threads(int(threads[0]))
    mus = simulated_mus(cfg, frames)
    inputs = forward_inputs(source, mus, seed=seed)
    rows: list[dict[str, Any]] = []
    say = print if progress else (lambda *a, **k: None)
    try:
        for n_threads in threads:
            n_threads = int(n_threads)
            torch.set_num_threads(n_threads)
            built: dict[str, Backend] = {}
            info: dict[str, dict[str, Any]] = {}
            for name in names:
                t0 = time.perf_counter()
                try:
                    b = make_measured_backend(name, source, n_threads)
                    for i in range(warmup):  # oneDNN primitives, TorchScript profiling, compile
                        b(*inputs[i % len(inputs)])
                except Exception as exc:  # report it as a row; the others go on
                    info[name] = {"error": f"{type(exc).__name__}: {exc}"[:300]}
                    say(f"[{n_threads} threads] {name}: FAILED {info[name]['error']}", flush=True)
                    continue
                built[name] = b
                info[name] = {"setup_s": round(time.perf_counter() - t0, 2)}
                say(f"[{n_threads} threads] {name}: ready in {info[name]['setup_s']} s", flush=True)
            ref_out = [built[REFERENCE](*args) for args in inputs]
            ref_e2e = _end_to_end(built[REFERENCE], source, mus, seed)
            samples: dict[str, list[float]] = {name: [] for name in built}
            load_before = os.getloadavg()[0]
            for r in range(repeats):
                args = inputs[r % len(inputs)]
                for name, b in built.items():
                    t0 = time.perf_counter()
                    b(*args)
                    samples[name].append((time.perf_counter() - t0) * 1e3)
            load_after = os.getloadavg()[0]
            base_ms = float(np.median(samples[BASELINE])) if BASELINE in samples else math.nan
            for name in names:
                row: dict[str, Any] = {"backend": name, "threads": n_threads, **info[name]}
                b = built.get(name)
                if b is not None:
                    fwd = [
                        forward_agreement(ref, b(*args), args, cfg)
                        for ref, args in zip(ref_out, inputs, strict=True)
                    ]
                    e2e = [
                        _compare(a[0, 0].numpy(), o[0, 0].numpy(), cfg.inference.threshold)
                        for a, o in zip(ref_e2e, _end_to_end(b, source, mus, seed), strict=True)
                    ]
                    worst_fwd, worst_e2e = _worst(fwd), _worst(e2e)
                    stats = summarise(samples[name])
                    row.update(
                        {
                            **stats,
                            "speedup_vs_baseline": round(base_ms / stats["median_ms"], 2),
                            "forward": worst_fwd,
                            "end_to_end": worst_e2e,
                            "correct": _accepts(tol, worst_fwd) and _accepts(tol, worst_e2e),
                            "loadavg_1min": [load_before, load_after],
                        }
                    )
                rows.append(row)
            del built
    finally:
        torch.set_num_threads(threads_before)
    header = {
        "model": str(model_path or default_model_path(SIM_MODEL_NAME)),
        "steps": cfg.inference.steps,
        "threshold": cfg.inference.threshold,
        "tolerance": asdict(tol),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "repeats": repeats,
        "frames": len(inputs),
    }
    return rows, format_backend_table(rows, header)


def format_backend_table(
    rows: Sequence[dict[str, Any]], header: dict[str, Any] | None = None
) -> str:
    """Markdown table of :func:`compare_backends` rows."""
    lines = [
        "| backend | threads | forward median ms | p90 ms | vs torchscript-bf16 | "
        "px mismatch % | occ. mismatch % | mean abs diff (all / occ.) | e2e occ. mismatch % "
        "| e2e mean abs diff (occ.) | correct | setup s |",
        "|" + "---|" * 12,
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['backend']} | {r['threads']} | failed: {r['error']} |" + " |" * 9)
            continue
        f, e = r["forward"], r["end_to_end"]
        lines.append(
            "| "
            + " | ".join(
                [
                    r["backend"],
                    str(r["threads"]),
                    f"{r['median_ms']:.1f}",
                    f"{r['p90_ms']:.1f}",
                    f"{r['speedup_vs_baseline']:.2f}x",
                    f"{100 * f['pixel_mismatch']:.3f}",
                    f"{100 * f['occupancy_mismatch']:.2f}",
                    f"{f['mean_abs_diff']:.3f} / {f['mean_abs_diff_occupied']:.2f}",
                    f"{100 * e['occupancy_mismatch']:.2f}",
                    f"{e['mean_abs_diff_occupied']:.2f}",
                    "yes" if r["correct"] else "NO",
                    f"{r['setup_s']:.1f}",
                ]
            )
            + " |"
        )
    if header:
        tol = header["tolerance"]
        lines.append("")
        lines.append(
            f"model {header['model']}, {header['steps']} step(s), threshold "
            f"{header['threshold']:g} grey levels; {header['frames']} recorded forward inputs, "
            f"{header['repeats']} timed forwards per backend (interleaved); reference: fp32 "
            f"eager; correct = worst frame within {100 * tol['occupancy_mismatch']:g}"
            f" % occupancy mismatch and {tol['mean_abs_diff']:g} grey levels "
            f"mean |diff| (occupied pixels), forward and end to end; {header['machine']}"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m radar_diffusion_ros.lab.backend_bench")
    p.add_argument("--model", default=None, help="exported model (.ts or .onnx)")
    p.add_argument("--checkpoint", default=None, help="training checkpoint for the eager rebuild")
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--repeats", type=int, default=30)
    p.add_argument("--frames", type=int, default=4)
    p.add_argument("--backends", nargs="+", default=list(DEFAULT_BACKENDS), choices=list(BACKENDS))
    p.add_argument("--json", default=None, help="write the rows as JSON here")
    p.add_argument("--markdown", default=None, help="write the table here")
    args = p.parse_args(argv)
    rows, table = compare_backends(
        args.model,
        threads=args.threads,
        repeats=args.repeats,
        backends=args.backends,
        checkpoint=args.checkpoint,
        frames=args.frames,
    )
    print(table)
    if args.json:
        atomic_write_text(args.json, json.dumps(rows, indent=1) + "\n")
    if args.markdown:
        atomic_write_text(args.markdown, table + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
