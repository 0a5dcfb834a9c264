"""One call from a radar BEV to an enhanced BEV, for every model kind.

Shared by the Enhancer (inference) and by validation during training, so that both see the
same sampling, clamping and FOV masking.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.core.samplers import get_sampler, make_denoiser
from radar_diffusion_ros.core.sde import MeanRevertingSDE

__all__ = ["generate_bev"]


def generate_bev(
    net: Callable[..., Tensor],
    sde: MeanRevertingSDE | None,
    cfg: Config,
    mu: Tensor,
    steps: int,
    generator: torch.Generator | None = None,
    sampler: str | None = None,
    fov: Tensor | None = None,
    bf16: bool | None = None,
) -> Tensor:
    """Enhanced BEV in [0, 1], shape of ``mu`` (B, 1, H, W), blank (0) outside ``fov``.

    Diffusion models run the reverse SDE from ``x_T = mu + lambda z`` with ``steps`` network
    evaluations; the RadarHD baseline is one pass (occupancy > 0.5 keeps its height).
    """
    use_bf16 = cfg.inference.bf16 if bf16 is None else bf16
    amp = torch.autocast(mu.device.type, dtype=torch.bfloat16, enabled=use_bf16)
    with torch.inference_mode(), amp:
        if cfg.model.kind == "radarhd":
            out = net(mu).float()
            occupied = torch.sigmoid(out[:, :1]) > 0.5
            x0 = torch.where(occupied, out[:, 1:2].clamp(1 / 255, 1.0), torch.zeros_like(mu))
        else:
            assert sde is not None, "a diffusion model needs its SDE"

            def fp32_net(x_t: Tensor, m: Tensor, t: Tensor) -> Tensor:
                return net(x_t, m, t).float()

            denoiser = make_denoiser(fp32_net, sde, cfg.model.prediction)
            run = get_sampler(sampler or cfg.inference.sampler)
            x0 = run(denoiser, sde, mu, steps, generator=generator)
        x0 = x0.float().clamp(0.0, 1.0)
        if fov is not None:
            x0 = x0 * fov
    return x0
