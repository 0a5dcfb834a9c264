"""The benchmark result as a markdown table and as JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from radar_diffusion_ros.io_utils import atomic_write_text

__all__ = ["format_table", "write_json"]


def _fmt(v: float | None, digits: int = 1) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def format_table(result: dict[str, Any]) -> str:
    """Markdown table of medians (ms) plus the fastest-correct summary lines."""
    head = (
        "| threads | steps | backend | e2e median | e2e p90 | aggregate | rasterise | step "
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
