"""Closed-loop runner: drives any `Rig` with the trajectory, admittance and FT-SDRE at a rate.

One control step: read the rig; check the safety limit; reference x_d, ẋ_d from the trajectory;
admittance x_r, ẋ_r from the measured force; FT-SDRE pressure command; command the rig; let one
period pass. Every step yields a `Sample` of all five bellows. Pacing to wall-clock time is the
caller's business (the simulated rig does not sleep; a serial rig waits in `advance`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from controller.evaluation.loop_check import LoopReport, check_loop
from controller.laws.admittance import AdmittanceFilter, AdmittanceGains
from controller.laws.design import DEFAULT_RATE_HZ, LAWS, ControllerConfig
from controller.laws.tracking import make_controller
from controller.model.params import BellowParams, SdreWeights, default_weights
from controller.motion.desired import DesiredMotion
from controller.motion.protocol import ProtocolClock, RunProtocol
from controller.motion.trajectory import Wave, custom
from hardware.errors import SafetyLimitError, SensorFaultError
from hardware.rig import FloatArray, Reading, Rig
from loop.protocol_steps import ProtocolProgress, StepTransition
from loop.suspension import Held, resume_loop, suspend_loop

#: A reading above this (N) vents the rig and aborts the run, unless a run sets its own.
DEFAULT_FORCE_LIMIT_N = 5.0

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
    """Everything a run is driven by. force_limit_n: a reading above it aborts the run.

    law: the inner loop's law (`offset-free` or `paper`, controller.laws.tracking); assumed_delay_s:
    the sensing-to-actuation delay the controller compensates (None: what the rig declares);
    model: one BellowParams per bellow (a rig profile) as the controller's model, on `bellow`'s
    limits and travel (None: `bellow` for every one). protocol: the steps the run goes through
    (loop.protocol_steps), seeded by protocol_seed; duration_s then bounds the run (the
    protocol's longest), which ends when its last step does.
    """

    rate_hz: float = DEFAULT_RATE_HZ
    duration_s: float = 60.0
    trajectory: Wave = field(default_factory=custom)
    admittance_enabled: bool = True
    gains: AdmittanceGains = field(default_factory=AdmittanceGains)
    gain_ramp_s: float = 1.0
    weights: SdreWeights = None  # type: ignore[assignment]  # None: the law's default_weights
    bellow: BellowParams = field(default_factory=lambda: BellowParams(travel_max_m=31.2e-3))
    velocity_filter_s: float = 0.02
    force_limit_n: float = DEFAULT_FORCE_LIMIT_N
    law: str = "offset-free"
    assumed_delay_s: float | None = None
    model: tuple[BellowParams, ...] | None = None
    protocol: RunProtocol | None = None
    protocol_seed: int = 0

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")
        if not self.duration_s > 0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s}")
        if not self.force_limit_n > 0:
            raise ValueError(f"force_limit_n must be > 0, got {self.force_limit_n}")
        if self.law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {self.law!r}")
        if self.weights is None:
            object.__setattr__(self, "weights", default_weights(self.law))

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
            "law": self.law,
            "assumed_delay_s": self.assumed_delay_s,
            "model": None if self.model is None else [asdict(m) for m in self.model],
            "protocol": None if self.protocol is None else self.protocol.name,
        }

    def controller_config(self, measured_pressure: bool, delay_s: float = 0.0) -> ControllerConfig:
        """The inner loop's design; delay_s is used unless assumed_delay_s overrides it."""
        return ControllerConfig(
            rate_hz=self.rate_hz,
            bellow=self.bellow,
            weights=self.weights,
            model=self.model,
            law=self.law,
            delay_s=delay_s if self.assumed_delay_s is None else self.assumed_delay_s,
            velocity_filter_s=self.velocity_filter_s,
            use_measured_pressure=measured_pressure,
            cycle_period_s=self.trajectory.period_s,
            start_s=self.trajectory.start_s,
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
    """The control loop of one run on one rig; `step()` once per control period.

    Its twin `loop.batch_loop.run_batch` runs a study's points in one batched loop. Both build
    their law with `make_controller`, their reference with the admittance module's operations
    and drive rigs that share one plant step, so a point computes what its run does. Two
    remain because this one is the live loop: any `Rig` (serial too), a `Sample` per step for
    the stream, gains, admittance and trajectory changed while it runs (DesiredMotion) and a
    SafetyLimitError; the batch takes simulated rigs, fixed raised cosines and aborts points
    one by one. A batch of one took 1.05-1.23x this loop's wall time (60 s at 18 Hz into the
    round gel, medians of 3, two sessions), so it does not serve as it. One test holds them
    equal, bit for bit:
    tests/unit/loop/test_batch_loop.py::test_batched_points_equal_their_single_runs_bit_for_bit.
    """

    def __init__(
        self,
        rig: Rig,
        settings: LoopSettings,
        *,
        measured_pressure: bool | None = None,
        check_stability: bool = True,
    ) -> None:
        """check_stability: refuse (UnstableDesignError) a loop the pre-run check finds unstable
        at the rig's declared delay; only benchmarks that show what it prevents turn it off."""
        self.rig = rig
        self.settings = settings
        first = rig.read()
        self._measured_pressure = (
            first.pressure_pa is not None if measured_pressure is None else measured_pressure
        )
        # To 0.1 ms: a measured delay (the serial rig's) then reuses the tables built for it.
        self.delay_s = round(rig.declared_delay_s(settings.dt_s), 4)
        self.controller_config = settings.controller_config(self._measured_pressure, self.delay_s)
        self.controller = make_controller(self.controller_config, check_stability=check_stability)
        n = rig.info.n_bellows
        self.admittance = AdmittanceFilter(
            settings.gains,
            settings.dt_s,
            n,
            settings.gain_ramp_s,
            enabled=settings.admittance_enabled,
        )
        self.desired = DesiredMotion(settings.trajectory)
        self.steps_done = 0
        #: Control steps the run is extended by: the spans it was suspended (loop.suspension).
        self.extra_steps = 0
        #: A replay's or a twin's end: its source's last step, whatever it held (a source that
        #: was aborted during a suspension has no resume to end the hold with).
        self.stop_at_step: int | None = None
        self.vented = False
        self.held: Held | None = None
        self._last_disp_m: FloatArray | None = None
        self.protocol: ProtocolProgress | None = None
        if settings.protocol is not None:
            clock = ProtocolClock(settings.protocol, settings.rate_hz)
            self.protocol = ProtocolProgress(clock, settings.protocol_seed)

    def check(self) -> LoopReport:
        """The full pre-run check of this loop: spectral radius, delay and parameter margins."""
        return check_loop(self.controller_config)

    @property
    def t_s(self) -> float:
        """Run time of the next step (s), counted in control periods from the start."""
        return self.steps_done * self.settings.dt_s

    @property
    def done(self) -> bool:
        if self.stop_at_step is not None:
            return self.steps_done >= self.stop_at_step
        if self.held is not None:
            return False  # a suspended run holds until it resumes or is aborted
        if self.steps_done >= self.settings.n_steps + self.extra_steps:
            return True
        return self.protocol is not None and self.protocol.clock.over(self.steps_done)

    def take_transitions(self) -> list[StepTransition]:
        """The protocol steps entered since the last call (none without a protocol)."""
        return [] if self.protocol is None else self.protocol.take()

    @property
    def trajectory(self) -> Wave:
        return self.desired.trajectory

    @property
    def trajectory_origin_s(self) -> float:
        """Run time at which the current trajectory's clock reads zero (moves on a switch)."""
        return self.desired.origin_s

    @property
    def pressure_measured(self) -> bool:
        """Whether the rig measures chamber pressure (else the stored pressure is the
        controller's estimate p̂)."""
        return self._measured_pressure

    @property
    def admittance_enabled(self) -> bool:
        return self.admittance.enabled

    def set_gains(self, gains: AdmittanceGains, ramp_s: float | None = None) -> None:
        """New admittance gains, ramped (validated against the rate by the filter)."""
        self.admittance.set_gains(gains, ramp_s)

    def set_admittance_enabled(self, enabled: bool) -> None:
        """Fade the admittance law in or out over the gain ramp: x_r never steps."""
        if enabled != self.admittance.enabled:
            self.admittance.set_enabled(enabled)

    def vent(self) -> None:
        """Vent the rig and command nothing until `unvent` (a vented hold or suspension)."""
        self.rig.vent()
        self.vented = True
        self._last_disp_m = None

    def unvent(self) -> None:
        """Control again after a vented span: the inner law's estimates followed no command
        meanwhile, so they are forgotten."""
        self.controller.reset()
        self.vented = False

    def suspend(self, *, vent: bool, condition: str = "") -> Held:
        """Hold the ring at rest, vented or relaxed under control (loop.suspension)."""
        self.held = suspend_loop(self, vent=vent, condition=condition)
        return self.held

    def resume(self) -> int:
        """Resume the held wave at the start of its cycle, faded in from where the rig is;
        returns the steps the run (and its protocol step) is extended by (loop.suspension)."""
        assert self.held is not None
        extended = resume_loop(self, self.held, self.rig.read().disp_m)
        self.held = None
        self.extra_steps += extended
        if self.protocol is not None:
            self.protocol.clock.extend(extended)
        return extended

    def set_trajectory(self, trajectory: Wave) -> None:
        """Switch the reference live without a jump (controller.motion.desired); the cycle horizon
        follows the new period, lags and origin."""
        self.desired.switch(trajectory, self.t_s)
        self.controller.set_cycle(trajectory.period_s, trajectory.start_s, self.desired.origin_s)

    def step(self) -> Sample:
        """Read, compute, command, advance one period; raises SafetyLimitError (rig vented)."""
        k = self.steps_done
        dt = self.settings.dt_s
        t = k * dt
        if self.protocol is not None and self.held is None:  # a suspension stops its clock
            self.protocol.before_step(self, k)
        reading = self.rig.read()
        self._check_finite(reading)
        self._check_force(reading.force_n)
        self.admittance.advance(reading.force_n)
        desired = self.desired.at(t)
        ref_now = desired.shifted(self.admittance.offsets())
        if self.vented:
            return self._vented_step(t, desired.disp_m, ref_now.disp_m, reading)
        ref_next = self.desired.at(t + dt).shifted(self.admittance.offsets_next())
        u = self.controller.step(
            k, reading.disp_m, reading.force_n, ref_now, ref_next, reading.pressure_pa
        )
        self.rig.command(u)
        self.rig.advance(dt)
        self.steps_done += 1
        pressure = reading.pressure_pa if reading.pressure_pa is not None else self.controller.p_hat
        return Sample(
            t,
            desired.disp_m,
            ref_now.disp_m,
            reading.disp_m,
            np.array(self.controller.v_hat, dtype=float),
            reading.force_n,
            u.copy(),
            np.array(pressure, dtype=float),
        )

    def _vented_step(
        self, t_s: float, ref_m: FloatArray, admit_ref_m: FloatArray, reading: Reading
    ) -> Sample:
        """A step of a vented hold: no command (the rig stays vented), the time passes. The
        velocity is the displacement's backward difference (the controller's estimator does not
        run); the command is 0 Pa (vent), the pressure what the rig measures, or 0 Pa gauge
        (the chamber open to atmosphere) on a rig that measures none."""
        dt = self.settings.dt_s
        last, self._last_disp_m = self._last_disp_m, reading.disp_m.copy()
        velocity = np.zeros_like(reading.disp_m) if last is None else (reading.disp_m - last) / dt
        self.rig.advance(dt)
        self.steps_done += 1
        zero = np.zeros_like(reading.disp_m)
        pressure = reading.pressure_pa if reading.pressure_pa is not None else zero
        return Sample(
            t_s,
            ref_m,
            admit_ref_m,
            reading.disp_m,
            velocity,
            reading.force_n,
            zero,
            np.array(pressure, dtype=float),
        )

    def _check_finite(self, reading: Reading) -> None:
        """SensorFaultError (the rig vented) for a reading that is not a number."""
        pressure = reading.pressure_pa
        for name, values in (("disp_m", reading.disp_m), ("force_n", reading.force_n),
                             ("pressure_pa", pressure)):  # fmt: skip
            if values is not None and not np.isfinite(values).all():
                self.rig.vent()
                bellow = int(np.flatnonzero(~np.isfinite(values))[0])
                raise SensorFaultError(
                    f"{name} must be finite, got {values} (bellow {bellow}); the rig was vented"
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


@dataclass
class Recording:
    """The samples of a run as arrays: t_s (N,) and each SAMPLE_FIELDS name (N, 5); loop_s:
    the wall time the steps took (s), without the loop's construction (NaN if not timed)."""

    t_s: FloatArray
    fields: dict[str, FloatArray]
    loop_s: float = math.nan

    @classmethod
    def from_samples(cls, samples: list[Sample], loop_s: float = math.nan) -> Recording:
        t = np.array([s.t_s for s in samples])
        fields = {f: np.array([getattr(s, f) for s in samples]) for f in SAMPLE_FIELDS}
        return cls(t, fields, loop_s)

    def __getitem__(self, name: str) -> FloatArray:
        return self.t_s if name == "t_s" else self.fields[name]

    def __len__(self) -> int:
        return int(self.t_s.size)


def run_closed_loop(
    rig: Rig,
    settings: LoopSettings,
    progress: Callable[[int, int], None] | None = None,
    *,
    check_stability: bool = True,
) -> Recording:
    """Run `settings.duration_s` of closed loop on `rig`; returns every step's sample.

    progress(step, n_steps) is called every 1 % of the run. The rig is vented at the end (or on
    any error) but not closed: the caller owns it.
    """
    loop = ClosedLoop(rig, settings, check_stability=check_stability)
    samples: list[Sample] = []
    n = settings.n_steps
    every = max(1, n // 100)
    start = time.perf_counter()
    try:
        while not loop.done:
            samples.append(loop.step())
            if progress is not None and loop.steps_done % every == 0:
                progress(loop.steps_done, n)
    finally:
        rig.vent()
    return Recording.from_samples(samples, time.perf_counter() - start)
