"""The backend interface and the torch backends (TorchScript or eager, fp32 or bf16, compiled).

Every backend is a :class:`Backend`: an ``nn.Module`` without parameters with the signature
and output of the TorchScript module (see :mod:`radar_diffusion_ros.runtime.backends`), at a fixed
number of threads.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.errors import InputError

__all__ = ["Backend", "CompiledBackend", "TorchBackend", "check_threads", "time_vector"]


def check_threads(threads: int) -> int:
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise InputError(f"backend threads must be a positive integer, got {threads!r}")
    return int(threads)


def _set_torch_threads(threads: int) -> None:
    if torch.get_num_threads() != threads:
        torch.set_num_threads(threads)


def time_vector(t: Tensor | float | int, batch: int) -> Tensor:
    """``t`` as the float32 (B,) vector the ONNX graph takes (the network uses t.float())."""
    t = torch.as_tensor(t).detach().cpu().float().reshape(-1)
    if t.numel() == 1:
        return t.expand(batch).contiguous()
    if t.numel() != batch:
        raise InputError(f"t has {t.numel()} elements for a batch of {batch}")
    return t


class Backend(nn.Module):
    """A network callable with the TorchScript module's signature and float32 output."""

    name: str = "backend"

    def __init__(self, kind: str, threads: int, config: Config | None = None) -> None:
        super().__init__()
        if kind not in ("diffusion", "radarhd"):
            raise InputError(f"unknown model kind {kind!r}")
        self.kind = kind
        self.threads = check_threads(threads)
        self.config = config

    def _check_args(self, args: Sequence[Any]) -> None:
        want = 1 if self.kind == "radarhd" else 3
        if len(args) != want:
            sig = "(mu)" if self.kind == "radarhd" else "(x_t, mu, t)"
            raise InputError(f"a {self.kind} backend is called as net{sig}, got {len(args)} args")

    def extra_repr(self) -> str:
        return f"name={self.name!r}, kind={self.kind!r}, threads={self.threads}"


class TorchBackend(Backend):
    """A torch module (TorchScript or eager) at a thread count, in fp32 or bf16 autocast."""

    def __init__(
        self,
        module: nn.Module,
        kind: str,
        threads: int = 1,
        bf16: bool = False,
        name: str | None = None,
        config: Config | None = None,
    ) -> None:
        super().__init__(kind, threads, config)
        self.module = module.eval()
        self.bf16 = bool(bf16)
        self.name = name or ("torch-bf16" if bf16 else "torch")

    def forward(self, *args: Tensor) -> Tensor:
        self._check_args(args)
        _set_torch_threads(self.threads)
        device = args[0].device.type
        with torch.inference_mode(), torch.autocast(device, torch.bfloat16, enabled=self.bf16):
            return self.module(*args).float()


class CompiledBackend(TorchBackend):
    """``torch.compile`` of an eager network (inductor, ``freezing``: weights folded as
    constants and prepacked for oneDNN). Compiles on the first call per input shape (tens
    of seconds on 2 cores); ``dynamic=False`` so each shape gets a specialised kernel.
    The other arguments are :class:`TorchBackend`'s."""

    def __init__(self, net: nn.Module, *args: Any, **kwargs: Any) -> None:
        net = copy.deepcopy(net).float().eval()
        for p in net.parameters():
            p.requires_grad_(False)
        super().__init__(
            torch.compile(net, dynamic=False, options={"freezing": True}), *args, **kwargs
        )
