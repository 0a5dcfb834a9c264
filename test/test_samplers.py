"""Samplers: one signature, seeded determinism, oracle recovery, any step count."""

from __future__ import annotations

import itertools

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
