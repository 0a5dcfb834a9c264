"""int8 calibration for the lab's backend measurements: network inputs from a simulated drive,
and backends built with them (the runtime's int8 backends take calibration, never make it)."""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from radar_diffusion_ros.config import Config
from radar_diffusion_ros.runtime.backends import Backend, ModelSource, make_backend

__all__ = ["calibration_inputs", "make_measured_backend"]


def calibration_inputs(
    config: Config, frames: int = 8, seed: int = 11, sim_seed: int = 5
) -> list[tuple[Tensor, ...]]:
    """Network inputs for int8 calibration from a simulated drive in the model's BEV
    geometry: radar BEVs ``mu`` and, for diffusion models, ``x_t`` from the forward SDE of
    the simulated LiDAR BEV (``q_sample``) at steps spread over ``[1, T]``, half of them
    the prior at ``t = T`` (the sampler's first evaluation; with 1 step the only one)."""
    from radar_diffusion_ros.core.sde import MeanRevertingSDE
    from radar_diffusion_ros.lab.simulator import iter_frames
    from radar_diffusion_ros.runtime.pipeline import lidar_bev, radar_bev

    def image(a: np.ndarray) -> Tensor:
        return torch.from_numpy(a).float().div(255.0)[None, None]

    n = config.bev.num_frames
    sim = list(iter_frames(frames + n - 1, seed=sim_seed))
    clouds, poses = [f.radar for f in sim], [f.T_odom_radar for f in sim]
    bev = config.bev.in_radar_frame()
    mus = [image(radar_bev(clouds[i : i + n], poses[i : i + n], bev)) for i in range(frames)]
    if config.model.kind == "radarhd":
        return [(mu,) for mu in mus]
    sde = MeanRevertingSDE(config.sde)
    gen = torch.Generator().manual_seed(seed)
    T = config.sde.T
    out = []
    for i, mu in enumerate(mus):
        if i % 2 == 0:
            t = torch.tensor([T])
            x_t = sde.prior_sample(mu, gen)
        else:
            f = sim[i + n - 1]
            x0 = image(lidar_bev(f.lidar, f.T_radar_lidar, bev, config.ground))
            t = torch.tensor([max(1, round(T * i / frames))])
            noise = torch.randn(mu.shape, generator=gen)
            x_t = sde.q_sample(x0, mu, t, noise)
        out.append((x_t, mu, t))
    return out


def make_measured_backend(name: str, source: ModelSource, threads: int) -> Backend:
    """``make_backend`` for a measurement: int8 backends calibrated on simulated frames."""
    calibration = calibration_inputs(source.config) if name.endswith("int8") else None
    return make_backend(name, source, threads, calibration=calibration)
