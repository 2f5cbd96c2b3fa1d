"""The simulated rig: the bellow physics of model.md §2 with an object, noise and delay.

Deterministic: a seed, an explicit substep (≤ 1 ms) and no sleeping. Per substep, every bellow
integrates, with the command u held over the control period,

    p ← p* + (p − p*) e^{−h/τ_p,i}                      (p* = u, or a solenoid line)
    [x, v, p] ← exact ZOH over h of  m ẍ = A_b p − k0 x − c ẋ + f,  ṗ = (p* − p)/τ_p
                with p* (the command, or a solenoid line) and f = −k2 x³ − F(x, ẋ) − F_fric held

so the stiff linear spring, damper and pressure lag are exact; only the hardening, contact and
friction forces are held over the 1 ms substep. Each bellow's parameters are the design values
perturbed by a few per cent, so a controller is never tested only on the exact model it was
designed with. The actuator effects (valves, friction, latency; EFFECTS.md) are off by default and
run in a separate substep loop, so the default path pays nothing for them.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from controller.model.params import BellowParams
from hardware.rig import N_BELLOWS, FloatArray, Reading, RigInfo
from hardware.simulated.actuator import SolenoidBank, ValveOptions
from hardware.simulated.friction import Friction
from hardware.simulated.objects import ContactObject, NoObject, make_object

#: Largest value of each non-negative option (SI): beyond them the twin is not a bellow rig.
OPTION_BOUNDS = {
    "disp_noise_m": 1e-3,
    "force_noise_n": 1.0,
    "pressure_noise_pa": 1e4,
    "disp_lsb_m": 1e-3,
    "force_lsb_n": 0.1,
    "pressure_lsb_pa": 1e4,
    "coulomb_n": 5.0,
    "stiction_n": 5.0,
    "command_latency_s": 0.5,
    "travel_max_m": 0.1,
}
MAX_DELAY_STEPS = 50
#: The range of each `*_scale` factor of SimulationOptions.
SCALE_BOUNDS = (0.1, 10.0)
SCALE_OPTIONS = ("stiffness_scale", "damping_scale", "area_scale", "lag_scale")


@dataclass(frozen=True)
class SimulationOptions:
    """Non-idealities of the simulated rig. Set `ideal()` for the exact design model.

    The actuator effects (hardware/simulated/EFFECTS.md) are all off by default: `valve` (on/off
    solenoid valves instead of proportional regulators), `coulomb_n`/`stiction_n` (tip friction,
    hardware/simulated/friction.py), `command_latency_s` (a new command reaches the valves that
    long after the reading it was computed from, within the period) and `delay_steps` (readings
    k control periods old). The `*_scale` factors multiply the perturbed stiffness (k0 and k2),
    damping, area and pressure lag of every bellow: a rig off the design by a known amount.
    """

    substep_s: float = 1e-3
    perturbation: float = 0.03
    disp_noise_m: float = 20e-6
    force_noise_n: float = 2e-3
    pressure_noise_pa: float = 200.0
    disp_lsb_m: float = 10e-6
    force_lsb_n: float = 1e-3
    pressure_lsb_pa: float = 100.0
    delay_steps: int = 0
    measure_pressure: bool = True
    valve: ValveOptions = field(default_factory=ValveOptions)
    coulomb_n: float = 0.0
    stiction_n: float = 0.0
    command_latency_s: float = 0.0
    travel_min_m: float = -3e-3
    travel_max_m: float = 31.5e-3
    stiffness_scale: float = 1.0
    damping_scale: float = 1.0
    area_scale: float = 1.0
    lag_scale: float = 1.0

    def __post_init__(self) -> None:
        for name, upper in OPTION_BOUNDS.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 <= value <= upper):
                raise ValueError(f"{name} must be a finite number in [0, {upper:g}], got {value!r}")
        low, high = SCALE_BOUNDS
        for name in SCALE_OPTIONS:
            value = getattr(self, name)
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(
                    f"{name} must be a finite number in [{low:g}, {high:g}], got {value!r}"
                )
        if not self.travel_min_m < 0 < self.travel_max_m:
            raise ValueError("need travel_min_m < 0 < travel_max_m")
        if isinstance(self.delay_steps, bool) or not 0 <= self.delay_steps <= MAX_DELAY_STEPS:
            raise ValueError(f"delay_steps must be in 0..{MAX_DELAY_STEPS}, got {self.delay_steps}")
        if not 0 < self.substep_s <= 1e-3:
            raise ValueError(f"substep_s must be in (0, 1e-3] (≥ 1 kHz), got {self.substep_s}")
        if not 0 <= self.perturbation < 0.5:
            raise ValueError(f"perturbation must be in [0, 0.5), got {self.perturbation}")
        if not 0 <= self.coulomb_n <= self.stiction_n:
            raise ValueError(
                f"need 0 <= coulomb_n <= stiction_n, got coulomb_n {self.coulomb_n}, "
                f"stiction_n {self.stiction_n}"
            )

    @property
    def friction(self) -> Friction:
        return Friction(coulomb_n=self.coulomb_n, stiction_n=self.stiction_n)

    @property
    def effects_on(self) -> bool:
        """True when any actuator effect needs the slower effects integrator."""
        return self.valve.switched or self.stiction_n > 0 or self.command_latency_s > 0

    def ideal(self) -> SimulationOptions:
        """The same options with no perturbation, noise, quantisation or delay."""
        return replace(
            self,
            perturbation=0.0,
            disp_noise_m=0.0,
            force_noise_n=0.0,
            pressure_noise_pa=0.0,
            disp_lsb_m=0.0,
            force_lsb_n=0.0,
            pressure_lsb_pa=0.0,
            delay_steps=0,
        )


def _perturbed(values: float, rng: np.random.Generator, spread: float) -> FloatArray:
    return values * (1.0 + spread * rng.uniform(-1.0, 1.0, N_BELLOWS))


def _quantise(x: FloatArray, lsb: float) -> FloatArray:
    return np.round(x / lsb) * lsb if lsb > 0 else x


#: The contact force (N) of every bellow at its tip position (m) and velocity (m/s).
ContactForce = Callable[[FloatArray, FloatArray], FloatArray]


def integrate_substeps(
    Z: FloatArray,
    M: FloatArray,
    drive: FloatArray,
    n_sub: int,
    contact: ContactForce | None,
) -> FloatArray:
    """n_sub substeps of [x, v, p]⁺ = M [x, v, p, x³, F] + drive, in place on Z (n, 5).

    M: (n, 3, 5) and drive (n, 3) = G_u p* of `SimulatedRig._zoh`; contact(x, v): the object's
    force, refreshed before each substep (None: no object, F stays as it is in Z). Returns the
    force of the last substep. The one plant step of a rig and of a batch of rigs (batch.py),
    so both compute the same floats. Views and a buffer are made once: a substep is a dozen
    operations on a few numbers a bellow, so what each allocates counts (60 000 substeps in a
    minute of run).
    """
    x, v, Z_col, state = Z[:, 0], Z[:, 1], Z[:, :, None], Z[:, :3]
    advanced = np.empty((Z.shape[0], 3, 1))
    force = Z[:, 4].copy()
    for _ in range(n_sub):
        np.multiply(x, x * x, out=Z[:, 3])
        if contact is not None:
            force = contact(x, v)
            Z[:, 4] = force
        np.matmul(M, Z_col, out=advanced)
        np.add(advanced[:, :, 0], drive, out=state)
    return force


def end_stops(Z: FloatArray, lo_m: float, hi_m: float) -> None:
    """Hard stops of the tip travel [lo_m, hi_m], in place on Z (n, 5): a tip past a stop is put
    back on it at rest (an inelastic stop; normal runs never reach them)."""
    x = Z[:, 0]
    if x.min() < lo_m or x.max() > hi_m:
        stopped = (x < lo_m) | (x > hi_m)
        Z[:, 0] = np.clip(x, lo_m, hi_m)
        Z[:, 1] = np.where(stopped, 0.0, Z[:, 1])


class SimulatedRig:
    """A deterministic physics model of the five-bellow ring, implementing `hardware.rig.Rig`.

    Its twin `hardware.simulated.batch.BatchRig` advances the plants of many of these rigs at
    once for a study. Both take the plant step from here (`integrate_substeps`, `end_stops`,
    `_zoh`, `_quantise`); two classes remain because this one is the Rig of a live run (RigInfo,
    timed Readings, close, the actuator-effects loop of EFFECTS.md, which a batch refuses) and
    the batch adds what only many points need (per-point vent, objects evaluated by group, each
    point's own noise generator). One test holds them equal, bit for bit:
    tests/unit/loop/test_batch_loop.py::test_batched_points_equal_their_single_runs_bit_for_bit.
    """

    def __init__(
        self,
        obj: str | ContactObject = "none",
        *,
        seed: int = 0,
        bellow: BellowParams | None = None,
        options: SimulationOptions | None = None,
        models: tuple[BellowParams, ...] | None = None,
    ) -> None:
        """models: one BellowParams per bellow (a rig profile) as the plant's true parameters,
        in place of the perturbed design; the options' scales still apply."""
        self.options = options or SimulationOptions()
        self.object = make_object(obj) if isinstance(obj, str) else obj
        self.design = bellow or BellowParams()
        self._rng = np.random.default_rng(seed)
        spread = self.options.perturbation
        d = self.design
        o = self.options

        def per_bellow(name: str) -> FloatArray:
            nominal = getattr(d, name)
            drawn = _perturbed(nominal, self._rng, spread)  # drawn always: seeds stay aligned
            if models is None:
                return drawn
            return np.array([getattr(m, name) for m in models], dtype=float)

        self.mass_kg = per_bellow("mass_kg")
        self.stiffness_n_per_m = per_bellow("stiffness_n_per_m") * o.stiffness_scale
        self.hardening_n_per_m3 = per_bellow("hardening_n_per_m3") * o.stiffness_scale
        self.damping_n_s_per_m = per_bellow("damping_n_s_per_m") * o.damping_scale
        self.area_m2 = per_bellow("area_m2") * o.area_scale
        self.pressure_lag_s = per_bellow("pressure_lag_s") * o.lag_scale
        ones = np.ones(N_BELLOWS)
        self.regulator_gain = (
            ones if models is None else np.array([m.regulator_gain for m in models])
        )
        self.regulator_offset_pa = (
            0 * ones if models is None else np.array([m.regulator_offset_pa for m in models])
        )
        self._valves = SolenoidBank(
            self.options.valve, N_BELLOWS, d.pressure_min_pa, d.pressure_max_pa
        )
        self._zoh_cache: dict[tuple[float, str], tuple[FloatArray, FloatArray]] = {}
        self.t_s = 0.0
        self._Z = np.zeros((N_BELLOWS, 5))  # [x, v, p, x³, F] per bellow
        self.force_n = np.zeros(N_BELLOWS)
        self._u_pa = np.zeros(N_BELLOWS)
        self._readings: deque[Reading] = deque(maxlen=self.options.delay_steps + 1)
        self._readings.append(self._sense())
        self._closed = False

    @property
    def info(self) -> RigInfo:
        # No port: the object simulated is the run's (its RunConfig), not a connection.
        return RigInfo(kind="simulated", n_bellows=N_BELLOWS, firmware_version="sim")

    def read(self) -> Reading:
        return self._readings[0]

    def declared_delay_s(self, dt_s: float) -> float:
        """Sensing-to-actuation delay at control period dt_s: the readings' age plus the
        command latency (s), as the options set them."""
        return self.options.delay_steps * dt_s + self.options.command_latency_s

    def command(self, pressure_pa: FloatArray) -> None:
        """Set-points, clamped to the pressure limits; each regulator aims at g u + b."""
        d = self.design
        u = np.minimum(np.maximum(pressure_pa, d.pressure_min_pa), d.pressure_max_pa)
        self._u_pa = self.regulator_gain * u + self.regulator_offset_pa

    def vent(self) -> None:
        """Open every chamber to atmosphere: command and chamber pressure drop to zero now."""
        self._u_pa = np.zeros(N_BELLOWS)
        self._Z[:, 2] = 0.0
        # A command still in flight (latency) or a valve left open must not act after a vent.
        self._valves.close_all()

    def close(self) -> None:
        if not self._closed:
            self.vent()
            self._closed = True

    def advance(self, dt_s: float) -> None:
        """Integrate the plant over dt_s in substeps of at most `options.substep_s`.

        The state lives in Z = [x, v, p, x³, F] per bellow so that one batched (3 × 5) matmul
        advances every bellow per substep; x³ and F are refreshed before each substep.
        """
        n_sub = max(1, math.ceil(dt_s / self.options.substep_s - 1e-9))
        h = dt_s / n_sub
        if self.options.effects_on:
            self.force_n = self._advance_effects(n_sub, h)
            self._end_stops(self._Z)
            self.t_s += dt_s
            self._readings.append(self._sense())
            return
        M, G_u = self._zoh(h)
        contact = None if isinstance(self.object, NoObject) else self.object.force
        self.force_n = integrate_substeps(self._Z, M, G_u * self._u_pa[:, None], n_sub, contact)
        self._end_stops(self._Z)
        self.t_s += dt_s
        self._readings.append(self._sense())

    def _advance_effects(self, n_sub: int, h_s: float) -> FloatArray:
        """The substep loop with the actuator effects of EFFECTS.md; returns the contact force.

        The new command reaches the valves `command_latency_s` into the period (rounded to a
        substep, at most the last one; the old command acts until then). The chamber relaxes to
        the valve target p* (the command, or a line, or itself when a solenoid holds) with the
        regulator lag τ_p, or with the open-valve flow lag τ_f for the on/off valve models.
        """
        o = self.options
        bank = self._valves
        M, G = self._flow_zoh(h_s) if o.valve.switched else self._zoh(h_s)
        friction = o.friction
        arrive = min(n_sub - 1, round(o.command_latency_s / h_s))
        touching = not isinstance(self.object, NoObject)
        Z = self._Z
        contact = np.zeros(N_BELLOWS) if not touching else self.force_n
        for k in range(n_sub):
            if k == arrive:
                bank.new_command(self._u_pa, Z[:, 2], n_sub * h_s)
            x = Z[:, 0]
            np.multiply(x, x * x, out=Z[:, 3])
            if touching:
                contact = self.object.force(x, Z[:, 1])
            Z[:, 4] = contact
            target = bank.target(Z[:, 2], h_s) if o.valve.switched else bank.applied_pa
            if friction.enabled:
                stuck = self._add_friction(Z, friction)
                x_before, v_before = Z[:, 0].copy(), Z[:, 1].copy()
            Z[:, :3] = (M @ Z[:, :, None])[:, :, 0] + G * target[:, None]
            if friction.enabled:
                Friction.settle(Z[:, 0], Z[:, 1], x_before, v_before, stuck)
        return contact

    def _flow_zoh(self, h_s: float) -> tuple[FloatArray, FloatArray]:
        """`_zoh` with the open-valve flow lag τ_f,i in place of τ_p,i (the same per-bellow
        perturbation: τ_f,i = τ_f · τ_p,i / τ_p)."""
        scale = self.options.valve.flow_lag_s / self.design.pressure_lag_s
        return self._zoh(h_s, lag="flow", lag_s=self.pressure_lag_s * scale)

    @property
    def disp_m(self) -> FloatArray:
        return self._Z[:, 0].copy()

    @property
    def vel_m_s(self) -> FloatArray:
        return self._Z[:, 1].copy()

    @property
    def pressure_pa(self) -> FloatArray:
        return self._Z[:, 2].copy()

    def _end_stops(self, Z: FloatArray) -> None:
        """Hard stops of the tip travel, checked once per control period: a tip past a stop is
        put back on it at rest (an inelastic stop; normal runs never reach them)."""
        end_stops(Z, self.options.travel_min_m, self.options.travel_max_m)

    def _add_friction(self, Z: FloatArray, friction: Friction) -> NDArray[np.bool_]:
        """Tip friction (friction.py) added to the force column of Z; returns the stuck mask.

        F_net is every other force on the tip: A_b p − k0 x − c ẋ − k2 x³ − F.
        """
        x, v, p = Z[:, 0], Z[:, 1], Z[:, 2]
        net = (
            self.area_m2 * p
            - self.stiffness_n_per_m * x
            - self.damping_n_s_per_m * v
            - self.hardening_n_per_m3 * Z[:, 3]
            - Z[:, 4]
        )
        force, stuck = friction.force(v, net)
        Z[:, 4] += force
        return stuck

    def _zoh(
        self, h_s: float, lag: str = "regulator", lag_s: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Per bellow, the substep map [x, v, p]⁺ = M [x, v, p, x³, F] + G_u p*.

        Exact ZOH over h_s of the linear part ẍ = (A_b p − k0 x − c ẋ + f)/m, ṗ = (p* − p)/τ
        with the nonlinear force f = −k2 x³ − F held: M is (5, 3, 5), G_u is (5, 3). τ is the
        regulator lag τ_p,i unless `lag_s` gives another (cached under the name `lag`).
        """
        key = (h_s, lag)
        cached = self._zoh_cache.get(key)
        if cached is not None:
            return cached
        lags = self.pressure_lag_s if lag_s is None else lag_s
        M = np.zeros((N_BELLOWS, 3, 5))
        G_u = np.zeros((N_BELLOWS, 3))
        for i in range(N_BELLOWS):
            m, tau = self.mass_kg[i], lags[i]
            aug = np.zeros((5, 5))  # states x, v, p; held inputs p*, f
            aug[0, 1] = 1.0
            aug[1, :3] = [
                -self.stiffness_n_per_m[i] / m,
                -self.damping_n_s_per_m[i] / m,
                self.area_m2[i] / m,
            ]
            aug[1, 4] = 1.0 / m
            aug[2, 2] = -1.0 / tau
            aug[2, 3] = 1.0 / tau
            zoh = scipy.linalg.expm(aug * h_s)
            M[i, :, :3] = zoh[:3, :3]
            M[i, :, 3] = -self.hardening_n_per_m3[i] * zoh[:3, 4]
            M[i, :, 4] = -zoh[:3, 4]
            G_u[i] = zoh[:3, 3]
        self._zoh_cache[key] = (M, G_u)
        return M, G_u

    def _sense(self) -> Reading:
        o = self.options
        noise = self._rng.standard_normal((3, N_BELLOWS))
        Z = self._Z
        disp = Z[:, 0] + o.disp_noise_m * noise[0]
        force = self.force_n + o.force_noise_n * noise[1]
        press = Z[:, 2] + o.pressure_noise_pa * noise[2]
        return Reading(
            t_s=self.t_s,
            disp_m=_quantise(disp, o.disp_lsb_m),
            force_n=np.maximum(_quantise(force, o.force_lsb_n), 0.0),
            pressure_pa=_quantise(press, o.pressure_lsb_pa) if o.measure_pressure else None,
        )
