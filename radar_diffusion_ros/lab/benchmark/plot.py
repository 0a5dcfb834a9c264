"""The benchmark result as a latency-vs-steps figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from radar_diffusion_ros.io_utils import save_figure

__all__ = ["write_plot"]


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
    save_figure(fig, path)
    return path
