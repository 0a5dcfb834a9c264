"""The mean-reverting SDE: schedule values, exact bridges, Monte-Carlo marginals, conversions."""

from __future__ import annotations

import math

import pytest
import torch

from radar_diffusion_ros.config import SDEConfig
from radar_diffusion_ros.core.sde import MeanRevertingSDE, randn_like
from radar_diffusion_ros.errors import ConfigError

LAM = 50.0 / 255.0


def _images(seed: int, shape=(4, 1, 6, 5), dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    x0 = torch.rand(shape, generator=g, dtype=dtype)
    x0[x0 < 0.5] = 0.0  # blank pixels like a BEV
    mu = torch.rand(shape, generator=g, dtype=dtype) * 0.3
    noise = torch.randn(shape, generator=g, dtype=dtype)
    return x0, mu, noise, g


def test_worked_values(sde):
    assert sde.thetas.shape == (101,)
    assert sde.thetas.dtype == torch.float64
    assert float(sde.thetas_cumsum[0]) == 0.0
    assert float(sde.thetas_cumsum[100]) == pytest.approx(50.90, abs=5e-3)
    assert sde.dt == pytest.approx(0.10409, abs=5e-6)
    assert float(sde.sigma_bars[1]) == pytest.approx(0.0037, abs=5e-5)
    assert float(sde.sigma_bars[50]) == pytest.approx(0.183, abs=5e-4)
    # the notes' 0.19607 is truncated: sigmabar_T = lambda sqrt(1 - eps^2) = 0.1960760
    assert float(sde.sigma_bars[100]) == pytest.approx(0.19607, abs=1e-5)
    assert float(sde.sigma_bars[100]) == pytest.approx(LAM * math.sqrt(1 - 0.005**2), rel=1e-12)
    assert float(sde.sigma_bars[100]) < LAM
    assert float(sde.decays[100]) == pytest.approx(0.005, rel=1e-12)
    assert float(sde.sigma_bars[0]) == 0.0
    # theta rises from ~0 to ~1; sigma_t^2 / theta_t = 2 lambda^2
    assert float(sde.thetas[1]) < 0.01 < 0.99 < float(sde.thetas[100])
    assert torch.allclose(
        sde.sigmas**2 / sde.thetas, torch.full((101,), 2 * LAM**2, dtype=torch.float64)
    )


@pytest.mark.parametrize("schedule", ["cosine", "linear", "constant"])
def test_schedules(schedule):
    s = MeanRevertingSDE(SDEConfig(T=20, schedule=schedule, eps=0.01))
    assert s.thetas.shape == (21,)
    assert bool((s.thetas > 0).all())
    assert bool((torch.diff(s.thetas_cumsum) > 0).all())
    assert float(s.decays[-1]) == pytest.approx(0.01, rel=1e-12)
    # a_t^2 + s_t^2 = 1 exactly (the normalised v-parameterisation relies on it)
    s_t = s.sigma_bars / s.lambda_
    assert torch.allclose(s.decays**2 + s_t**2, torch.ones(21, dtype=torch.float64), atol=1e-14)


def test_bad_schedule_raises():
    cfg = SDEConfig.__new__(SDEConfig)
    object.__setattr__(cfg, "T", 10)
    object.__setattr__(cfg, "sigma", 50.0)
    object.__setattr__(cfg, "schedule", "quadratic")
    object.__setattr__(cfg, "eps", 0.005)
    with pytest.raises(ConfigError, match="schedule"):
        MeanRevertingSDE(cfg)


def test_buffers_move_and_are_not_persistent(sde):
    assert sde.state_dict() == {}
    names = {n for n, _ in sde.named_buffers()}
    assert {"thetas", "thetas_cumsum", "sigmas", "sigma_bars", "decays"} <= names
    moved = MeanRevertingSDE(SDEConfig()).to("meta")
    assert moved.sigma_bars.device.type == "meta"


def test_marginal_consistent_with_transition(sde):
    """Var(x_t) = A^2 Var(x_{t-1}) + lambda^2 (1 - A^2) with A = exp(-theta_t dt)."""
    t = torch.arange(1, 101)
    a = torch.exp(-sde.thetas[t] * sde.dt)
    lhs = sde.sigma_bars[t] ** 2
    rhs = a**2 * sde.sigma_bars[t - 1] ** 2 + LAM**2 * (1 - a**2)
    assert torch.allclose(lhs, rhs, rtol=1e-10, atol=1e-16)


def test_optimal_reverse_state_is_gaussian_conditioning(sde):
    """x*_{t-1} and std_t from the notes' formula equal direct conditioning of the joint
    Gaussian (x_{t-1}, x_t) | x0 built from the marginals and the one-step transition."""
    x0, mu, noise, _g = _images(0)
    for step in (1, 2, 10, 50, 99, 100):
        t = torch.full((4,), step)
        x_t = sde.q_sample(x0, mu, t, noise)
        a = math.exp(-float(sde.thetas[step]) * sde.dt)
        m_prev = sde.mean(x0, mu, step - 1)
        m_t = sde.mean(x0, mu, step)
        v_prev = float(sde.sigma_bars[step - 1]) ** 2
        v_t = float(sde.sigma_bars[step]) ** 2
        cov = a * v_prev
        mean_direct = m_prev + cov / v_t * (x_t - m_t)
        var_direct = v_prev - cov**2 / v_t
        x_star = sde.optimal_reverse_state(x_t, x0, mu, t)
        mean, std = sde.posterior(x_t, x0, mu, t, t - 1)
        assert torch.allclose(x_star, mean_direct, atol=1e-12), step
        assert torch.allclose(mean, x_star, atol=0)
        assert torch.allclose(std**2, torch.full_like(std, var_direct), atol=1e-14), step


def test_posterior_between_any_times_is_conditioning(sde):
    x0, mu, noise, _ = _images(1)
    for step_t, step_s in ((100, 0), (100, 37), (60, 20), (5, 4), (3, 0)):
        x_t = sde.q_sample(x0, mu, step_t, noise)
        a = math.exp(-float(sde.thetas_cumsum[step_t] - sde.thetas_cumsum[step_s]) * sde.dt)
        v_s = float(sde.sigma_bars[step_s]) ** 2
        v_t = float(sde.sigma_bars[step_t]) ** 2
        mean_direct = sde.mean(x0, mu, step_s) + a * v_s / v_t * (x_t - sde.mean(x0, mu, step_t))
        mean, std = sde.posterior(x_t, x0, mu, step_t, step_s)
        assert torch.allclose(mean, mean_direct, atol=1e-12)
        assert float(std.flatten()[0]) ** 2 == pytest.approx(v_s - (a * v_s) ** 2 / v_t, abs=1e-14)
    mean0, std0 = sde.posterior(sde.q_sample(x0, mu, 7, noise), x0, mu, 7, 0)
    assert torch.allclose(mean0, x0, atol=1e-12)
    assert float(std0.abs().max()) == 0.0


def test_posterior_composes(sde):
    """Drawing x_u | x_t, x0 and then x_s | x_u, x0 has the law of x_s | x_t, x0."""
    x0, mu, noise, _ = _images(2)
    x_t = sde.q_sample(x0, mu, 80, noise)
    for t, u, s in ((80, 50, 10), (80, 79, 0), (80, 40, 39)):
        ct_tu, c0_tu, std_tu = sde.posterior_coefficients(t, u, x_t)
        ct_us, c0_us, std_us = sde.posterior_coefficients(u, s, x_t)
        ct_ts, c0_ts, std_ts = sde.posterior_coefficients(t, s, x_t)
        assert torch.allclose(ct_us * ct_tu, ct_ts, rtol=1e-10)
        assert torch.allclose(ct_us * c0_tu + c0_us, c0_ts, rtol=1e-10)
        assert torch.allclose(ct_us**2 * std_tu**2 + std_us**2, std_ts**2, rtol=1e-10)
        mean_u, _ = sde.posterior(x_t, x0, mu, t, u)
        mean_s_via_u, _ = sde.posterior(mean_u, x0, mu, u, s)
        mean_s, _ = sde.posterior(x_t, x0, mu, t, s)
        assert torch.allclose(mean_s_via_u, mean_s, atol=1e-12)


def test_marginal_matches_monte_carlo_euler_maruyama():
    """Forward SDE by Euler-Maruyama, 20 substeps per step, 40000 paths.

    Tolerance: 5 Monte-Carlo standard errors (mean: sigmabar / sqrt(n) ~ 1e-3 at most; std:
    sigmabar / sqrt(2 n)) plus the EM discretisation bias, ~1e-4 here.
    """
    sde = MeanRevertingSDE(SDEConfig(T=50))
    n, sub = 40000, 20
    g = torch.Generator().manual_seed(123)
    x0, mu = 0.8, 0.1
    x = torch.full((n,), x0, dtype=torch.float64)
    h = sde.dt / sub
    checks = {10: None, 25: None, 50: None}
    for step in range(1, sde.T + 1):
        theta = float(sde.thetas[step])
        sigma = float(sde.sigmas[step])
        for _ in range(sub):
            z = torch.randn(n, generator=g, dtype=torch.float64)
            x = x + theta * (mu - x) * h + sigma * math.sqrt(h) * z
        if step in checks:
            checks[step] = (float(x.mean()), float(x.std()))
    for step, (mc_mean, mc_std) in checks.items():
        m = mu + (x0 - mu) * float(sde.decays[step])
        sb = float(sde.sigma_bars[step])
        assert mc_mean == pytest.approx(m, abs=5 * sb / math.sqrt(n) + 2e-4), step
        assert mc_std == pytest.approx(sb, abs=5 * sb / math.sqrt(2 * n) + 2e-4), step


@pytest.mark.parametrize("prediction", ["noise", "x0", "v"])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_conversions_round_trip(sde, prediction, dtype):
    x0, mu, noise, _g = _images(3, dtype=dtype)
    tol = 1e-10 if dtype == torch.float64 else 2e-4
    for step in (1, 2, 50, 99, 100):
        t = torch.tensor([step, step, 100 - step + 1, 1])
        x_t = sde.q_sample(x0, mu, t, noise)
        out = sde.training_target(x0, mu, t, noise, prediction)
        assert torch.allclose(sde.x0_from_output(out, x_t, mu, t, prediction), x0, atol=tol)
        assert torch.allclose(sde.noise_from_output(out, x_t, mu, t, prediction), noise, atol=tol)
        score = sde.score_from_output(out, x_t, mu, t, prediction)
        assert torch.allclose(score * sde.std(t, x_t), -noise, atol=tol)
        # the score is the analytic -(x_t - m_t) / sigmabar_t^2
        if dtype == torch.float64:
            analytic = -(x_t - sde.mean(x0, mu, t)) / sde.std(t, x_t) ** 2
            assert torch.allclose(score, analytic, rtol=1e-9)


def test_v_target_has_unit_scale(sde):
    """With (x0 - mu) / lambda and eps both of unit variance and independent, v does too."""
    g = torch.Generator().manual_seed(4)
    shape = (20000,)
    x0 = torch.randn(shape, generator=g, dtype=torch.float64) * LAM + 0.5
    mu = torch.full(shape, 0.5, dtype=torch.float64)
    eps = torch.randn(shape, generator=g, dtype=torch.float64)
    for step in (1, 50, 100):
        v = sde.training_target(x0, mu, step, eps, "v")
        assert float(v.std()) == pytest.approx(1.0, abs=0.03)


def test_bad_prediction_raises(sde):
    x = torch.zeros(1, 1, 2, 2)
    with pytest.raises(ConfigError, match=r"model\.prediction"):
        sde.x0_from_output(x, x, x, 1, "eps")


def test_reverse_sde_step_formula(sde):
    x0, mu, noise, g = _images(5)
    t = torch.tensor([1, 30, 70, 100])
    x_t = sde.q_sample(x0, mu, t, noise)
    score = torch.randn(x_t.shape, generator=g, dtype=x_t.dtype)
    z = torch.randn(x_t.shape, generator=g, dtype=x_t.dtype)
    got = sde.reverse_sde_step(x_t, score, mu, t, noise=z)
    th = sde.thetas[t].view(-1, 1, 1, 1)
    sg = sde.sigmas[t].view(-1, 1, 1, 1)
    want = x_t - (th * (mu - x_t) - sg**2 * score) * sde.dt + sg * math.sqrt(sde.dt) * z
    assert torch.allclose(got, want, atol=1e-12)
    drift_only = sde.reverse_sde_step(x_t, score, mu, t)
    assert torch.allclose(drift_only, want - sg * math.sqrt(sde.dt) * z, atol=1e-12)
    ode = sde.reverse_ode_step(x_t, score, mu, t)
    want_ode = x_t - (th * (mu - x_t) - 0.5 * sg**2 * score) * sde.dt
    assert torch.allclose(ode, want_ode, atol=1e-12)


def test_reverse_step_with_true_score_approaches_optimal_state(sde):
    """The drift-only EM step with the exact score is close to x*_{t-1} (the loss target)."""
    x0, mu, noise, _ = _images(6)
    for step in (2, 50, 100):
        x_t = sde.q_sample(x0, mu, step, noise)
        score = sde.score_from_output(noise, x_t, mu, step, "noise")
        rev = sde.reverse_sde_step(x_t, score, mu, step)
        x_star = sde.optimal_reverse_state(x_t, x0, mu, step)
        move = float((x_star - x_t).abs().max())
        assert float((rev - x_star).abs().max()) < 0.2 * move + 1e-6, step


def test_sample_t_and_prior(sde):
    g1 = torch.Generator().manual_seed(7)
    g2 = torch.Generator().manual_seed(7)
    t = sde.sample_t(5000, g1)
    assert t.dtype == torch.long and t.shape == (5000,)
    assert int(t.min()) == 1 and int(t.max()) == sde.T
    assert torch.equal(t, sde.sample_t(5000, g2))
    mu = torch.full((2, 1, 64, 64), 0.3)
    x_T = sde.prior_sample(mu, torch.Generator().manual_seed(0))
    assert x_T.shape == mu.shape and x_T.dtype == mu.dtype
    assert float((x_T - mu).mean()) == pytest.approx(0.0, abs=0.01)
    assert float((x_T - mu).std()) == pytest.approx(LAM, rel=0.03)
    z1 = randn_like(mu, torch.Generator().manual_seed(3))
    z2 = randn_like(mu, torch.Generator().manual_seed(3))
    assert torch.equal(z1, z2)


def test_float32_coefficients_follow_input_dtype(sde):
    x0, mu, noise, _ = _images(8, dtype=torch.float32)
    x_t = sde.q_sample(x0, mu, torch.tensor([3, 4, 5, 6]), noise)
    assert x_t.dtype == torch.float32
    assert sde.optimal_reverse_state(x_t, x0, mu, torch.tensor([3, 4, 5, 6])).dtype == torch.float32
