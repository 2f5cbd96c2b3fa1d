"""How the chamber pressure follows the command: the valve path of the simulated rig.

`proportional` (default, model.md §2): a proportional regulator per bellow, a first-order lag
ṗ = (u − p)/τ_p (τ_p ≈ 0.2 s lumps regulator, valve and tubing).

The paper's rig has miniature on/off solenoid valves behind ONE pressure regulator and ONE vacuum
regulator, so each chamber is connected either to the shared pressure line (p_sup), to the shared
vacuum line (p_vac) or to nothing (hold). While connected it fills or empties through the valve
orifice and tubing, modelled as ṗ = (p_line − p)/τ_f (τ_f the flow time constant, shorter than the
regulator lag because the lines are already at their levels). Two ways to make u from that:

`solenoid`: three-state bang-bang with a hold band, decided at each valve switching instant
    fill if p < u − band,  exhaust if p > u + band,  hold (ṗ = 0) otherwise.
    The instants are a valve clock (`switch_period_s`) or, with `switch_period_s = None`, each
    new command (the host switches the valves once per control period, over the serial link).

`pwm`: the host turns u into a duty cycle d = (u − p_vac)/(p_sup − p_vac) ∈ [0, 1] once per
    control period T: pressure line for d·T, then vacuum line for the rest. The period average
    of the line pressure is u, but with τ_f ≲ T the chamber pressure ripples around it. A valve
    cannot make pulses shorter than `min_pulse_s`: a shorter on-pulse is dropped (d → 0) and a
    shorter off-pulse is filled in (d → 1), a dead band at both ends of the range.

Switching is resolved to the integrator's substep (1 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

VALVE_MODELS = ("proportional", "solenoid", "pwm")


@dataclass(frozen=True)
class ValveOptions:
    """The valve path. model: one of VALVE_MODELS.

    band_pa: solenoid hold band (Pa). switch_period_s: solenoid valve clock (s); None switches
    once per control period. flow_lag_s: τ_f, fill/exhaust time constant of an open valve (s).
    supply_pa, vacuum_pa: line pressures (gauge Pa); None takes the rig's pressure limits.
    min_pulse_s: pwm shortest valve pulse (s).
    """

    model: str = "proportional"
    band_pa: float = 3e3
    switch_period_s: float | None = None
    flow_lag_s: float = 0.05
    supply_pa: float | None = None
    vacuum_pa: float | None = None
    min_pulse_s: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "band_pa",
            "switch_period_s",
            "flow_lag_s",
            "supply_pa",
            "vacuum_pa",
            "min_pulse_s",
        ):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if self.model not in VALVE_MODELS:
            raise ValueError(f"valve model must be one of {VALVE_MODELS}, got {self.model!r}")
        if self.band_pa < 0:
            raise ValueError(f"band_pa must be >= 0, got {self.band_pa}")
        if self.switch_period_s is not None and self.switch_period_s <= 0:
            raise ValueError(f"switch_period_s must be > 0 or None, got {self.switch_period_s}")
        if self.flow_lag_s <= 0:
            raise ValueError(f"flow_lag_s must be > 0, got {self.flow_lag_s}")
        if self.min_pulse_s < 0:
            raise ValueError(f"min_pulse_s must be >= 0, got {self.min_pulse_s}")
        if (
            self.supply_pa is not None
            and self.vacuum_pa is not None
            and not self.vacuum_pa < self.supply_pa
        ):
            raise ValueError("vacuum_pa must be below supply_pa")

    @property
    def switched(self) -> bool:
        """True for the on/off valve models (the chamber follows a line, not the command)."""
        return self.model != "proportional"


class SolenoidBank:
    """Valve states (+1 pressure line, −1 vacuum line, 0 hold) of every bellow.

    `new_command(u, p, period_s)` is called when a command takes effect; `target(p, h)` once per
    substep returns the pressure p* each chamber relaxes to over that substep (the line it is
    connected to, or its own pressure when held).
    """

    def __init__(self, options: ValveOptions, n: int, p_min_pa: float, p_max_pa: float) -> None:
        self.options = options
        self.state = np.zeros(n)
        self.vacuum_pa = p_min_pa if options.vacuum_pa is None else options.vacuum_pa
        self.supply_pa = p_max_pa if options.supply_pa is None else options.supply_pa
        #: The command the valves act on: the host's last command that has reached them (Pa).
        self.applied_pa = np.zeros(n)
        self._since_switch_s = np.inf
        self._on_left_s = np.zeros(n)

    def close_all(self) -> None:
        """Every valve to hold and no command pending (the rig has just vented)."""
        self.state = np.zeros_like(self.state)
        self.applied_pa = np.zeros_like(self.applied_pa)
        self._on_left_s = np.zeros_like(self._on_left_s)

    def duty(self, u_pa: FloatArray, period_s: float) -> FloatArray:
        """pwm duty cycle of each command, with the valve's shortest pulse applied."""
        span = self.supply_pa - self.vacuum_pa
        d = np.clip((u_pa - self.vacuum_pa) / span, 0.0, 1.0)
        shortest = self.options.min_pulse_s / period_s
        if shortest > 0:
            d = np.where(d * period_s < self.options.min_pulse_s, 0.0, d)
            d = np.where((1.0 - d) < shortest, 1.0, d)
        return d

    def new_command(self, u_pa: FloatArray, p_pa: FloatArray, period_s: float) -> None:
        """A new command reaches the valves: start its pwm period, or switch the solenoids if
        they switch once per control period (the proportional model just holds it)."""
        self.applied_pa = u_pa
        if self.options.model == "pwm":
            self._on_left_s = self.duty(u_pa, period_s) * period_s
        elif self.options.switch_period_s is None:
            self._switch(p_pa)

    def target(self, p_pa: FloatArray, h_s: float) -> FloatArray:
        """The pressure each chamber relaxes to over the next substep of h_s (Pa)."""
        if self.options.model == "pwm":
            # A substep is on if at least half of it is left of the pulse (1 ms resolution).
            on = self._on_left_s >= 0.5 * h_s
            self._on_left_s = self._on_left_s - h_s
            return np.where(on, self.supply_pa, self.vacuum_pa)
        clock = self.options.switch_period_s
        if clock is not None:
            self._since_switch_s += h_s
            if self._since_switch_s >= clock:
                self._since_switch_s = 0.0
                self._switch(p_pa)
        lines = np.where(self.state > 0, self.supply_pa, self.vacuum_pa)
        return np.where(self.state == 0, p_pa, lines)

    def _switch(self, p_pa: FloatArray) -> None:
        band, u = self.options.band_pa, self.applied_pa
        self.state = np.where(p_pa < u - band, 1.0, np.where(p_pa > u + band, -1.0, 0.0))
