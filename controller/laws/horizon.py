"""The time to go τ = t_f − t of the finite horizon, per bellow (model.md §5).

`receding`: τ constant. `run`: t_f the end of the run. `cycle`: t_f the end of the current
trajectory period *of each bellow*: bellow i runs the wave with its own lag, so its period ends at
its own phase. The phase comes from the integer step count, q_i = k − (t₀ + s_i)/T steps into the
wave (t₀ the trajectory's origin, s_i the bellow's start), reduced modulo the period in steps
N = P/T with a small tolerance, so that a sample that falls on a period boundary starts the new
period (τ = P) instead of ending the old one with τ ≈ 1e-15 s, which a floating-point modulo of
t would do at 0.15 or 0.3 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

HORIZONS = ("receding", "cycle", "run")
#: Steps within this of a period boundary count as the boundary (float rounding of P/T).
_BOUNDARY_STEPS = 1e-6


@dataclass(frozen=True)
class Horizon:
    """kind, control period dt_s, and what each kind needs (s): the receding τ, the run's
    length, the trajectory period and each bellow's start lag, and the trajectory origin."""

    kind: str
    dt_s: float
    receding_s: float = 1.0
    run_duration_s: float = 60.0
    period_s: float = 10.0
    start_s: tuple[float, ...] = field(default_factory=lambda: (0.0,) * 5)
    origin_s: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in HORIZONS:
            raise ValueError(f"horizon must be one of {HORIZONS}, got {self.kind!r}")

    @property
    def longest_s(self) -> float:
        """The longest time to go this horizon produces (s)."""
        return {"cycle": self.period_s, "run": self.run_duration_s}.get(self.kind, self.receding_s)

    def time_to_go(self, step: int, n: int) -> FloatArray:
        """τ (s) of each of n bellows at control step `step` (step · dt_s is the run time)."""
        if self.kind == "receding":
            return np.full(n, self.receding_s)
        if self.kind == "run":
            return np.full(n, max(self.run_duration_s - step * self.dt_s, 0.0))
        period_steps = self.period_s / self.dt_s
        starts = np.resize(np.asarray(self.start_s, dtype=float), n)
        q = step - (self.origin_s + starts) / self.dt_s
        cycles = np.floor(q / period_steps + _BOUNDARY_STEPS / period_steps)
        into = np.maximum(q - cycles * period_steps, 0.0)
        return np.asarray((period_steps - into) * self.dt_s)

    def steps_per_period(self) -> int:
        """Control steps in one period of the cycle horizon (at least one)."""
        return max(1, math.ceil(self.period_s / self.dt_s - _BOUNDARY_STEPS))
