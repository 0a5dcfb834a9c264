"""Variants, stages, tolerance and the pure arithmetic over samples and outputs."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from radar_diffusion_ros.runtime.backend_names import BACKENDS, RUNTIME_BACKENDS

__all__ = [
    "AGREE_KEYS",
    "BACKEND_VARIANTS",
    "DEFAULT_VARIANTS",
    "REFERENCE",
    "STAGES",
    "VARIANTS",
    "Tolerance",
    "agreement",
    "fastest_correct",
    "summarise",
    "worst",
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
    # radar_diffusion_ros.runtime.backends, built per thread count (they own their thread pools)
    **{name: BACKENDS[name] for name in RUNTIME_BACKENDS},
}
BACKEND_VARIANTS = RUNTIME_BACKENDS
DEFAULT_VARIANTS = ("fp32-eager", "torchscript", "torchscript-bf16", "openvino", "openvino-bf16")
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


AGREE_KEYS = ("max_abs_diff", "mean_abs_diff", "occupancy_mismatch")


def worst(agreements: Sequence[dict[str, float]]) -> dict[str, float]:
    return {k: max(a[k] for a in agreements) for k in AGREE_KEYS}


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
