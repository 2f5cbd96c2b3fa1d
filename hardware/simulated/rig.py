"""The simulated rig: the bellow physics of model.md §2 with an object, noise and delay.

Deterministic: a seed, an explicit substep (≤ 1 ms) and no sleeping. Per substep, every bellow
integrates, with the command u held over the control period,

    p ← p* + (p − p*) e^{−h/τ_p,i}                      (p* = u, or a solenoid line)
    [x, v] ← Φ_i [x, v] + Γ_i a,   a = (A_b,i p − k2,i x³ − F(x, ẋ) − F_fric)/m_i

where Φ_i, Γ_i are the exact ZOH of the linear part ẍ = −(k0,i x + c_i ẋ)/m_i + a. The stiff
linear spring, damper and lag are thus exact; only the hardening, contact and friction forces are
held over the 1 ms substep. Each bellow's parameters are the design values perturbed by a few per
cent, so a controller is never tested only on the exact model it was designed with.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg

from controller.params import BellowParams
from hardware.rig import N_BELLOWS, FloatArray, Reading, RigInfo
from hardware.simulated.actuator import SolenoidBank, ValveOptions
from hardware.simulated.objects import ContactObject, make_object


@dataclass(frozen=True)
class SimulationOptions:
    """Non-idealities of the simulated rig. Set `ideal()` for the exact design model."""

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
    travel_min_m: float = -3e-3
    travel_max_m: float = 31.5e-3

    def __post_init__(self) -> None:
        if not 0 < self.substep_s <= 1e-3:
            raise ValueError(f"substep_s must be in (0, 1e-3] (≥ 1 kHz), got {self.substep_s}")
        if not 0 <= self.perturbation < 0.5:
            raise ValueError(f"perturbation must be in [0, 0.5), got {self.perturbation}")
        if self.delay_steps < 0:
            raise ValueError(f"delay_steps must be >= 0, got {self.delay_steps}")
        if self.stiction_n < self.coulomb_n or self.coulomb_n < 0:
            raise ValueError("need 0 <= coulomb_n <= stiction_n")

    def ideal(self) -> SimulationOptions:
        """The same options with no perturbation, noise, quantisation or delay."""
        return replace(self, perturbation=0.0, disp_noise_m=0.0, force_noise_n=0.0,
                       pressure_noise_pa=0.0, disp_lsb_m=0.0, force_lsb_n=0.0,
                       pressure_lsb_pa=0.0, delay_steps=0)


def _perturbed(values: float, rng: np.random.Generator, spread: float) -> FloatArray:
    return values * (1.0 + spread * rng.uniform(-1.0, 1.0, N_BELLOWS))


def _quantise(x: FloatArray, lsb: float) -> FloatArray:
    return np.round(x / lsb) * lsb if lsb > 0 else x


class SimulatedRig:
    """A deterministic physics model of the five-bellow ring, implementing `hardware.rig.Rig`."""

    def __init__(
        self,
        obj: str | ContactObject = "none",
        *,
        seed: int = 0,
        bellow: BellowParams | None = None,
        options: SimulationOptions | None = None,
    ) -> None:
        self.options = options or SimulationOptions()
        self.object = make_object(obj) if isinstance(obj, str) else obj
        self.design = bellow or BellowParams()
        self._rng = np.random.default_rng(seed)
        spread = self.options.perturbation
        d = self.design
        self.mass_kg = _perturbed(d.mass_kg, self._rng, spread)
        self.stiffness_n_per_m = _perturbed(d.stiffness_n_per_m, self._rng, spread)
        self.hardening_n_per_m3 = _perturbed(d.hardening_n_per_m3, self._rng, spread)
        self.damping_n_s_per_m = _perturbed(d.damping_n_s_per_m, self._rng, spread)
        self.area_m2 = _perturbed(d.area_m2, self._rng, spread)
        self.pressure_lag_s = _perturbed(d.pressure_lag_s, self._rng, spread)
        self._valves = SolenoidBank(self.options.valve, N_BELLOWS, d.pressure_min_pa,
                                    d.pressure_max_pa)
        self._zoh_cache: dict[float, tuple[FloatArray, ...]] = {}
        self.t_s = 0.0
        self.disp_m = np.zeros(N_BELLOWS)
        self.vel_m_s = np.zeros(N_BELLOWS)
        self.pressure_pa = np.zeros(N_BELLOWS)
        self.force_n = np.zeros(N_BELLOWS)
        self._u_pa = np.zeros(N_BELLOWS)
        self._readings: deque[Reading] = deque(maxlen=self.options.delay_steps + 1)
        self._readings.append(self._sense())
        self._closed = False

    @property
    def info(self) -> RigInfo:
        return RigInfo(kind="simulated", n_bellows=N_BELLOWS, firmware_version="sim",
                       port=self.object.name)

    def read(self) -> Reading:
        return self._readings[0]

    def command(self, pressure_pa: FloatArray) -> None:
        d = self.design
        self._u_pa = np.clip(np.asarray(pressure_pa, dtype=float), d.pressure_min_pa,
                             d.pressure_max_pa)

    def vent(self) -> None:
        self._u_pa = np.zeros(N_BELLOWS)
        self.pressure_pa = np.zeros(N_BELLOWS)

    def close(self) -> None:
        if not self._closed:
            self.vent()
            self._closed = True

    def advance(self, dt_s: float) -> None:
        """Integrate the plant over dt_s in substeps of at most `options.substep_s`."""
        n_sub = max(1, math.ceil(dt_s / self.options.substep_s - 1e-9))
        h = dt_s / n_sub
        phi00, phi01, phi10, phi11, g0, g1, p_decay = self._zoh(h)
        x, v, p, u = self.disp_m, self.vel_m_s, self.pressure_pa, self._u_pa
        k2, area, mass = self.hardening_n_per_m3, self.area_m2, self.mass_kg
        solenoid = self.options.valve.model == "solenoid"
        friction = self.options.stiction_n > 0
        obj = self.object
        lo, hi = self.options.travel_min_m, self.options.travel_max_m
        force = self.force_n
        for _ in range(n_sub):
            target = self._valves.target(u, p, h) if solenoid else u
            p = target + (p - target) * p_decay
            force = obj.force(x, v)
            net = area * p - k2 * x**3 - force
            if friction:
                net, stuck = self._friction(net, x, v)
            acc = net / mass
            x_new = phi00 * x + phi01 * v + g0 * acc
            v = phi10 * x + phi11 * v + g1 * acc
            x = np.where(stuck, x, x_new) if friction else x_new
            if friction:
                v = np.where(stuck, 0.0, v)
            if x.min() < lo or x.max() > hi:
                stopped = (x < lo) | (x > hi)
                x = np.clip(x, lo, hi)
                v = np.where(stopped, 0.0, v)
        self.disp_m, self.vel_m_s, self.pressure_pa, self.force_n = x, v, p, force
        self.t_s += dt_s
        self._readings.append(self._sense())

    def _friction(
        self, net_n: FloatArray, disp_m: FloatArray, vel_m_s: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Coulomb friction with stiction on the tip; returns (net force, stuck mask).

        A tip at rest stays put while the total force on it (including the linear spring and
        damper that the exact ZOH carries) is within the stiction force F_s; moving or breaking
        away, it feels the kinetic friction F_c against its motion.
        """
        o = self.options
        total = net_n - self.stiffness_n_per_m * disp_m - self.damping_n_s_per_m * vel_m_s
        sliding = np.abs(vel_m_s) > 1e-4
        stuck = ~sliding & (np.abs(total) <= o.stiction_n)
        direction = np.where(sliding, np.sign(vel_m_s), np.sign(total))
        return net_n - o.coulomb_n * direction, stuck

    def _zoh(self, h_s: float) -> tuple[FloatArray, ...]:
        """Exact ZOH of ẍ = −(k0 x + c ẋ)/m + a over h_s, per bellow, plus the pressure decay."""
        cached = self._zoh_cache.get(h_s)
        if cached is not None:
            return cached
        phi = np.zeros((N_BELLOWS, 2, 2))
        gamma = np.zeros((N_BELLOWS, 2))
        for i in range(N_BELLOWS):
            aug = np.zeros((3, 3))
            aug[0, 1] = 1.0
            aug[1, 0] = -self.stiffness_n_per_m[i] / self.mass_kg[i]
            aug[1, 1] = -self.damping_n_s_per_m[i] / self.mass_kg[i]
            aug[1, 2] = 1.0
            zoh = scipy.linalg.expm(aug * h_s)
            phi[i], gamma[i] = zoh[:2, :2], zoh[:2, 2]
        p_decay = np.exp(-h_s / self.pressure_lag_s)
        out = (phi[:, 0, 0], phi[:, 0, 1], phi[:, 1, 0], phi[:, 1, 1], gamma[:, 0], gamma[:, 1],
               p_decay)
        self._zoh_cache[h_s] = out
        return out

    def _sense(self) -> Reading:
        o, rng = self.options, self._rng
        disp = self.disp_m + o.disp_noise_m * rng.standard_normal(N_BELLOWS)
        force = self.force_n + o.force_noise_n * rng.standard_normal(N_BELLOWS)
        press = self.pressure_pa + o.pressure_noise_pa * rng.standard_normal(N_BELLOWS)
        return Reading(
            t_s=self.t_s,
            disp_m=_quantise(disp, o.disp_lsb_m),
            force_n=np.maximum(_quantise(force, o.force_lsb_n), 0.0),
            pressure_pa=_quantise(press, o.pressure_lsb_pa) if o.measure_pressure else None,
        )
