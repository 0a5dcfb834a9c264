"""Peak memory of one call (see the ``benchmark`` package docstring for what is measured)."""

from __future__ import annotations

import resource
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

__all__ = ["measure_memory"]

_MIB = 1024.0 * 1024.0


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


def measure_memory(frame_fn: Callable[[], object], device: torch.device) -> dict[str, Any]:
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
