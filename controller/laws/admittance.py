"""Admittance outer loop: a virtual mass-spring-damper that makes the reference yield to force.

Per bellow (model.md §4)::

    M_a ë + D_a ė + K_a e = u ,   u = −(F − F_d)₊ ,   e = x_r − x_d
    x_r = x_d + e ,   ẋ_r = ẋ_d + ė

With the state s = [e, ė] this is ṡ = A s + b u, A = [[0, 1], [−K_a/M_a, −D_a/M_a]],
b = [0, 1/M_a]. The force is sampled once per control period and held over the period that ends
at the sample, so the zero-order-hold discretisation is exact (not Euler):

    s_k = Φ s_{k−1} + Γ u_k ,   [[Φ, Γ], [0, 1]] = expm([[A, b], [0, 0]] · dt)

The reference at instant k thus already answers the force read at k (no extra period of lag).

Quasi-statically the reference retreats by (F − F_d)/K_a.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from controller.model import validation as check

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AdmittanceGains:
    """Virtual dynamics M_a (kg), D_a (N·s/m), K_a (N/m) and the force set-point F_d (N).

    dead_zone: True acts only on (F − F_d)₊ (the law yields in contact above the set-point and is
    silent otherwise); False acts on F − F_d, so a force below F_d pulls the reference forward.
    Defaults give ω_a = 10 rad/s and ζ_a = 0.7.
    """

    mass_kg: float = 10.0
    damping_n_s_per_m: float = 140.0
    stiffness_n_per_m: float = 1000.0
    force_setpoint_n: float = 0.0
    dead_zone: bool = True

    def __post_init__(self) -> None:
        check.positive("mass_kg", self.mass_kg)
        check.non_negative("damping_n_s_per_m", self.damping_n_s_per_m)
        check.positive("stiffness_n_per_m", self.stiffness_n_per_m)
        if not math.isfinite(self.force_setpoint_n):
            raise ValueError(f"force_setpoint_n must be finite, got {self.force_setpoint_n!r}")
        if not isinstance(self.dead_zone, bool):
            raise TypeError(f"dead_zone must be a bool, got {self.dead_zone!r}")

    @property
    def omega_rad_s(self) -> float:
        """Natural frequency ω_a = √(K_a / M_a) (rad/s)."""
        return math.sqrt(self.stiffness_n_per_m / self.mass_kg)

    @property
    def zeta(self) -> float:
        """Damping ratio ζ_a = D_a / (2 √(K_a M_a)) (dimensionless)."""
        return self.damping_n_s_per_m / (2.0 * math.sqrt(self.stiffness_n_per_m * self.mass_kg))

    def validate_for_rate(self, rate_hz: float) -> None:
        """Raise ValueError unless ω_a is below the sampling Nyquist rate π · rate_hz (rad/s).

        Above it the sampled force cannot describe the virtual dynamics (aliasing), even though
        the exact discretisation itself would stay stable.
        """
        check.positive("rate_hz", rate_hz)
        nyquist_rad_s = math.pi * rate_hz
        if self.omega_rad_s >= nyquist_rad_s:
            raise ValueError(
                f"admittance ω_a = √(stiffness_n_per_m/mass_kg) = {self.omega_rad_s:.4g} rad/s "
                f"must be below the Nyquist rate π·rate_hz = {nyquist_rad_s:.4g} rad/s at "
                f"{rate_hz:g} Hz: lower stiffness_n_per_m or raise mass_kg"
            )


def zoh_matrices(gains: AdmittanceGains, dt_s: float) -> tuple[FloatArray, FloatArray]:
    """Exact ZOH of ṡ = A s + b u over dt_s: returns Φ (2, 2) and Γ (2,), s_{k+1} = Φ s_k + Γ u_k.

    Taken from the matrix exponential of the augmented system [[A, b], [0, 0]] · dt_s; u in N,
    s = [e (m), ė (m/s)].
    """
    check.positive("dt_s", dt_s)
    M, D, K = gains.mass_kg, gains.damping_n_s_per_m, gains.stiffness_n_per_m
    augmented = np.array(
        [[0.0, 1.0, 0.0], [-K / M, -D / M, 1.0 / M], [0.0, 0.0, 0.0]],
    )
    expm = scipy.linalg.expm(augmented * dt_s)
    return expm[:2, :2].copy(), expm[:2, 2].copy()


def zoh_step(state: FloatArray, Phi: FloatArray, Gamma: FloatArray, u: FloatArray) -> FloatArray:
    """One exact ZOH step s_next = Φ s + Γ u for n states at once (state (n, 2), u (n,)).

    Φ is (2, 2) or one per state (n, 2, 2), Γ (2,) or (n, 2). Written out element by element,
    (Φ₀₀ s₀ + Φ₀₁ s₁) + Γ₀ u, and never as a matrix product: a BLAS product rounds differently
    with the number of rows and the kernel the machine picks (OpenBLAS's Haswell kernels fuse
    multiply-adds in some edge cases only), and the balloon's dead zone turns that last bit into
    2 % of mean force. Elementwise, a study's batch of 5N bellows and a run's 5 compute the same
    floats on every machine.
    """
    s0, s1 = state[:, 0], state[:, 1]
    next0 = Phi[..., 0, 0] * s0 + Phi[..., 0, 1] * s1 + Gamma[..., 0] * u
    next1 = Phi[..., 1, 0] * s0 + Phi[..., 1, 1] * s1 + Gamma[..., 1] * u
    return np.stack((next0, next1), axis=1)


def virtual_acceleration(
    u_n: FloatArray,
    state: FloatArray,
    mass_kg: float | FloatArray,
    damping_n_s_per_m: float | FloatArray,
    stiffness_n_per_m: float | FloatArray,
) -> FloatArray:
    """ë = (u − D_a ė − K_a e)/M_a (m/s²) for states (n, 2) = [e, ė] and inputs u (N, (n,)).

    Gains are scalars (one law) or one per state (a bank of laws); the same operations either way.
    """
    return np.asarray(
        (u_n - damping_n_s_per_m * state[:, 1] - stiffness_n_per_m * state[:, 0]) / mass_kg
    )


def _interpolate(start: AdmittanceGains, end: AdmittanceGains, alpha: float) -> AdmittanceGains:
    """Gains a fraction alpha ∈ [0, 1] of the way from start to end, linear in each gain.

    The dead-zone flag cannot be blended: the end value applies from the first ramp step.
    """

    def lerp(a: float, b: float) -> float:
        return a + alpha * (b - a)

    return AdmittanceGains(
        mass_kg=lerp(start.mass_kg, end.mass_kg),
        damping_n_s_per_m=lerp(start.damping_n_s_per_m, end.damping_n_s_per_m),
        stiffness_n_per_m=lerp(start.stiffness_n_per_m, end.stiffness_n_per_m),
        force_setpoint_n=lerp(start.force_setpoint_n, end.force_setpoint_n),
        dead_zone=end.dead_zone,
    )


def smoothstep(progress: float) -> tuple[float, float]:
    """β = 3s² − 2s³ and dβ/ds = 6 s (1 − s), s in [0, 1]: a fade with zero slope at both ends."""
    s = min(max(progress, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


class AdmittanceFilter:
    """The admittance law for n bellows at once, advanced once per control period.

    `advance(F_k)` moves the state to instant k with the force just read held over the period
    that ended at k (s_k = Φ s_{k−1} + Γ u_k): the reference of instant k already answers the
    force of instant k, with no extra period of lag. `offsets()` gives e, ė, ë at instant k and
    `offsets_next()` the same one period ahead with the force held, which is what a feed-forward
    needs to aim at the next sample.

    Gain changes are ramped linearly in (M_a, D_a, K_a, F_d) over `ramp_s` rather than stepped;
    during a ramp each step re-discretises (one 3 × 3 expm), afterwards Φ and Γ are cached again.
    Turning the law on or off fades its offset in or out over the same ramp with a smoothstep
    weight β (x_r = x_d + β e): the filter itself keeps running, so switching never steps x_r.

    Its twin `controller.laws.admittance_bank.AdmittanceBank` runs many fixed laws at once (a
    study's points). Both take their operations from this module (`zoh_matrices`, `zoh_step`,
    `virtual_acceleration`); two classes remain because what is left in each is what only it
    has: here the live run's ramps, fades and argument checks, there one set of gains per point
    and no ramps. A bank of one is not slower (a step 25 µs against this filter's 34 µs), but
    giving it the ramps and fades would make it this class. One test holds them equal, bit for
    bit:
    tests/unit/loop/test_batch_loop.py::test_batched_points_equal_their_single_runs_bit_for_bit.
    """

    def __init__(
        self,
        gains: AdmittanceGains,
        dt_s: float,
        n_bellows: int = 5,
        ramp_s: float = 1.0,
        *,
        enabled: bool = True,
    ) -> None:
        check.positive("dt_s", dt_s)
        if isinstance(n_bellows, bool) or not isinstance(n_bellows, int) or n_bellows < 1:
            raise ValueError(f"n_bellows must be an int >= 1, got {n_bellows!r}")
        check.non_negative("ramp_s", ramp_s)
        if enabled:  # a law that is off never reaches x_r: checked when it is turned on
            gains.validate_for_rate(1.0 / dt_s)
        self._dt_s = float(dt_s)
        self._n = n_bellows
        self._ramp_s = float(ramp_s)
        self._state: FloatArray = np.zeros((n_bellows, 2))
        self._input: FloatArray = np.zeros(n_bellows)  # u_k = −(F_k − F_d)₊ of the last advance
        self._start = gains
        self._target = gains
        self._ramp_steps = 0  # steps of the current ramp; 0 when no ramp is running
        self._ramp_done = 0
        self._enabled = enabled
        self._fade = 1.0 if enabled else 0.0  # progress s of the on/off fade, 1 = fully on
        self._fade_step = 0.0  # change of s per advance while fading
        self._load(gains)

    def _load(self, gains: AdmittanceGains) -> None:
        """Make `gains` the effective gains and cache their discretisation."""
        Phi, Gamma = zoh_matrices(gains, self._dt_s)
        self._Phi: FloatArray = Phi
        self._Gamma: FloatArray = Gamma
        self._effective = gains

    @property
    def dt_s(self) -> float:
        return self._dt_s

    @property
    def n_bellows(self) -> int:
        return self._n

    @property
    def gains(self) -> AdmittanceGains:
        """The gains in effect now (mid-ramp values while a ramp is running)."""
        return self._effective

    @property
    def target_gains(self) -> AdmittanceGains:
        """The gains the filter is ramping to (equal to `gains` once the ramp is over)."""
        return self._target

    @property
    def ramping(self) -> bool:
        return self._ramp_steps > 0

    @property
    def enabled(self) -> bool:
        """Whether the law is on (or fading in); its offset reaches x_r with weight `weight`."""
        return self._enabled

    @property
    def weight(self) -> float:
        """β in [0, 1]: how much of the offset e reaches x_r now."""
        return smoothstep(self._fade)[0]

    @property
    def state(self) -> FloatArray:
        """A copy of the state, shape (n, 2): column 0 is e (m), column 1 is ė (m/s)."""
        return self._state.copy()

    def reset(self) -> None:
        """Zero the state (x_r = x_d again) and finish any running ramp at its target gains."""
        self._state = np.zeros((self._n, 2))
        self._input = np.zeros(self._n)
        if self._effective is not self._target:
            self._load(self._target)
        self._ramp_steps = 0

    def set_enabled(self, enabled: bool, ramp_s: float | None = None) -> None:
        """Fade the law in or out over ramp_s (default the filter's; 0 switches at once).
        Turning it on validates its gains against the control rate first."""
        ramp = self._ramp_s if ramp_s is None else ramp_s
        check.non_negative("ramp_s", ramp)
        if enabled:
            self._target.validate_for_rate(1.0 / self._dt_s)
        self._enabled = bool(enabled)
        target = 1.0 if enabled else 0.0
        if ramp == 0:
            self._fade, self._fade_step = target, 0.0
        else:
            self._fade_step = (1.0 if enabled else -1.0) * self._dt_s / ramp

    def set_gains(self, gains: AdmittanceGains, ramp_s: float | None = None) -> None:
        """Ramp from the current effective gains to `gains` over ramp_s (default: the filter's).

        The new gains are validated against the control rate first; ramp_s = 0 switches at once.
        Intermediate gains stay valid: every blended gain lies between its end values, and so
        does ω_a (K/M along a straight line is monotone).
        """
        ramp = self._ramp_s if ramp_s is None else ramp_s
        check.non_negative("ramp_s", ramp)
        gains.validate_for_rate(1.0 / self._dt_s)
        self._start = self._effective
        self._target = gains
        # A tiny slack so that e.g. 1.0 s at 100 Hz is 100 steps despite rounding.
        steps = math.ceil(ramp / self._dt_s - 1e-9) if ramp > 0 else 0
        if steps == 0:
            self._load(gains)
            self._ramp_steps = 0
        else:
            self._ramp_steps = steps
            self._ramp_done = 0

    def _advance_ramp(self) -> None:
        self._ramp_done += 1
        if self._ramp_done >= self._ramp_steps:
            self._load(self._target)  # the exact target, not a rounded blend
            self._ramp_steps = 0
        else:
            alpha = self._ramp_done / self._ramp_steps
            self._load(_interpolate(self._start, self._target, alpha))

    def advance(self, force_n: ArrayLike) -> None:
        """Move the state to now with the force F_k (N, (n,) or a scalar) just read.

        With no force above the set-point from reset on, e stays exactly zero.
        """
        force = np.asarray(force_n, dtype=float)
        if force.shape not in ((self._n,), ()):
            raise ValueError(f"force_n: expected shape ({self._n},), found {force.shape}")
        # One NaN would poison the state for good, so refuse it before touching anything.
        if not np.isfinite(force).all():
            raise ValueError(f"force_n must be finite, got {force}")
        if self._ramp_steps:
            self._advance_ramp()
        if self._fade_step:
            self._fade = min(max(self._fade + self._fade_step, 0.0), 1.0)
            if self._fade in (0.0, 1.0):
                self._fade_step = 0.0
        excess = force - self._effective.force_setpoint_n
        if self._effective.dead_zone:
            excess = np.maximum(excess, 0.0)
        self._input = -excess if excess.shape else np.full(self._n, -excess)
        self._state = zoh_step(self._state, self._Phi, self._Gamma, self._input)

    def _acceleration(self, state: FloatArray) -> FloatArray:
        g = self._effective
        return virtual_acceleration(
            self._input, state, g.mass_kg, g.damping_n_s_per_m, g.stiffness_n_per_m
        )

    def _weighted(
        self, state: FloatArray, fade: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(β e, d/dt(β e), d²/dt²(β e)) for a state and fade progress (β̈ neglected)."""
        beta, dbeta_ds = smoothstep(fade)
        beta_dot = dbeta_ds * self._fade_step / self._dt_s
        e, e_dot, e_ddot = state[:, 0], state[:, 1], self._acceleration(state)
        return beta * e, beta * e_dot + beta_dot * e, beta * e_ddot + 2.0 * beta_dot * e_dot

    def offsets(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """What the law adds to x_d, ẋ_d, ẍ_d now (m, m/s, m/s²), each (n,)."""
        return self._weighted(self._state, self._fade)

    def offsets_next(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The same one period ahead, with the force held and the gains as now."""
        state = zoh_step(self._state, self._Phi, self._Gamma, self._input)
        return self._weighted(state, min(max(self._fade + self._fade_step, 0.0), 1.0))

    def step(
        self, force_n: ArrayLike, x_d_m: ArrayLike, xdot_d_m_s: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """`advance(force_n)`, then (x_r (m), ẋ_r (m/s)) now for a desired x_d, ẋ_d, each (n,).

        x_d_m, xdot_d_m_s: (n,) or scalars. With no force above the set-point from reset on,
        x_r is x_d bit for bit.
        """
        x_d = np.asarray(x_d_m, dtype=float)
        xdot_d = np.asarray(xdot_d_m_s, dtype=float)
        for name, arr in (("x_d_m", x_d), ("xdot_d_m_s", xdot_d)):
            if arr.shape not in ((self._n,), ()):
                raise ValueError(f"{name}: expected shape ({self._n},), found {arr.shape}")
        self.advance(force_n)
        e, e_dot, _ = self.offsets()
        return x_d + e, xdot_d + e_dot
