"""Reverse-time samplers of the mean-reverting SDE (paper section III-C), k-diffusion style.

Every sampler has the same signature::

    sample_<name>(denoiser, sde, mu, steps, *, generator=None, callback=None, x_T=None) -> x_0

- ``denoiser(x_t, mu, t) -> x0_hat``: the network's estimate of the clean image, ``t`` a
  LongTensor (B,) of steps. Samplers only ever need x0_hat; the score and the noise estimate
  follow exactly from it (``MeanRevertingSDE`` conversions), so the network's
  parameterisation is handled once, by ``make_denoiser(net, sde, prediction)``.
- ``steps``: number of network evaluations; the visited steps are ``timesteps(T, steps)``.
- ``generator``: all noise (including ``x_T`` when not given) is drawn from it, so the same
  seed gives the same output.
- ``callback(i, n, x)``: called after each step ``i = 0..n-1`` with the new state.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from radar_diffusion_ros.core.sde import MeanRevertingSDE, randn_like
from radar_diffusion_ros.errors import ConfigError

__all__ = [
    "SAMPLERS",
    "Callback",
    "Denoiser",
    "Sampler",
    "get_sampler",
    "make_denoiser",
    "sample_fewstep_deterministic",
    "sample_fewstep_posterior",
    "sample_ode",
    "sample_posterior",
    "sample_sde",
    "timesteps",
]

Denoiser = Callable[[Tensor, Tensor, Tensor], Tensor]
Callback = Callable[[int, int, Tensor], None]
Sampler = Callable[..., Tensor]


def make_denoiser(
    net: Callable[[Tensor, Tensor, Tensor], Tensor], sde: MeanRevertingSDE, prediction: str
) -> Denoiser:
    """Wrap ``net(x_t, mu, t) -> raw output`` (in ``prediction``) as ``x0_hat``-returning."""

    def denoiser(x_t: Tensor, mu: Tensor, t: Tensor) -> Tensor:
        out = net(x_t, mu, t)
        return sde.x0_from_output(out.to(x_t.dtype), x_t, mu, t, prediction)

    return denoiser


def timesteps(T: int, N: int) -> list[int]:
    """``N + 1`` evenly spaced integer steps from ``T`` down to ``0``, strictly decreasing.

    Step k of N is ``round(k T / N)`` (half rounded up, in exact integer arithmetic), so for
    ``T % N == 0`` the stride is exactly ``T / N``.
    """
    if not 1 <= N <= T:
        raise ConfigError(f"sampling steps must be in 1..T={T}, got {N}")
    return [(2 * k * T + N) // (2 * N) for k in range(N, -1, -1)]


def _start(
    sde: MeanRevertingSDE, mu: Tensor, generator: torch.Generator | None, x_T: Tensor | None
) -> Tensor:
    return sde.prior_sample(mu, generator) if x_T is None else x_T


def _step_tensor(t: int, x: Tensor) -> Tensor:
    return torch.full((x.shape[0],), t, dtype=torch.long, device=x.device)


def _strided(T: int, steps: int, name: str) -> list[int]:
    if steps < 1 or T % steps != 0:
        raise ConfigError(f"{name}: steps must divide T={T} (evenly strided), got {steps}")
    return timesteps(T, steps)


def _score_loop(
    denoiser: Denoiser,
    sde: MeanRevertingSDE,
    mu: Tensor,
    ts: list[int],
    step: Callable[[Tensor, Tensor, Tensor, int], Tensor],
    generator: torch.Generator | None,
    callback: Callback | None,
    x_T: Tensor | None,
) -> Tensor:
    """Visit ``ts``; at each step turn x0_hat into the score and hand it to ``step``."""
    x = _start(sde, mu, generator, x_T)
    n = len(ts) - 1
    for i in range(n):
        t = _step_tensor(ts[i], x)
        score = sde.score_from_output(denoiser(x, mu, t), x, mu, t, "x0")
        x = step(x, score, t, ts[i + 1])
        if callback is not None:
            callback(i, n, x)
    return x


def sample_sde(
    denoiser: Denoiser,
    sde: MeanRevertingSDE,
    mu: Tensor,
    steps: int,
    *,
    generator: torch.Generator | None = None,
    callback: Callback | None = None,
    x_T: Tensor | None = None,
) -> Tensor:
    """Reverse SDE, Euler-Maruyama (paper eq. of the denoising process; IR-SDE's sampler):
    ``x_{t-1} = x_t - [theta_t (mu - x_t) - sigma_t^2 score] dt + sigma_t sqrt(dt) z``.

    ``steps`` must divide T; a stride k uses the integrated step (see
    ``MeanRevertingSDE.reverse_sde_step``). The last step is a plain EM step too, so the
    output keeps noise of about ``sigmabar`` of the last interval (~0.004 for steps = T).
    """
    ts = _strided(sde.T, steps, "sample_sde")

    def step(x: Tensor, score: Tensor, t: Tensor, s: int) -> Tensor:
        return sde.reverse_sde_step(x, score, mu, t, noise=randn_like(x, generator), s=s)

    return _score_loop(denoiser, sde, mu, ts, step, generator, callback, x_T)


def sample_ode(
    denoiser: Denoiser,
    sde: MeanRevertingSDE,
    mu: Tensor,
    steps: int,
    *,
    generator: torch.Generator | None = None,
    callback: Callback | None = None,
    x_T: Tensor | None = None,
) -> Tensor:
    """Probability-flow ODE, Euler: ``x_{t-1} = x_t - [theta_t (mu - x_t) - lambda^2 theta_t
    score] dt`` (deterministic given x_T; ``steps`` must divide T)."""
    ts = _strided(sde.T, steps, "sample_ode")

    def step(x: Tensor, score: Tensor, t: Tensor, s: int) -> Tensor:
        return sde.reverse_ode_step(x, score, mu, t, s=s)

    return _score_loop(denoiser, sde, mu, ts, step, generator, callback, x_T)


def _bridge_loop(
    denoiser: Denoiser,
    sde: MeanRevertingSDE,
    mu: Tensor,
    ts: list[int],
    eta: float,
    generator: torch.Generator | None,
    callback: Callback | None,
    x_T: Tensor | None,
) -> Tensor:
    """Shared loop of the posterior samplers: from t to s, with ``sigma = eta * std_{s|t}``,
    ``x_s = mu + C (x0_hat - mu) + sqrt(sigmabar_s^2 - sigma^2) eps_hat + sigma z``
    (``C = exp(-thetabar_s dt)``). For ``eta = 1`` this is exactly the OU-bridge posterior
    mean ``x*_s(x_t, x0_hat)`` plus ``std z`` (the coefficients coincide); for ``eta = 0`` it
    is the deterministic DDIM-like update. The last step (s = 0) returns x0_hat."""
    x = _start(sde, mu, generator, x_T)
    n = len(ts) - 1
    for i in range(n):
        t = _step_tensor(ts[i], x)
        x0_hat = denoiser(x, mu, t)
        s = ts[i + 1]
        if s == 0:
            x = x0_hat
        elif eta == 1.0:
            mean, std = sde.posterior(x, x0_hat, mu, t, s)
            x = mean + std * randn_like(x, generator)
        else:
            _, _, std = sde.posterior_coefficients(t, s, x)
            sigma = eta * std
            sb_s = sde.std(s, x)
            eps_hat = sde.noise_from_output(x0_hat, x, mu, t, "x0")
            x = sde.mean(x0_hat, mu, s) + torch.sqrt((sb_s**2 - sigma**2).clamp_min(0)) * eps_hat
            if eta > 0:
                x = x + sigma * randn_like(x, generator)
        if callback is not None:
            callback(i, n, x)
    return x


def sample_posterior(
    denoiser: Denoiser,
    sde: MeanRevertingSDE,
    mu: Tensor,
    steps: int,
    *,
    generator: torch.Generator | None = None,
    callback: Callback | None = None,
    x_T: Tensor | None = None,
) -> Tensor:
    """Posterior sampling over every step (IR-SDE follow-up work), ``steps`` must equal T:
    ``x_{t-1} = x*_{t-1}(x_t, x0_hat) + std_t z`` with
    ``std_t = lambda sqrt((1 - A^2)(1 - C^2) / (1 - B^2))``."""
    if steps != sde.T:
        raise ConfigError(
            f"sample_posterior: steps must equal T={sde.T}, got {steps} "
            "(use sample_fewstep_posterior for fewer steps)"
        )
    ts = timesteps(sde.T, steps)
    return _bridge_loop(denoiser, sde, mu, ts, 1.0, generator, callback, x_T)


def sample_fewstep_posterior(
    denoiser: Denoiser,
    sde: MeanRevertingSDE,
    mu: Tensor,
    steps: int,
    *,
    generator: torch.Generator | None = None,
    callback: Callback | None = None,
    x_T: Tensor | None = None,
) -> Tensor:
    """Posterior sampling over ``steps`` in 1..T evenly spaced steps, with the OU-bridge
    posterior between non-adjacent times t > s: ``x_s = x*_s(x_t, x0_hat) + std_{s|t} z``
    (``theta_t dt`` replaced by ``(thetabar_t - thetabar_s) dt``). Returns the last x0_hat."""
    ts = timesteps(sde.T, steps)
    return _bridge_loop(denoiser, sde, mu, ts, 1.0, generator, callback, x_T)


def sample_fewstep_deterministic(
    denoiser: Denoiser,
    sde: MeanRevertingSDE,
    mu: Tensor,
    steps: int,
    *,
    generator: torch.Generator | None = None,
    callback: Callback | None = None,
    x_T: Tensor | None = None,
) -> Tensor:
    """Deterministic few-step sampler (eta = 0, DDIM-like): ``x_s = mu + C (x0_hat - mu) +
    sigmabar_s eps_hat``, i.e. x0_hat re-noised to step s with the network's own noise
    estimate. Only ``x_T`` (or the generator's draw of it) is random."""
    ts = timesteps(sde.T, steps)
    return _bridge_loop(denoiser, sde, mu, ts, 0.0, generator, callback, x_T)


SAMPLERS: dict[str, Sampler] = {
    "sde": sample_sde,
    "ode": sample_ode,
    "posterior": sample_posterior,
    "fewstep_posterior": sample_fewstep_posterior,
    "fewstep_deterministic": sample_fewstep_deterministic,
}


def get_sampler(name: str) -> Sampler:
    """The sampler registered under ``name`` (see ``SAMPLERS``)."""
    try:
        return SAMPLERS[name]
    except KeyError:
        raise ConfigError(
            f"unknown sampler {name!r}; valid samplers are: {', '.join(SAMPLERS)}"
        ) from None
