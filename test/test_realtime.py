"""Rolling stage times and the latency-budget step governor (pure, no ROS)."""

from __future__ import annotations

import math

import pytest

from radar_diffusion_ros.errors import InputError
from radar_diffusion_ros.runtime.realtime import StageTimes, StepGovernor


def test_stage_times_keep_a_window_and_give_medians_in_ms():
    st = StageTimes(window=3)
    for s in (0.010, 0.020, 0.030, 0.100):  # the first falls out of the window
        st.add({"sample": s, "decode": s / 10})
    med = st.medians_ms()
    assert med["sample"] == pytest.approx(30.0) and med["decode"] == pytest.approx(3.0)
    assert st.percentile_ms("sample", 100) == pytest.approx(100.0)
    assert math.isnan(st.percentile_ms("publish", 50))
    with pytest.raises(InputError):
        StageTimes(window=0)


def test_governor_lowers_steps_over_budget_and_gives_them_back():
    gov = StepGovernor(budget=0.05, window=2)
    every = lambda n: True  # noqa: E731
    assert gov.update(0.07, 5, every) == 5  # one sample: the window is not full yet
    # 5 steps take 0.07 s: 4 would take 0.056 (over), 3 0.042 (fits): straight to 3
    assert gov.update(0.07, 5, every) == 3 and gov.lowered == 1
    assert gov.steps_for(5) == 3
    # the window was cleared: it takes two new frames at 3 steps to decide again
    assert gov.update(0.06, 5, every) == 3
    assert gov.update(0.06, 5, every) == 2 and gov.lowered == 2  # 0.06 * 2 / 3 = 0.04 fits
    assert gov.update(0.03, 5, every) == 2
    assert gov.update(0.03, 5, every) == 3  # 0.045 expected at 3: under 0.9 x 0.05
    assert gov.update(0.04, 5, every) == 3
    assert gov.update(0.04, 5, every) == 3
    # median 0.04: under budget, but 4 steps would cost 0.04 * 4 / 3 = 0.053 > 0.9 x 0.05
    assert gov.update(0.04, 5, every) == 3
    assert gov.update(0.01, 5, every) == 4  # median 0.025: 0.033 expected at 4, one back
    assert gov.update(0.01, 5, every) == 4  # the window was cleared: one frame is not enough
    assert gov.update(0.01, 5, every) == 5 and gov.steps is None
    # a lower wanted step count (a parameter change) caps what the governor hands out
    assert gov.steps_for(2) == 2


def test_governor_settles_where_one_more_step_would_not_fit():
    """Each step costs 40 ms and the budget is 77 ms: 2 steps (80 ms) are over it, 1 step
    (40 ms) is well under. The governor comes down to 1 step and stays there instead of
    trying 2 again after every window."""
    gov = StepGovernor(budget=0.077, window=8)
    steps = 4
    seen = []
    for _ in range(400):
        steps = gov.update(0.04 * steps, 4, lambda n: True)
        seen.append(steps)
    assert seen[-392:] == [1] * 392 and gov.lowered == 1  # 4 -> 1 in one window, never back


def test_governor_skips_invalid_step_counts_and_stops_at_one():
    gov = StepGovernor(budget=0.05, window=1)
    divides_100 = lambda n: 100 % n == 0  # noqa: E731  (the sde sampler's rule)
    # 10 steps take 0.08 s: 6 would fit, but the sampler takes 5 (not 9, 8, 7 or 6)
    assert gov.update(0.08, 10, divides_100) == 5
    # nothing fits a budget this far below the cost: the lowest valid count, then no lower
    assert gov.update(1.0, 10, divides_100) == 1
    assert gov.update(1.0, 10, divides_100) == 1 and gov.lowered == 2


def test_governor_off_and_bad_budgets():
    gov = StepGovernor(budget=0.0, window=1)
    assert all(gov.update(10.0, 7, lambda n: True) == 7 for _ in range(5))
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match="latency budget"):
            StepGovernor(budget=bad)
