"""The ONNX-based inference backends: ONNX Runtime and OpenVINO (optional extra ``fast``).

Same call as the TorchScript module (see :mod:`radar_diffusion_ros.runtime.backends`); both pad the
input to the network's multiple and crop the output, as the network itself does.
"""

from __future__ import annotations

import collections
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from radar_diffusion_ros.core.networks import pad_to_multiple
from radar_diffusion_ros.errors import InputError, ModelError
from radar_diffusion_ros.machine import cpu_capabilities
from radar_diffusion_ros.runtime.backend_base import Backend, time_vector

__all__ = ["OnnxRuntimeBackend", "OpenVINOBackend"]


def _required(calibration: Sequence[Sequence[Tensor]] | None) -> Sequence[Sequence[Tensor]]:
    """int8 quantisation needs representative inputs; the runtime has none of its own (the
    lab's ``calibration.calibration_inputs`` makes them from simulated frames)."""
    if not calibration:
        raise ModelError(
            "int8 backends need calibration inputs (radar_diffusion_ros.lab.calibration)"
        )
    return calibration


class _OnnxBackend(Backend):
    """Shared input handling: pad to the graph's size multiple, numpy feeds, crop."""

    def __init__(self, onnx_model: Any, threads: int) -> None:
        super().__init__(onnx_model.config.model.kind, threads, onnx_model.config)
        self.multiple = onnx_model.multiple
        self.input_names = onnx_model.inputs

    def _feeds(self, args: Sequence[Tensor]) -> tuple[dict[str, np.ndarray], int, int]:
        self._check_args(args)
        images = args[:-1] if self.kind == "diffusion" else args
        for a in images:
            if a.device.type != "cpu":
                raise InputError(f"the {self.name} backend runs on CPU; got a {a.device} tensor")
            if a.dim() != 4:
                raise InputError(f"expected (B, C, H, W) inputs, got shape {tuple(a.shape)}")
        h, w = int(images[0].shape[-2]), int(images[0].shape[-1])
        arrays = [
            np.ascontiguousarray(pad_to_multiple(a.detach().float(), self.multiple).numpy())
            for a in images
        ]
        if self.kind == "diffusion":
            arrays.append(time_vector(args[2], int(images[0].shape[0])).numpy())
        return dict(zip(self.input_names, arrays, strict=True)), h, w

    def _run(self, feeds: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError

    def forward(self, *args: Tensor) -> Tensor:
        feeds, h, w = self._feeds(args)
        out = torch.from_numpy(np.asarray(self._run(feeds), dtype=np.float32))
        return out[:, :, :h, :w]


class OnnxRuntimeBackend(_OnnxBackend):
    """onnxruntime's CPU execution provider at ``threads`` intra-op threads (one inter-op
    thread, sequential execution), all graph optimisations. ``int8``: static post-training
    quantisation (QDQ, int8 per-channel weights, uint8 activations, MinMax calibration on
    ``calibration``), done once at construction."""

    def __init__(
        self,
        onnx_model: Any,
        threads: int = 1,
        int8: bool = False,
        calibration: Sequence[Sequence[Tensor]] | None = None,
        spinning: bool = True,
    ) -> None:
        import onnxruntime as ort

        super().__init__(onnx_model, threads)
        self.name = "ort-int8" if int8 else "ort"
        data = onnx_model.data
        if int8:
            data = self._quantise(data, _required(calibration))
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = self.threads
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        if not spinning:  # kinder to other processes on a shared machine, slower per call
            opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self._session = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])

    def _quantise(self, data: bytes, calibration: Sequence[Sequence[Tensor]]) -> bytes:
        from onnxruntime.quantization import (
            CalibrationDataReader,
            QuantFormat,
            QuantType,
            quantize_static,
        )
        from onnxruntime.quantization.shape_inference import quant_pre_process

        feeds = [self._feeds(args)[0] for args in calibration]

        class Reader(CalibrationDataReader):
            def __init__(self) -> None:
                self._it = iter(feeds)

            def get_next(self) -> dict[str, np.ndarray] | None:
                return next(self._it, None)

        with tempfile.TemporaryDirectory(prefix="rd_ort_int8_") as tmp:
            src, pre, dst = (Path(tmp) / n for n in ("fp32.onnx", "pre.onnx", "int8.onnx"))
            src.write_bytes(data)
            try:
                quant_pre_process(str(src), str(pre), skip_symbolic_shape=True)
            except Exception:  # pre-processing is an optimisation only
                pre = src
            quantize_static(
                str(pre),
                str(dst),
                Reader(),
                quant_format=QuantFormat.QDQ,
                per_channel=True,
                activation_type=QuantType.QUInt8,
                weight_type=QuantType.QInt8,
                # Without VNNI, u8 x s8 products are summed in saturating 16-bit pairs
                # (vpmaddubsw); 7-bit weights keep those sums in range.
                reduce_range=not cpu_capabilities().vnni,
            )
            return dst.read_bytes()

    def _run(self, feeds: dict[str, np.ndarray]) -> np.ndarray:
        return self._session.run(None, feeds)[0]


class OpenVINOBackend(_OnnxBackend):
    """OpenVINO's CPU plugin: ``precision`` ``f32`` or ``bf16`` (the
    ``INFERENCE_PRECISION_HINT``; bf16 where native, f32 elsewhere), latency hint, one
    stream, ``threads`` inference threads. ``int8``: NNCF post-training quantisation of the
    graph first (calibrated on ``calibration``); needs the ``nncf`` package."""

    def __init__(
        self,
        onnx_model: Any,
        threads: int = 1,
        precision: str = "bf16",
        int8: bool = False,
        calibration: Sequence[Sequence[Tensor]] | None = None,
        cache_size: int = 4,
        properties: dict[str, Any] | None = None,
    ) -> None:
        import openvino as ov

        super().__init__(onnx_model, threads)
        if precision not in ("f32", "bf16"):
            raise InputError(f"OpenVINO precision must be f32 or bf16, got {precision!r}")
        self.precision = precision
        self.name = "openvino-int8" if int8 else f"openvino{'-bf16' if precision == 'bf16' else ''}"
        self._core = ov.Core()
        self._model = self._core.read_model(onnx_model.data)
        if int8:
            self._model = self._quantise(_required(calibration))
        # bf16 asked for where it is not native (or ONEDNN_MAX_CPU_ISA caps it away): f32, as
        # OpenVINO itself does on an AVX2 CPU; under the cap it would fail to compile instead.
        hint = precision if precision == "f32" or cpu_capabilities().native_bf16 else "f32"
        self.properties = {
            "INFERENCE_PRECISION_HINT": hint,
            "INFERENCE_NUM_THREADS": self.threads,
            "NUM_STREAMS": 1,
            "PERFORMANCE_HINT": "LATENCY",
            **(properties or {}),
        }
        self._compiled: collections.OrderedDict[tuple, Any] = collections.OrderedDict()
        self._cache_size = max(1, int(cache_size))

    def _quantise(self, calibration: Sequence[Sequence[Tensor]]) -> Any:
        try:
            import nncf
        except ImportError as exc:
            raise ModelError("openvino-int8 needs the 'nncf' package (pip install nncf)") from exc
        feeds = [self._feeds(args)[0] for args in calibration]
        return nncf.quantize(
            self._model,
            nncf.Dataset(feeds),
            preset=nncf.QuantizationPreset.PERFORMANCE,
            subset_size=len(feeds),
        )

    def _request(self, feeds: dict[str, np.ndarray]) -> Any:
        key = tuple((n, a.shape) for n, a in feeds.items())
        request = self._compiled.get(key)
        if request is None:
            model = self._model.clone()
            model.reshape({n: list(a.shape) for n, a in feeds.items()})
            compiled = self._core.compile_model(model, "CPU", self.properties)
            request = compiled.create_infer_request()
            self._compiled[key] = request
            while len(self._compiled) > self._cache_size:
                self._compiled.popitem(last=False)
        else:
            self._compiled.move_to_end(key)
        return request

    def _run(self, feeds: dict[str, np.ndarray]) -> np.ndarray:
        request = self._request(feeds)
        # The feeds are this call's own contiguous arrays and infer() is synchronous: no
        # input copy needed; the output is copied once, out of the request's buffer.
        request.infer(feeds, share_inputs=True, share_outputs=True)
        return request.get_output_tensor(0).data.copy()


# --- models and the factory -----------------------------------------------------------------
