"""Mean-reverting SDE (IR-SDE) of the paper, sections III-B to III-D.

Forward process ``dx = theta_t (mu - x) dt + sigma_t dw`` with ``sigma_t^2 / theta_t = 2 lambda^2``
on images in [0, 1]: ``x(0)`` is the LiDAR BEV, ``mu`` the radar BEV, and ``x(T)`` is ``mu`` plus
Gaussian noise of std ``lambda``. Time is discrete, steps ``t = 0..T``; ``theta`` is piecewise
constant (``theta_t`` on the interval ending at step ``t``), so every marginal and bridge below
is exact, not an approximation of the continuous SDE.

Everything is explicit: ``mu`` and the step indices ``t`` (LongTensor of shape (B,), or a
Python int for the whole batch) are arguments, randomness comes in as tensors or a
``torch.Generator``. The schedule lives in non-persistent float64 buffers (derived from the
config, so they never enter a checkpoint) and moves with ``.to(device)``; per-step
coefficients are gathered in float64 and cast to the images' dtype.

Network parameterisations (``ModelConfig.prediction``), with ``a_t = exp(-thetabar_t dt)``,
``s_t = sigmabar_t / lambda`` (``a_t^2 + s_t^2 = 1`` exactly) and
``x_t = mu + a_t (x0 - mu) + sigmabar_t eps``:

- ``noise``: ``eps`` (the paper's choice); score ``= -eps / sigmabar_t``.
- ``x0``: the clean LiDAR BEV.
- ``v``: ``v = a_t eps - s_t (x0 - mu) / lambda``, i.e. the usual v of a variance-preserving
  process applied to the normalised residual ``(x - mu) / lambda``. It inverts as
  ``x0 = mu + a_t (x_t - mu) - sigmabar_t v`` and ``eps = s_t (x_t - mu) / lambda + a_t v``,
  and has unit variance at every t when ``(x0 - mu) / lambda`` does.

Usage (training and inference)::

    sde = MeanRevertingSDE(cfg.sde).to(device)
    t = sde.sample_t(batch, generator=g, device=device)          # uniform in 1..T
    noise = randn_like(x0, g)
    x_t = sde.q_sample(x0, mu, t, noise)
    out = net(x_t, mu, t)
    target = sde.training_target(x0, mu, t, noise, "noise")     # for a plain regression loss
    x0_hat = sde.x0_from_output(out, x_t, mu, t, "noise")

    # one reverse step t -> t-1 (Euler-Maruyama), and the optimal state it should reach
    score = sde.score_from_output(out, x_t, mu, t, "noise")
    x_prev = sde.reverse_sde_step(x_t, score, mu, t, noise=randn_like(x_t, g))
    x_star = sde.optimal_reverse_state(x_t, x0, mu, t)
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from radar_diffusion_ros.config import SDEConfig
from radar_diffusion_ros.errors import ConfigError

__all__ = ["PREDICTIONS", "MeanRevertingSDE", "randn_like", "theta_schedule"]

PREDICTIONS = ("noise", "x0", "v")


def randn_like(x: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """Standard normal noise shaped like ``x``, reproducible through ``generator``.

    ``torch.randn_like`` takes no generator; this draws on the generator's device and moves
    the result, so a CPU generator gives the same numbers whatever device ``x`` is on.
    """
    device = generator.device if generator is not None else x.device
    z = torch.randn(x.shape, generator=generator, device=device, dtype=x.dtype)
    return z.to(x.device)


def theta_schedule(T: int, schedule: str) -> Tensor:
    """The T + 1 values ``theta_0..theta_T`` (float64); ``theta_0`` never enters thetabar.

    - ``cosine`` (IR-SDE default): with ``S = T + 2`` and ``s = 0.008``,
      ``abar(k) = cos^2(((k / S) + s) / (1 + s) * pi / 2) / abar(0)`` for ``k = 0..S`` and
      ``theta_i = 1 - abar(i)`` for ``i = 1..T+1`` (rising from ~0 to ~1).
    - ``linear``: evenly from ``1e-4 * 1000 / (T + 1)`` to ``0.02 * 1000 / (T + 1)``.
    - ``constant``: all ones.
    The absolute scale does not matter: ``dt`` is chosen so that ``exp(-thetabar_T dt) = eps``.
    """
    if schedule == "cosine":
        S = T + 2
        s = 0.008
        k = torch.arange(S + 1, dtype=torch.float64)
        abar = torch.cos(((k / S) + s) / (1 + s) * math.pi * 0.5) ** 2
        abar = abar / abar[0]
        return 1.0 - abar[1:-1]
    if schedule == "linear":
        scale = 1000.0 / (T + 1)
        return torch.linspace(scale * 1e-4, scale * 0.02, T + 1, dtype=torch.float64)
    if schedule == "constant":
        return torch.ones(T + 1, dtype=torch.float64)
    raise ConfigError(f"sde.schedule: unknown schedule {schedule!r}; use cosine, linear, constant")


def _check_prediction(prediction: str) -> None:
    if prediction not in PREDICTIONS:
        raise ConfigError(
            f"model.prediction: {prediction!r} is not one of {', '.join(map(repr, PREDICTIONS))}"
        )


class MeanRevertingSDE(torch.nn.Module):
    """Discrete mean-reverting SDE: schedule, marginals, bridges, reverse steps, conversions.

    Attributes: ``T`` (int), ``lambda_`` (float, stationary std), ``dt`` (float), and the
    float64 buffers ``thetas``, ``thetas_cumsum`` (thetabar), ``sigmas``, ``sigma_bars``,
    ``decays`` (``exp(-thetabar_t dt)``), each of length T + 1 indexed by the step.
    """

    thetas: Tensor
    thetas_cumsum: Tensor
    sigmas: Tensor
    sigma_bars: Tensor
    decays: Tensor

    def __init__(self, cfg: SDEConfig | None = None) -> None:
        super().__init__()
        cfg = cfg if cfg is not None else SDEConfig()
        cfg.validate()
        self.T = int(cfg.T)
        self.lambda_ = float(cfg.lambda_)
        self.eps = float(cfg.eps)
        self.schedule = cfg.schedule
        thetas = theta_schedule(self.T, cfg.schedule)
        thetas_cumsum = torch.cumsum(thetas, 0) - thetas[0]
        self.dt = -math.log(self.eps) / float(thetas_cumsum[-1])
        lam2 = self.lambda_**2
        sigmas = torch.sqrt(2.0 * lam2 * thetas)
        sigma_bars = torch.sqrt(-lam2 * torch.expm1(-2.0 * thetas_cumsum * self.dt))
        decays = torch.exp(-thetas_cumsum * self.dt)
        for name, buf in (
            ("thetas", thetas),
            ("thetas_cumsum", thetas_cumsum),
            ("sigmas", sigmas),
            ("sigma_bars", sigma_bars),
            ("decays", decays),
        ):
            self.register_buffer(name, buf, persistent=False)

    def extra_repr(self) -> str:
        return f"T={self.T}, lambda={self.lambda_:.5f}, dt={self.dt:.5f}, schedule={self.schedule}"

    # --- indexing helpers ----------------------------------------------------------------

    def _steps(self, t: Tensor | int, x: Tensor) -> Tensor:
        """``t`` as a LongTensor (B,) on the buffers' device."""
        dev = self.thetas.device
        if isinstance(t, int):
            return torch.full((x.shape[0],), t, dtype=torch.long, device=dev)
        return t.to(device=dev, dtype=torch.long).reshape(-1)

    @staticmethod
    def _view(coef: Tensor, x: Tensor) -> Tensor:
        """Per-sample float64 coefficient (B,) -> x's dtype/device, broadcastable to x."""
        return coef.to(device=x.device, dtype=x.dtype).reshape(-1, *([1] * (x.ndim - 1)))

    def _coef(self, buf: Tensor, t: Tensor | int, x: Tensor) -> Tensor:
        return self._view(buf[self._steps(t, x)], x)

    # --- forward process -----------------------------------------------------------------

    def sample_t(
        self,
        batch: int,
        generator: torch.Generator | None = None,
        device: torch.device | str | None = None,
    ) -> Tensor:
        """Training steps, uniform in 1..T, LongTensor (batch,) on ``device``."""
        gen_device = generator.device if generator is not None else self.thetas.device
        t = torch.randint(1, self.T + 1, (batch,), generator=generator, device=gen_device)
        return t.to(device if device is not None else self.thetas.device)

    def mean(self, x0: Tensor, mu: Tensor, t: Tensor | int) -> Tensor:
        """Marginal mean ``m_t = mu + (x0 - mu) exp(-thetabar_t dt)``."""
        return mu + (x0 - mu) * self._coef(self.decays, t, x0)

    def std(self, t: Tensor | int, like: Tensor) -> Tensor:
        """Marginal std ``sigmabar_t = lambda sqrt(1 - exp(-2 thetabar_t dt))``, shaped to
        broadcast against ``like``."""
        return self._coef(self.sigma_bars, t, like)

    def q_sample(self, x0: Tensor, mu: Tensor, t: Tensor | int, noise: Tensor) -> Tensor:
        """``x_t = m_t + sigmabar_t * noise``: an exact draw of the forward marginal."""
        return self.mean(x0, mu, t) + self.std(t, x0) * noise

    def prior_sample(self, mu: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """Start of sampling, ``x_T = mu + lambda * N(0, I)``."""
        return mu + self.lambda_ * randn_like(mu, generator)

    # --- Gaussian bridge (posterior of the forward process) ------------------------------

    def posterior_coefficients(
        self, t: Tensor | int, s: Tensor | int, like: Tensor
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``(c_t, c_0, std)`` with ``x_s | x_t, x0 ~ N(mu + c_t (x_t - mu) + c_0 (x0 - mu),
        std^2)`` for ``0 <= s <= t``, ``t >= 1``.

        With ``A = exp(-(thetabar_t - thetabar_s) dt)``, ``B = exp(-thetabar_t dt)``,
        ``C = exp(-thetabar_s dt)`` (so ``B = A C``):
        ``c_t = A (1 - C^2) / (1 - B^2)``, ``c_0 = C (1 - A^2) / (1 - B^2)``,
        ``std = lambda sqrt((1 - A^2)(1 - C^2) / (1 - B^2))`` — Gaussian conditioning of
        ``x_s ~ N(m_s, sigmabar_s^2)`` on ``x_t = mu + A (x_s - mu) + N(0, lambda^2 (1 - A^2))``.
        For ``s = t - 1`` this is IR-SDE's optimal reverse state x*_{t-1}; for ``s = 0`` it is
        ``x0`` with std 0. Computed in float64, then cast to ``like``'s dtype.
        """
        ti = self._steps(t, like)
        si = self._steps(s, like)
        tb_t = self.thetas_cumsum[ti] * self.dt
        tb_s = self.thetas_cumsum[si] * self.dt
        one_minus_a2 = -torch.expm1(-2.0 * (tb_t - tb_s))
        one_minus_b2 = -torch.expm1(-2.0 * tb_t)
        one_minus_c2 = -torch.expm1(-2.0 * tb_s)
        a = torch.exp(-(tb_t - tb_s))
        c = torch.exp(-tb_s)
        c_t = a * one_minus_c2 / one_minus_b2
        c_0 = c * one_minus_a2 / one_minus_b2
        var = (one_minus_a2 * one_minus_c2 / one_minus_b2).clamp_min(0.0)
        std = self.lambda_ * torch.sqrt(var)
        return self._view(c_t, like), self._view(c_0, like), self._view(std, like)

    def posterior(
        self, x_t: Tensor, x0: Tensor, mu: Tensor, t: Tensor | int, s: Tensor | int
    ) -> tuple[Tensor, Tensor]:
        """Mean and std (broadcastable (B,1,1,1)) of ``x_s | x_t, x0`` for ``s < t``."""
        c_t, c_0, std = self.posterior_coefficients(t, s, x_t)
        return mu + c_t * (x_t - mu) + c_0 * (x0 - mu), std

    def optimal_reverse_state(self, x_t: Tensor, x0: Tensor, mu: Tensor, t: Tensor | int) -> Tensor:
        """``x*_{t-1} = A (1-C^2)/(1-B^2) (x_t - mu) + C (1-A^2)/(1-B^2) (x0 - mu) + mu`` with
        ``A = e^{-theta_t dt}``, ``B = e^{-thetabar_t dt}``, ``C = e^{-thetabar_{t-1} dt}``:
        the mean of the one-step posterior, the target of the paper's matching loss."""
        ti = self._steps(t, x_t)
        return self.posterior(x_t, x0, mu, ti, ti - 1)[0]

    # --- parameterisation conversions ----------------------------------------------------

    def x0_from_output(
        self, out: Tensor, x_t: Tensor, mu: Tensor, t: Tensor | int, prediction: str
    ) -> Tensor:
        """The network's estimate of x0. ``noise``: ``mu + (x_t - mu - sigmabar_t eps) /
        a_t``; ``v``: ``mu + a_t (x_t - mu) - sigmabar_t v``; ``x0``: the output itself."""
        _check_prediction(prediction)
        if prediction == "x0":
            return out
        a = self._coef(self.decays, t, x_t)
        sb = self._coef(self.sigma_bars, t, x_t)
        if prediction == "noise":
            return mu + (x_t - mu - sb * out) / a
        return mu + a * (x_t - mu) - sb * out

    def noise_from_output(
        self, out: Tensor, x_t: Tensor, mu: Tensor, t: Tensor | int, prediction: str
    ) -> Tensor:
        """The network's estimate of eps. ``x0``: ``(x_t - m_t(x0_hat)) / sigmabar_t`` (needs
        t >= 1); ``v``: ``s_t (x_t - mu) / lambda + a_t v``; ``noise``: the output itself."""
        _check_prediction(prediction)
        if prediction == "noise":
            return out
        a = self._coef(self.decays, t, x_t)
        sb = self._coef(self.sigma_bars, t, x_t)
        if prediction == "x0":
            return (x_t - mu - a * (out - mu)) / sb
        return sb / self.lambda_**2 * (x_t - mu) + a * out

    def score_from_output(
        self, out: Tensor, x_t: Tensor, mu: Tensor, t: Tensor | int, prediction: str
    ) -> Tensor:
        """``grad log p_t(x_t) = -eps_hat / sigmabar_t`` (t >= 1), from any parameterisation."""
        eps = self.noise_from_output(out, x_t, mu, t, prediction)
        return -eps / self._coef(self.sigma_bars, t, x_t)

    def training_target(
        self, x0: Tensor, mu: Tensor, t: Tensor | int, noise: Tensor, prediction: str
    ) -> Tensor:
        """What a perfect network outputs for ``x_t = q_sample(x0, mu, t, noise)``."""
        _check_prediction(prediction)
        if prediction == "noise":
            return noise
        if prediction == "x0":
            return x0
        a = self._coef(self.decays, t, x0)
        sb = self._coef(self.sigma_bars, t, x0)
        return a * noise - sb / self.lambda_**2 * (x0 - mu)

    # --- reverse-time steps --------------------------------------------------------------

    def _interval(self, t: Tensor | int, s: Tensor | int | None, x: Tensor) -> Tensor:
        """``(thetabar_t - thetabar_s) dt`` (s defaults to t - 1), broadcastable to x."""
        ti = self._steps(t, x)
        si = ti - 1 if s is None else self._steps(s, x)
        return self._view((self.thetas_cumsum[ti] - self.thetas_cumsum[si]) * self.dt, x)

    def reverse_sde_step(
        self,
        x_t: Tensor,
        score: Tensor,
        mu: Tensor,
        t: Tensor | int,
        noise: Tensor | None = None,
        s: Tensor | int | None = None,
    ) -> Tensor:
        """Euler-Maruyama step of the reverse SDE from t to s (default t - 1):
        ``x_{t-1} = x_t - [theta_t (mu - x_t) - sigma_t^2 score] dt + sigma_t sqrt(dt) z``.

        For a stride ``s < t - 1`` the step length ``theta_t dt`` becomes the integrated
        ``D = (thetabar_t - thetabar_s) dt`` (and ``sigma_t^2 dt`` becomes ``2 lambda^2 D``),
        which is the same formula for ``s = t - 1``. ``noise=None`` gives the drift-only step
        (the "reversed state" of the paper's loss).
        """
        d = self._interval(t, s, x_t)
        lam2 = self.lambda_**2
        x = x_t - ((mu - x_t) - 2.0 * lam2 * score) * d
        if noise is not None:
            x = x + self.lambda_ * torch.sqrt(2.0 * d) * noise
        return x

    def reverse_ode_step(
        self, x_t: Tensor, score: Tensor, mu: Tensor, t: Tensor | int, s: Tensor | int | None = None
    ) -> Tensor:
        """Euler step of the probability-flow ODE ``dx = [theta (mu - x) - sigma^2/2 score]
        dt`` backwards from t to s (default t - 1), with ``sigma^2 / 2 = lambda^2 theta``."""
        d = self._interval(t, s, x_t)
        return x_t - ((mu - x_t) - self.lambda_**2 * score) * d
