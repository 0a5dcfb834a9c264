"""What the CPU does natively, and what a measurement ran on.

``cpu_capabilities()`` decides precision. Training autocasts to bf16 where the CPU has it in
hardware (AMX or AVX512-BF16; elsewhere oneDNN emulates it, 10x slower than fp32 on AVX2).
Inference runs fp32 by default on every CPU: bf16 is 1.2-3x faster there, but its output
left the benchmark's 2-grey-level tolerance on both kinds measured (AMX,
``git show 2e26798:docs/benchmark/forward_s8.json``: 4.0; AVX512-BF16,
``git show 53e7ccd:docs/benchmark/avx512bf16_fast10``: 3.03; ``docs/decisions.md``), so it
is a backend asked for by name and the model card's figures hold on every CPU. int8
is exact only with VNNI (without it 8-bit dot products saturate, so weights are quantised to 7
bits). ``ONEDNN_MAX_CPU_ISA`` caps what counts as native, as it caps oneDNN inside torch, so
one variable emulates an AVX2 machine for the whole project. ``machine_info`` is the record
the benchmarks and the paper suite store beside their numbers.
"""

from __future__ import annotations

import functools
import os
import platform
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["CpuCapabilities", "bf16_inference", "cpu_capabilities", "machine_info"]

# oneDNN's ISA names in ascending order (ONEDNN_MAX_CPU_ISA takes one of them).
_ISA_ORDER = (
    "SSE41",
    "AVX",
    "AVX2",
    "AVX2_VNNI",
    "AVX2_VNNI_2",
    "AVX512_CORE",
    "AVX512_CORE_VNNI",
    "AVX512_CORE_BF16",
    "AVX10_1_512",
    "AVX512_CORE_FP16",
    "AVX10_1_512_AMX",
    "AVX512_CORE_AMX",
    "AVX10_1_512_AMX_FP16",
    "AVX512_CORE_AMX_FP16",
)
_ISA_RANK = {name: i for i, name in enumerate(_ISA_ORDER)}
_BF16_FLAGS = ("amx_bf16", "avx512_bf16")
_VNNI_FLAGS = ("avx512_vnni", "avx_vnni", "amx_int8")


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _all_cpu_flags() -> frozenset[str]:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def _cpu_flags() -> list[str]:
    return sorted(
        f for f in _all_cpu_flags() if f.startswith(("avx512", "amx", "avx2", "avx_vnni"))
    )


@dataclass(frozen=True)
class CpuCapabilities:
    """What this CPU runs natively, capped by ``ONEDNN_MAX_CPU_ISA`` when it is set."""

    model: str
    flags: frozenset[str]
    isa_cap: str | None = None  # ONEDNN_MAX_CPU_ISA, upper-cased; None: no cap

    def _allowed(self, isa: str) -> bool:
        if self.isa_cap is None or self.isa_cap in ("ALL", "DEFAULT"):
            return True
        cap = _ISA_RANK.get(self.isa_cap)
        return cap is not None and cap >= _ISA_RANK[isa]

    @property
    def native_bf16(self) -> bool:
        """bf16 matrix maths in hardware (AMX-BF16 or AVX512-BF16), not emulated."""
        return any(f in self.flags for f in _BF16_FLAGS) and self._allowed("AVX512_CORE_BF16")

    @property
    def amx(self) -> bool:
        """AMX-BF16 tiles (bf16 and int8 matrix maths several times faster than AVX-512)."""
        return "amx_bf16" in self.flags and self._allowed("AVX512_CORE_AMX")

    @property
    def vnni(self) -> bool:
        """8-bit dot products without saturation (AVX512-VNNI, AVX-VNNI or AMX-INT8)."""
        if "avx_vnni" in self.flags and self._allowed("AVX2_VNNI"):
            return True
        return any(f in self.flags for f in _VNNI_FLAGS) and self._allowed("AVX512_CORE_VNNI")

    @property
    def isa(self) -> str:
        """The widest ISA in use, as oneDNN names it (after the cap)."""
        if self.amx:
            return "AVX512_CORE_AMX"
        if "avx512_bf16" in self.flags and self._allowed("AVX512_CORE_BF16"):
            return "AVX512_CORE_BF16"
        if "avx512f" in self.flags and self._allowed("AVX512_CORE"):
            return "AVX512_CORE"
        if "avx2" in self.flags and self._allowed("AVX2"):
            return "AVX2"
        return "SSE41"

    def describe(self) -> str:
        """One line for logs: the CPU, its ISA and what it does natively."""
        cap = f", capped by ONEDNN_MAX_CPU_ISA={self.isa_cap}" if self.isa_cap else ""
        bf16 = "native bf16" if self.native_bf16 else "no native bf16"
        if self.amx:
            bf16 += ", AMX"
        int8 = "VNNI int8" if self.vnni else "no VNNI"
        return f"{self.model} ({self.isa}{cap}; {bf16}, {int8})"


def _isa_cap() -> str | None:
    cap = os.environ.get("ONEDNN_MAX_CPU_ISA") or os.environ.get("DNNL_MAX_CPU_ISA")
    return cap.strip().upper() if cap and cap.strip() else None


@functools.cache
def _capabilities(cap: str | None) -> CpuCapabilities:
    return CpuCapabilities(_cpu_model(), _all_cpu_flags(), cap)


def cpu_capabilities() -> CpuCapabilities:
    """This machine's CPU (read once; the cap is read from the environment at each call)."""
    return _capabilities(_isa_cap())


def bf16_inference(device: torch.device | str = "cpu") -> bool:
    """True where a model that allows bf16 runs it by default: CUDA with bf16. Never on a CPU
    (module docstring): there bf16 is a backend asked for by name."""
    device = torch.device(device)
    return device.type == "cuda" and bool(torch.cuda.is_bf16_supported())


def machine_info(device: torch.device) -> dict[str, Any]:
    """What the numbers were measured on."""
    try:
        affinity = sorted(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        affinity = []
    info: dict[str, Any] = {
        "cpu_model": _cpu_model(),
        "cpu_flags": _cpu_flags(),
        "cpu_isa": (caps := cpu_capabilities()).isa,
        "onednn_max_cpu_isa": caps.isa_cap,
        "native_bf16": caps.native_bf16,
        "amx": caps.amx,
        "vnni": caps.vnni,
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
