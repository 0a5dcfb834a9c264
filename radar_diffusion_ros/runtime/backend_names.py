"""The names of the inference backends and what each runs (no torch here: ``--help`` and the
benchmark's variant list read it; :mod:`radar_diffusion_ros.runtime.backends` builds them)."""

from __future__ import annotations

__all__ = ["BACKENDS", "RUNTIME_BACKENDS"]

BACKENDS: dict[str, str] = {
    "eager": "eager nn.Module rebuilt from the model, fp32 (reference)",
    "eager-bf16": "eager nn.Module, bf16 autocast",
    "torchscript": "TorchScript module as loaded, fp32",
    "torchscript-bf16": "TorchScript module as loaded, bf16 autocast (the portable fallback)",
    "compile": "torch.compile (inductor, freezing) of the eager network, fp32",
    "compile-bf16": "torch.compile (inductor, freezing) of the eager network, bf16 autocast",
    "ort": "onnxruntime CPU, fp32",
    "ort-int8": "onnxruntime CPU, static int8 QDQ (calibrated on simulated frames)",
    "openvino": "OpenVINO CPU, f32 inference precision",
    "openvino-bf16": "OpenVINO CPU, bf16 inference precision hint",
    "openvino-int8": "OpenVINO CPU, NNCF post-training int8 (calibrated on simulated frames)",
}
# The ones beyond the torch module itself (other runtimes, compiled or quantised graphs).
RUNTIME_BACKENDS = tuple(n for n in BACKENDS if not n.startswith(("eager", "torchscript")))
