"""The masked objective: masks, hand-computed values, normalisations, gradients, occupancy."""

from __future__ import annotations

import math

import pytest
import torch

from radar_diffusion_ros.config import LossConfig
from radar_diffusion_ros.core.losses import (
    OCCUPANCY_THRESHOLD,
    masked_objective,
    masks,
    occupancy_ratio,
)

# one 2x2 image: two target pixels (0.5, 1.0), two blank pixels
X0 = torch.tensor([[[[0.0, 0.5], [0.0, 1.0]]]])
OUT = torch.tensor([[[[0.1, 0.3], [0.0, 0.6]]]])  # |err| = 0.1, 0.2, 0.0, 0.4
MU = torch.zeros_like(X0)
T1 = torch.tensor([40])


def _run(sde, cfg, out=OUT, prediction="x0"):
    x_t = sde.q_sample(X0, MU, T1, torch.zeros_like(X0))
    return masked_objective(sde, out, x_t, X0, MU, T1, prediction, cfg)


def test_masks():
    m, mbar = masks(X0)
    assert torch.equal(m, torch.tensor([[[[0.0, 1.0], [0.0, 1.0]]]]))
    assert torch.equal(mbar, 1 - m)
    tiny = torch.tensor([0.0, 1 / 255, 1e-6])
    assert masks(tiny)[0].tolist() == [0.0, 1.0, 1.0]


@pytest.mark.parametrize(
    ("normalize", "j_target", "j_blank"),
    [("pixels", 0.6 / 4, 0.1 / 4), ("mask", 0.6 / 2, 0.1 / 2)],
)
def test_hand_computed_x0_space(sde, normalize, j_target, j_blank):
    cfg = LossConfig(objective="masked", w=2.0, normalize=normalize, space="x0")
    loss, stats = _run(sde, cfg)
    assert float(loss) == pytest.approx(j_target + 2.0 * j_blank, rel=1e-6)
    assert stats["j_target"] == pytest.approx(j_target, rel=1e-6)
    assert stats["j_blank"] == pytest.approx(j_blank, rel=1e-6)
    assert stats["loss"] == pytest.approx(float(loss))
    assert stats["target_fraction"] == pytest.approx(0.5)
    assert stats["occupancy_ratio"] == pytest.approx(3 / 2)


def test_original_is_unmasked_l1(sde):
    loss, _ = _run(sde, LossConfig(objective="original", w=5.0, space="x0"))
    assert float(loss) == pytest.approx(0.7 / 4, rel=1e-6)
    pixels_w1, _ = _run(sde, LossConfig(objective="masked", w=1.0, normalize="pixels", space="x0"))
    assert float(pixels_w1) == pytest.approx(float(loss), rel=1e-6)


@pytest.mark.parametrize("normalize", ["pixels", "mask"])
def test_w_scales_blank_part(sde, normalize):
    base = LossConfig(w=2.0, normalize=normalize, space="x0")
    l2, s2 = _run(sde, base)
    l4, _ = _run(sde, LossConfig(w=4.0, normalize=normalize, space="x0"))
    l0, _ = _run(sde, LossConfig(w=0.0, normalize=normalize, space="x0"))
    assert float(l4 - l2) == pytest.approx(2.0 * s2["j_blank"], rel=1e-6)
    assert float(l0) == pytest.approx(s2["j_target"], rel=1e-6)


def test_hand_computed_reverse_state(sde):
    """space=reverse_state: L1 between the drift-only EM step with the x0-derived score and
    x*_{t-1}, both written out here from the schedule."""
    g = torch.Generator().manual_seed(0)
    x0 = torch.rand(2, 1, 4, 4, generator=g, dtype=torch.float64)
    x0[x0 < 0.6] = 0.0
    mu = torch.rand(2, 1, 4, 4, generator=g, dtype=torch.float64) * 0.2
    noise = torch.randn(2, 1, 4, 4, generator=g, dtype=torch.float64)
    t = torch.tensor([30, 75])
    x_t = sde.q_sample(x0, mu, t, noise)
    out = x0 + 0.05 * torch.randn(x0.shape, generator=g, dtype=torch.float64)

    dt = sde.dt
    tb = sde.thetas_cumsum[t].view(-1, 1, 1, 1) * dt
    tb_prev = sde.thetas_cumsum[t - 1].view(-1, 1, 1, 1) * dt
    th = sde.thetas[t].view(-1, 1, 1, 1) * dt
    lam2 = sde.lambda_**2
    a, b, c = torch.exp(-th), torch.exp(-tb), torch.exp(-tb_prev)
    x_star = a * (1 - c**2) / (1 - b**2) * (x_t - mu) + c * (1 - a**2) / (1 - b**2) * (x0 - mu) + mu
    var_t = lam2 * (1 - b**2)
    score = -(x_t - (mu + (out - mu) * b)) / var_t
    rev = x_t - (th / dt * (mu - x_t) - 2 * lam2 * th / dt * score) * dt
    err = (rev - x_star).abs()
    m = (x0 > 0).double()
    want_t = float((m * err).sum() / m.sum())
    want_b = float(((1 - m) * err).sum() / (1 - m).sum())

    cfg = LossConfig(w=2.0, normalize="mask", space="reverse_state")
    loss, stats = masked_objective(sde, out, x_t, x0, mu, t, "x0", cfg)
    assert stats["j_target"] == pytest.approx(want_t, rel=1e-5)
    assert stats["j_blank"] == pytest.approx(want_b, rel=1e-5)
    assert float(loss) == pytest.approx(want_t + 2 * want_b, rel=1e-5)
    assert loss.dtype == torch.float32


@pytest.mark.parametrize("prediction", ["noise", "x0", "v"])
@pytest.mark.parametrize("space", ["reverse_state", "x0"])
def test_perfect_output_and_gradients(sde, prediction, space):
    g = torch.Generator().manual_seed(1)
    x0 = torch.rand(3, 1, 8, 8, generator=g)
    x0[x0 < 0.8] = 0.0
    mu = torch.rand(3, 1, 8, 8, generator=g) * 0.3
    noise = torch.randn(3, 1, 8, 8, generator=g)
    t = torch.tensor([1, 50, 100])
    x_t = sde.q_sample(x0, mu, t, noise)
    cfg = LossConfig(space=space)
    perfect = sde.training_target(x0, mu, t, noise, prediction)
    loss_perfect, stats = masked_objective(sde, perfect, x_t, x0, mu, t, prediction, cfg)
    assert stats["occupancy_ratio"] == pytest.approx(1.0, abs=0.05)
    out = (perfect + 0.3 * torch.randn(perfect.shape, generator=g)).requires_grad_(True)
    loss, _ = masked_objective(sde, out, x_t, x0, mu, t, prediction, cfg)
    assert float(loss.detach()) > 3 * float(loss_perfect)
    if space == "x0":
        assert float(loss_perfect) < 1e-4
    loss.backward()
    assert out.grad is not None and torch.isfinite(out.grad).all()
    assert float(out.grad.abs().sum()) > 0
    # every sample's output receives gradient
    assert bool((out.grad.abs().flatten(1).sum(1) > 0).all())


def test_bf16_output_gives_float32_loss(sde):
    loss, _ = _run(sde, LossConfig(space="x0"), out=OUT.to(torch.bfloat16))
    assert loss.dtype == torch.float32
    assert math.isfinite(float(loss))


def test_empty_target_image(sde):
    x0 = torch.zeros(1, 1, 4, 4)
    out = torch.full_like(x0, 0.1)
    x_t = sde.q_sample(x0, x0, T1, torch.zeros_like(x0))
    loss, stats = masked_objective(sde, out, x_t, x0, x0, T1, "x0", LossConfig(space="x0"))
    assert stats["j_target"] == 0.0
    assert float(loss) == pytest.approx(2.0 * 0.1, rel=1e-6)
    assert stats["occupancy_ratio"] == 16.0  # denominator taken as 1


def test_occupancy_ratio():
    x0 = torch.zeros(2, 1, 10, 10)
    x0[:, :, :2] = 0.5  # 40 occupied
    blank = torch.zeros_like(x0)
    assert occupancy_ratio(blank, x0) == 0.0
    assert occupancy_ratio(torch.ones_like(x0), x0) == pytest.approx(200 / 40)
    assert occupancy_ratio(x0, x0) == 1.0
    just_below = torch.full_like(x0, OCCUPANCY_THRESHOLD * 0.99)
    assert occupancy_ratio(just_below, x0) == 0.0
