"""Real-time bookkeeping for the node (pure: no ROS, no threads): rolling per-stage times,
and a governor that lowers the sampling steps while latency is over a budget.

The node's worker takes only the newest frame (latest wins), so latency never builds up as a
backlog; what can still grow is the time one frame takes. With ``latency_budget`` set, the
:class:`StepGovernor` trades sampling steps for time: over the budget it drops to the step
count it expects to fit, and it gives one back once the latency it expects at the higher
count fits the budget again.
"""

from __future__ import annotations

import collections
from collections.abc import Callable, Mapping

import numpy as np

from radar_diffusion_ros.errors import InputError

__all__ = ["StageTimes", "StepGovernor"]


class StageTimes:
    """The last ``window`` values (seconds) of each named stage; medians and percentiles
    in milliseconds (NaN for a stage with no value yet)."""

    def __init__(self, window: int = 100) -> None:
        if window < 1:
            raise InputError(f"stage window must be >= 1, got {window}")
        self.window = int(window)
        self._values: dict[str, collections.deque[float]] = {}

    def add(self, stages: Mapping[str, float]) -> None:
        for name, seconds in stages.items():
            q = self._values.setdefault(name, collections.deque(maxlen=self.window))
            q.append(float(seconds))

    def percentile_ms(self, name: str, q: float) -> float:
        values = self._values.get(name)
        return 1e3 * float(np.percentile(values, q)) if values else float("nan")

    def medians_ms(self) -> dict[str, float]:
        return {name: self.percentile_ms(name, 50) for name in sorted(self._values)}


class StepGovernor:
    """Sampling steps under a latency budget (seconds; 0 = off: always the wanted steps).

    ``update(latency, wanted, valid)`` after each frame returns the steps for the next one.
    The latency a step count m is expected to take is the median of the last ``window``
    latencies scaled by the step ratio, ``median * m / current``; it charges the fixed
    costs too, so it errs high. While the median is over the budget: the highest valid
    count below the current one expected to fit it (the lowest valid one if none does), so
    a load spike costs one window, not one per step count. Under it: the next valid count
    up (to ``wanted``) once that is expected under ``recover`` x the budget, so a count the
    budget cannot hold is not tried again and again (a rule on the median alone, say under
    0.6 x the budget, climbs back from 1 step to 2 whenever 2 steps cost just over the
    budget, and the latency swings with every switch). Each change clears the window, so
    the next decision sees only frames run at the new step count. ``valid(n)`` says
    whether the model can sample with ``n`` steps.
    """

    def __init__(self, budget: float, window: int = 8, recover: float = 0.9) -> None:
        if not (np.isfinite(budget) and budget >= 0):
            raise InputError(f"latency budget must be a finite number >= 0 s, got {budget}")
        if window < 1 or not 0 < recover < 1:
            raise InputError("governor window must be >= 1 and recover in (0, 1)")
        self.budget, self.recover = float(budget), float(recover)
        self._latencies: collections.deque[float] = collections.deque(maxlen=int(window))
        self.steps: int | None = None  # None: not lowered, the wanted steps
        self.lowered = 0  # times the steps were lowered

    def steps_for(self, wanted: int) -> int:
        """The steps to run the next frame with."""
        return wanted if self.steps is None else min(self.steps, wanted)

    def update(self, latency: float, wanted: int, valid: Callable[[int], bool]) -> int:
        if self.budget <= 0:
            return wanted
        current = self.steps_for(wanted)
        self._latencies.append(float(latency))
        if len(self._latencies) < self._latencies.maxlen:
            return current
        median = float(np.median(self._latencies))
        new = current
        if median > self.budget:
            lower = [n for n in range(current - 1, 0, -1) if valid(n)]
            fits = [n for n in lower if median * n / current <= self.budget]
            new = fits[0] if fits else (lower[-1] if lower else current)
            self.lowered += new != current
        elif current < wanted:
            up = next((n for n in range(current + 1, wanted + 1) if valid(n)), current)
            if median * up / current < self.recover * self.budget:
                new = up
        if new != current:
            self._latencies.clear()
        self.steps = None if new >= wanted else new
        return new
