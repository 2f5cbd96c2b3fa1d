"""Closed-loop runner: drives any `Rig` with the trajectory, admittance and FT-SDRE at a rate.

One control step: read the rig; check the safety limit; reference x_d, ẋ_d from the trajectory;
admittance x_r, ẋ_r from the measured force; FT-SDRE pressure command; command the rig; let one
period pass. Every step yields a `Sample` of all five bellows. Pacing to wall-clock time is the
caller's business (the simulated rig does not sleep; a serial rig waits in `advance`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from controller.admittance import AdmittanceFilter, AdmittanceGains
from controller.params import BellowParams, SdreWeights
from controller.tracking import ControllerConfig, FtSdreController
from controller.trajectory import Trajectory, custom
from hardware.errors import SafetyLimitError
from hardware.rig import FloatArray, Rig

#: Per-bellow fields of a sample, in SI units, in recording order.
SAMPLE_FIELDS = (
    "ref_m",
    "admit_ref_m",
    "disp_m",
    "vel_m_s",
    "force_n",
    "pressure_cmd_pa",
    "pressure_pa",
)


@dataclass(frozen=True)
class LoopSettings:
    """Everything a run is driven by. force_limit_n: a reading above it aborts the run."""

    rate_hz: float = 18.0
    duration_s: float = 60.0
    trajectory: Trajectory = field(default_factory=custom)
    admittance_enabled: bool = True
    gains: AdmittanceGains = field(default_factory=AdmittanceGains)
    gain_ramp_s: float = 1.0
    weights: SdreWeights = field(default_factory=SdreWeights)
    bellow: BellowParams = field(default_factory=lambda: BellowParams(travel_max_m=31.2e-3))
    velocity_filter_s: float = 0.02
    force_limit_n: float = 5.0

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")
        if not self.duration_s > 0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s}")
        if not self.force_limit_n > 0:
            raise ValueError(f"force_limit_n must be > 0, got {self.force_limit_n}")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def n_steps(self) -> int:
        return round(self.duration_s * self.rate_hz)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready resolved settings (SI units, as stored with every run)."""
        g, w = self.gains, self.weights
        return {
            "rate_hz": self.rate_hz,
            "duration_s": self.duration_s,
            "trajectory": self.trajectory.to_dict(),
            "admittance_enabled": self.admittance_enabled,
            "admittance": {
                "mass_kg": g.mass_kg,
                "damping_n_s_per_m": g.damping_n_s_per_m,
                "stiffness_n_per_m": g.stiffness_n_per_m,
                "force_setpoint_n": g.force_setpoint_n,
                "dead_zone": g.dead_zone,
                "omega_rad_s": g.omega_rad_s,
                "zeta": g.zeta,
            },
            "gain_ramp_s": self.gain_ramp_s,
            "weights": {
                "Q": w.Q.tolist(),
                "R": w.R.tolist(),
                "F_T": w.terminal.tolist(),
                "horizon": w.horizon,
                "receding_horizon_s": w.receding_horizon_s,
            },
            "bellow": asdict(self.bellow),
            "velocity_filter_s": self.velocity_filter_s,
            "force_limit_n": self.force_limit_n,
        }

    def controller_config(self, measured_pressure: bool) -> ControllerConfig:
        return ControllerConfig(
            rate_hz=self.rate_hz,
            bellow=self.bellow,
            weights=self.weights,
            velocity_filter_s=self.velocity_filter_s,
            use_measured_pressure=measured_pressure,
            cycle_period_s=self.trajectory.period_s,
            run_duration_s=self.duration_s,
        )


@dataclass(frozen=True)
class Sample:
    """One control step of every bellow: time (s) and each SAMPLE_FIELDS array, shape (5,)."""

    t_s: float
    ref_m: FloatArray
    admit_ref_m: FloatArray
    disp_m: FloatArray
    vel_m_s: FloatArray
    force_n: FloatArray
    pressure_cmd_pa: FloatArray
    pressure_pa: FloatArray


class ClosedLoop:
    """The control loop of one run on one rig; `step()` once per control period."""

    def __init__(
        self, rig: Rig, settings: LoopSettings, *, measured_pressure: bool | None = None
    ) -> None:
        self.rig = rig
        self.settings = settings
        first = rig.read()
        self._measured_pressure = (
            first.pressure_pa is not None if measured_pressure is None else measured_pressure
        )
        self.controller = FtSdreController(settings.controller_config(self._measured_pressure))
        n = rig.info.n_bellows
        self.admittance = AdmittanceFilter(settings.gains, settings.dt_s, n, settings.gain_ramp_s)
        self.admittance_enabled = settings.admittance_enabled
        self.trajectory = settings.trajectory
        #: Run time at which the current trajectory's clock reads zero (moves on a live switch).
        self.trajectory_origin_s = 0.0
        self.steps_done = 0

    @property
    def t_s(self) -> float:
        """Run time of the next step (s), counted in control periods from the start."""
        return self.steps_done * self.settings.dt_s

    @property
    def done(self) -> bool:
        return self.steps_done >= self.settings.n_steps

    def set_gains(self, gains: AdmittanceGains, ramp_s: float | None = None) -> None:
        """New admittance gains, ramped (validated against the rate by the filter)."""
        self.admittance.set_gains(gains, ramp_s)

    def set_admittance_enabled(self, enabled: bool) -> None:
        self.admittance_enabled = enabled

    def set_trajectory(self, trajectory: Trajectory) -> None:
        """Switch the reference live, without a jump: the new wave starts where the old one is.

        The new trajectory runs on its own clock t − t0, with t0 chosen so that (for bellow 0)
        it continues from the current reference position in the same direction of travel:
        ½A'(1 − cos θ') = x_d now, θ' on the rising or falling half as x_d was moving. A
        position above the new stroke starts the new wave at its peak. The cycle horizon
        follows the new period and origin.
        """
        t = self.t_s
        x_now, v_now = self.trajectory.reference(t - self.trajectory_origin_s)
        self.trajectory = trajectory
        self.trajectory_origin_s = t - _phase_time_s(
            trajectory, float(x_now[0]), rising=float(v_now[0]) >= 0.0
        )
        cfg = replace(self.controller.config, cycle_period_s=trajectory.period_s)
        self.controller.config = cfg
        self.controller.cycle_origin_s = self.trajectory_origin_s

    def step(self) -> Sample:
        """Read, compute, command, advance one period; raises SafetyLimitError (rig vented)."""
        t = self.t_s
        reading = self.rig.read()
        self._check_force(reading.force_n)
        x_d, v_d = self.trajectory.reference(t - self.trajectory_origin_s)
        if self.admittance_enabled:
            x_r, v_r = self.admittance.step(reading.force_n, x_d, v_d)
        else:
            x_r, v_r = x_d, v_d
        u = self.controller.step(t, reading.disp_m, reading.force_n, x_r, v_r, reading.pressure_pa)
        self.rig.command(u)
        self.rig.advance(self.settings.dt_s)
        self.steps_done += 1
        pressure = reading.pressure_pa if reading.pressure_pa is not None else self.controller.p_hat
        return Sample(
            t,
            x_d,
            x_r,
            reading.disp_m,
            self.controller.v_hat.copy(),
            reading.force_n,
            u.copy(),
            np.array(pressure, dtype=float),
        )

    def _check_force(self, force_n: FloatArray) -> None:
        limit = self.settings.force_limit_n
        worst = int(np.argmax(force_n))
        if force_n[worst] > limit:
            self.rig.vent()
            raise SafetyLimitError(
                f"bellow {worst} force {force_n[worst]:.3f} N is above the safety limit "
                f"{limit:.3f} N; the rig has been vented",
                bellow=worst,
            )


def _phase_time_s(trajectory: Trajectory, disp_m: float, *, rising: bool) -> float:
    """Time on `trajectory`'s clock at which bellow 0's reference is at disp_m (m)."""
    amplitude = float(trajectory.amplitudes_m[0])
    fraction = min(max(disp_m / amplitude, 0.0), 1.0)
    theta = math.acos(1.0 - 2.0 * fraction)  # in [0, π]: the rising half
    if not rising:
        theta = 2.0 * math.pi - theta
    return (theta + trajectory.phase_rad[0]) / (2.0 * math.pi * trajectory.frequency_hz)


@dataclass
class Recording:
    """The samples of a run as arrays: t_s (N,) and each SAMPLE_FIELDS name (N, 5)."""

    t_s: FloatArray
    fields: dict[str, FloatArray]

    @classmethod
    def from_samples(cls, samples: list[Sample]) -> Recording:
        t = np.array([s.t_s for s in samples])
        return cls(t, {f: np.array([getattr(s, f) for s in samples]) for f in SAMPLE_FIELDS})

    def __getitem__(self, name: str) -> FloatArray:
        return self.t_s if name == "t_s" else self.fields[name]

    def __len__(self) -> int:
        return int(self.t_s.size)


def run_closed_loop(
    rig: Rig,
    settings: LoopSettings,
    progress: Callable[[int, int], None] | None = None,
) -> Recording:
    """Run `settings.duration_s` of closed loop on `rig`; returns every step's sample.

    progress(step, n_steps) is called every 1 % of the run. The rig is vented at the end (or on
    any error) but not closed: the caller owns it.
    """
    loop = ClosedLoop(rig, settings)
    samples: list[Sample] = []
    n = settings.n_steps
    every = max(1, n // 100)
    try:
        while not loop.done:
            samples.append(loop.step())
            if progress is not None and loop.steps_done % every == 0:
                progress(loop.steps_done, n)
    finally:
        rig.vent()
    return Recording.from_samples(samples)
