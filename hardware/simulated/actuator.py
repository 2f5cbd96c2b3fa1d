"""How the chamber pressure follows the command: the valve path of the simulated rig.

`proportional` (default, model.md §2): the regulator is a first-order lag, ṗ = (u − p)/τ_p.

`solenoid`: what the paper's rig has behind its regulators. Each bellow's miniature solenoid
valve connects the chamber either to the pressure line, to the vacuum line or to neither (hold);
the lines sit at the regulators' limits. The valve firmware switches with a band: fill while
p < u − band, exhaust while p > u + band, hold inside. Valves switch on a fixed clock
(`switch_period_s`, the valve's response time), so the pressure rises and falls in ramps and
overshoots the set-point: the on/off ripple that the proportional model has not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

VALVE_MODELS = ("proportional", "solenoid")


@dataclass(frozen=True)
class ValveOptions:
    """model: one of VALVE_MODELS; band_pa: solenoid hold band (Pa); switch_period_s: valve clock."""

    model: str = "proportional"
    band_pa: float = 3e3
    switch_period_s: float = 0.01
    line_lag_s: float = 0.05

    def __post_init__(self) -> None:
        if self.model not in VALVE_MODELS:
            raise ValueError(f"valve model must be one of {VALVE_MODELS}, got {self.model!r}")
        if self.band_pa < 0 or self.switch_period_s <= 0 or self.line_lag_s <= 0:
            raise ValueError("band_pa must be >= 0 and switch_period_s, line_lag_s > 0")


class SolenoidBank:
    """Valve states (+1 fill, −1 exhaust, 0 hold) of every bellow, switched on the valve clock."""

    def __init__(self, options: ValveOptions, n: int, p_min_pa: float, p_max_pa: float) -> None:
        self.options = options
        self.state = np.zeros(n)
        self._since_switch_s = np.inf
        self._lines_pa = (p_min_pa, p_max_pa)

    def target(self, u_pa: FloatArray, p_pa: FloatArray, h_s: float) -> FloatArray:
        """The line pressure each chamber is connected to for the next substep (Pa)."""
        self._since_switch_s += h_s
        if self._since_switch_s >= self.options.switch_period_s:
            self._since_switch_s = 0.0
            band = self.options.band_pa
            self.state = np.where(p_pa < u_pa - band, 1.0, np.where(p_pa > u_pa + band, -1.0, 0.0))
        p_min, p_max = self._lines_pa
        return np.where(self.state > 0, p_max, np.where(self.state < 0, p_min, p_pa))
