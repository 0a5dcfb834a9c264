"""Samplers: one signature, seeded determinism, oracle recovery, any step count."""

from __future__ import annotations

import itertools
import math

import pytest
import torch

from radar_diffusion_ros.core.samplers import (
    SAMPLERS,
    get_sampler,
    make_denoiser,
    sample_fewstep_deterministic,
    sample_fewstep_posterior,
    sample_posterior,
    sample_sde,
    timesteps,
)
from radar_diffusion_ros.errors import ConfigError

SHAPE = (2, 1, 16, 16)


@pytest.fixture(scope="module")
def pair() -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    x0 = torch.rand(SHAPE, generator=g)
    x0[x0 < 0.7] = 0.0
    mu = (torch.rand(SHAPE, generator=g) > 0.9).float() * torch.rand(SHAPE, generator=g)
    return x0, mu


def oracle(x0: torch.Tensor):
    def denoiser(x_t, mu, t):
        assert t.dtype == torch.long and t.shape == (x_t.shape[0],)
        return x0

    return denoiser


def random_denoiser(seed: int = 0):
    """A fixed random 'network': a random linear map of (x_t, mu) plus a t-dependent offset."""
    g = torch.Generator().manual_seed(seed)
    w = torch.randn(3, generator=g)

    def denoiser(x_t, mu, t):
        return w[0] * x_t + w[1] * mu + w[2] * (t.float() / 100).view(-1, 1, 1, 1)

    return denoiser


def test_timesteps():
    assert timesteps(100, 100) == list(range(100, -1, -1))
    assert timesteps(100, 1) == [100, 0]
    assert timesteps(100, 4) == [100, 75, 50, 25, 0]
    assert timesteps(100, 3) == [100, 67, 33, 0]
    for n in range(1, 101):
        ts = timesteps(100, n)
        assert len(ts) == n + 1 and ts[0] == 100 and ts[-1] == 0
        assert all(a > b for a, b in itertools.pairwise(ts))
    with pytest.raises(ConfigError, match="steps"):
        timesteps(100, 0)
    with pytest.raises(ConfigError, match="steps"):
        timesteps(100, 101)


def test_registry():
    assert set(SAMPLERS) == {
        "sde",
        "ode",
        "posterior",
        "fewstep_posterior",
        "fewstep_deterministic",
    }
    assert get_sampler("fewstep_posterior") is sample_fewstep_posterior
    with pytest.raises(ConfigError, match="unknown sampler"):
        get_sampler("euler")


@pytest.mark.parametrize("steps", [1, 2, 3, 7, 10, 33, 99, 100])
@pytest.mark.parametrize("sampler", [sample_fewstep_posterior, sample_fewstep_deterministic])
def test_fewstep_oracle_returns_x0_exactly(sde, pair, steps, sampler):
    x0, mu = pair
    seen = []
    out = sampler(
        oracle(x0),
        sde,
        mu,
        steps,
        generator=torch.Generator().manual_seed(1),
        callback=lambda i, n, x: seen.append((i, n, x.shape)),
    )
    assert torch.equal(out, x0)
    assert seen == [(i, steps, SHAPE) for i in range(steps)]


def test_posterior_oracle_intermediate_states_follow_marginal(sde, pair):
    """With the oracle, posterior sampling draws x_t exactly from the forward marginal, so
    x_50 - m_50 has std sigmabar_50."""
    x0, mu = pair
    x0 = x0.repeat(16, 1, 1, 1)
    mu = mu.repeat(16, 1, 1, 1)
    states = {}

    def keep(i, n, x):
        states[100 - (i + 1)] = x

    sample_posterior(
        oracle(x0), sde, mu, 100, generator=torch.Generator().manual_seed(2), callback=keep
    )
    resid = states[50] - sde.mean(x0, mu, 50)
    assert float(resid.std()) == pytest.approx(float(sde.sigma_bars[50]), rel=0.05)
    assert float(resid.mean()) == pytest.approx(0.0, abs=0.01)


def test_sde_sampler_with_oracle_is_close(sde, pair):
    x0, mu = pair
    out = sample_sde(oracle(x0), sde, mu, 100, generator=torch.Generator().manual_seed(3))
    err = (out - x0).abs()
    # residual noise of the last EM step ~ sigmabar_1 = 0.0037
    assert float(err.mean()) < 0.01
    assert float(err.max()) < 0.05
    strided = sample_sde(oracle(x0), sde, mu, 20, generator=torch.Generator().manual_seed(3))
    assert float((strided - x0).abs().mean()) < 0.05
    far = (get_sampler("sde")(oracle(x0), sde, mu, 100, x_T=mu) - mu).abs().mean()
    assert float(far) > 0.1  # it did move from mu towards x0


def test_ode_sampler_with_oracle_is_close(sde, pair):
    x0, mu = pair
    out = get_sampler("ode")(oracle(x0), sde, mu, 100, generator=torch.Generator().manual_seed(3))
    assert float((out - x0).abs().mean()) < 0.01


@pytest.mark.parametrize("name", sorted(SAMPLERS))
def test_determinism_shapes_finiteness(sde, pair, name):
    _, mu = pair
    sampler = get_sampler(name)
    steps = 100 if name == "posterior" else 10
    den = random_denoiser()
    a = sampler(den, sde, mu, steps, generator=torch.Generator().manual_seed(5))
    b = sampler(den, sde, mu, steps, generator=torch.Generator().manual_seed(5))
    c = sampler(den, sde, mu, steps, generator=torch.Generator().manual_seed(6))
    assert a.shape == SHAPE and a.dtype == mu.dtype
    assert torch.isfinite(a).all()
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    x_T = sde.prior_sample(mu, torch.Generator().manual_seed(9))
    d = sampler(den, sde, mu, steps, generator=torch.Generator().manual_seed(5), x_T=x_T)
    assert torch.isfinite(d).all()


def test_deterministic_sampler_depends_only_on_x_T(sde, pair):
    _, mu = pair
    x_T = sde.prior_sample(mu, torch.Generator().manual_seed(0))
    den = random_denoiser(1)
    a = sample_fewstep_deterministic(
        den, sde, mu, 5, generator=torch.Generator().manual_seed(1), x_T=x_T
    )
    b = sample_fewstep_deterministic(
        den, sde, mu, 5, generator=torch.Generator().manual_seed(2), x_T=x_T
    )
    assert torch.equal(a, b)


def test_step_count_validation(sde, pair):
    _, mu = pair
    den = random_denoiser()
    with pytest.raises(ConfigError, match="divide"):
        sample_sde(den, sde, mu, 7)
    with pytest.raises(ConfigError, match="must equal"):
        sample_posterior(den, sde, mu, 10)
    with pytest.raises(ConfigError):
        sample_fewstep_posterior(den, sde, mu, 0)


@pytest.mark.parametrize("prediction", ["noise", "x0", "v"])
def test_make_denoiser_converts_every_parameterisation(sde, pair, prediction):
    """A 'network' emitting the exact target of its parameterisation is an oracle once wrapped."""
    x0, mu = pair
    x0 = x0.double()
    mu = mu.double()

    def net(x_t, mu_, t):
        noise = (x_t - sde.mean(x0, mu_, t)) / sde.std(t, x_t)
        return sde.training_target(x0, mu_, t, noise, prediction)

    den = make_denoiser(net, sde, prediction)
    out = sample_fewstep_posterior(den, sde, mu, 4, generator=torch.Generator().manual_seed(0))
    assert torch.allclose(out, x0, atol=1e-9)


# --- the few-step updates against an independent reference ------------------------------------
#
# The oracle tests above cannot see the update rule: the oracle returns x0 at every step and
# the last step returns the denoiser's output, so any x_s in between gives x0 again. Here the
# denoiser is imperfect (a fixed linear map of x_t, mu and t) and the expected output is
# rebuilt step by step from first principles: the forward process written out with the
# schedule's thetabar and dt, and the bridge x_s | x_t, x0 from plain Gaussian conditioning
# of that joint distribution, not from ``sde.posterior`` or ``sde.noise_from_output``.


def _forward_terms(sde, t: int) -> tuple[float, float]:
    """(a_t, sigmabar_t) of x_t = mu + a_t (x0 - mu) + sigmabar_t eps, from the schedule."""
    tb = float(sde.thetas_cumsum[t]) * sde.dt
    return math.exp(-tb), sde.lambda_ * math.sqrt(1.0 - math.exp(-2.0 * tb))


def _reference(sde, den, mu, steps, eta, seed):
    """The few-step sampler, written out: the same noise draws, in the same order."""
    g = torch.Generator().manual_seed(seed)
    x = mu + sde.lambda_ * torch.randn(mu.shape, generator=g, dtype=mu.dtype)  # x_T
    ts = [round(k * sde.T / steps) for k in range(steps, -1, -1)]
    for t, s in itertools.pairwise(ts):
        x0_hat = den(x, mu, torch.full((x.shape[0],), t, dtype=torch.long))
        if s == 0:
            x = x0_hat
            continue
        a_t, sb_t = _forward_terms(sde, t)
        a_s, sb_s = _forward_terms(sde, s)
        if eta == 0.0:  # x0_hat re-noised to s with the noise it implies at t
            eps_hat = (x - mu - a_t * (x0_hat - mu)) / sb_t
            x = mu + a_s * (x0_hat - mu) + sb_s * eps_hat
        else:  # x_s | x_t, x0 for x_s = m_s + sb_s e1, x_t = mu + A (x_s - mu) + N(0, q)
            A = a_t / a_s
            var_s, cov = sb_s**2, A * sb_s**2
            var_t = A**2 * var_s + sde.lambda_**2 * (1.0 - A**2)
            m_s, m_t = mu + a_s * (x0_hat - mu), mu + a_t * (x0_hat - mu)
            mean = m_s + cov / var_t * (x - m_t)
            std = math.sqrt(var_s - cov**2 / var_t)
            x = mean + std * torch.randn(x.shape, generator=g, dtype=x.dtype)
    return x


def _imperfect(seed: int = 3):
    g = torch.Generator().manual_seed(seed)
    w = torch.rand(3, generator=g, dtype=torch.float64)

    def denoiser(x_t, mu, t):  # pulls x_t towards mu, a little t-dependent: never exact
        return (
            (0.4 + 0.5 * w[0]) * x_t
            + 0.3 * w[1] * mu
            + 0.05 * w[2] * (t.double() / 100).view(-1, 1, 1, 1)
        )

    return denoiser


@pytest.mark.parametrize("steps", [1, 2, 3, 7, 100])
@pytest.mark.parametrize(
    ("sampler", "eta"), [(sample_fewstep_posterior, 1.0), (sample_fewstep_deterministic, 0.0)]
)
def test_fewstep_updates_match_the_written_out_reference(sde, pair, steps, sampler, eta):
    _, mu = pair
    mu = mu.double()
    den = _imperfect()
    out = sampler(den, sde, mu, steps, generator=torch.Generator().manual_seed(11))
    ref = _reference(sde, den, mu, steps, eta, seed=11)
    torch.testing.assert_close(out, ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    ("sampler", "eta"), [(sample_fewstep_posterior, 1.0), (sample_fewstep_deterministic, 0.0)]
)
def test_one_update_from_a_known_state(sde, pair, sampler, eta):
    """x_T given, 2 steps: the output is the denoiser applied to the single update at T/2,
    so that update alone decides it (and must change it: x_T itself is not returned)."""
    _, mu = pair
    mu = mu.double()
    den = _imperfect(5)
    x_T = mu + 0.3
    out = sampler(den, sde, mu, 2, generator=torch.Generator().manual_seed(0), x_T=x_T)
    g = torch.Generator().manual_seed(0)
    x0_hat = den(x_T, mu, torch.full((mu.shape[0],), 100, dtype=torch.long))
    a_t, sb_t = _forward_terms(sde, 100)
    a_s, sb_s = _forward_terms(sde, 50)
    if eta == 0.0:
        x_s = mu + a_s * (x0_hat - mu) + sb_s * (x_T - mu - a_t * (x0_hat - mu)) / sb_t
    else:
        A = a_t / a_s
        var_t = A**2 * sb_s**2 + sde.lambda_**2 * (1.0 - A**2)
        gain = A * sb_s**2 / var_t
        mean = mu + a_s * (x0_hat - mu) + gain * (x_T - mu - a_t * (x0_hat - mu))
        x_s = mean + math.sqrt(sb_s**2 - gain * A * sb_s**2) * torch.randn(
            mu.shape, generator=g, dtype=mu.dtype
        )
    expected = den(x_s, mu, torch.full((mu.shape[0],), 50, dtype=torch.long))
    torch.testing.assert_close(out, expected, rtol=1e-9, atol=1e-9)


def test_fewstep_at_T_is_the_T_step_posterior_sampler(sde, pair):
    _, mu = pair
    mu = mu.double()
    den = _imperfect(7)
    a = sample_fewstep_posterior(den, sde, mu, sde.T, generator=torch.Generator().manual_seed(4))
    b = sample_posterior(den, sde, mu, sde.T, generator=torch.Generator().manual_seed(4))
    torch.testing.assert_close(a, b, rtol=0, atol=0)
