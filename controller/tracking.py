"""The FT-SDRE inner loop for all bellows at once: estimate, freeze, solve, saturate (model.md §5).

Per control step, for every bellow: estimate v (filtered difference of x) and p (the sensor, or
the exact ZOH model of the regulator lag); freeze A(X), B, w = B_d F and z = [x_r, ẋ_r]; evaluate
P(τ), g(τ) in closed form for the horizon's time to go; apply

    u = sat(−R⁻¹ Bᵀ (P X − g), u_min, u_max)

and hold u until the next step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controller.ftsdre import FiniteHorizonProblem
from controller.params import BellowParams, SdreWeights
from controller.sampled_stability import StabilityReport, check_sampled_loop
from controller.sdc import C_OUT, disturbance_matrix, input_matrix, state_matrix
from controller.validation import non_negative, positive

FloatArray = NDArray[np.float64]
Solver = Callable[[FloatArray, FloatArray, FloatArray, FloatArray], tuple[FloatArray, FloatArray]]


class UnstableDesignError(ValueError):
    """The weights and rate give an unstable sampled loop; the message says which and why."""


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the inner loop is designed from. rate_hz: control rate (Hz)."""

    rate_hz: float = 18.0
    bellow: BellowParams = field(default_factory=BellowParams)
    weights: SdreWeights = field(default_factory=SdreWeights)
    n_bellows: int = 5
    velocity_filter_s: float = 0.02
    use_measured_pressure: bool = True
    cycle_period_s: float = 10.0  # trajectory period, for the `cycle` horizon
    run_duration_s: float = 60.0  # for the `run` horizon

    def __post_init__(self) -> None:
        positive("rate_hz", self.rate_hz)
        non_negative("velocity_filter_s", self.velocity_filter_s)
        positive("cycle_period_s", self.cycle_period_s)
        positive("run_duration_s", self.run_duration_s)
        if self.n_bellows < 1:
            raise ValueError(f"n_bellows must be >= 1, got {self.n_bellows}")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def horizon_s(self) -> float:
        """Longest time to go the chosen horizon produces."""
        w = self.weights
        return {"cycle": self.cycle_period_s, "run": self.run_duration_s}.get(
            w.horizon, w.receding_horizon_s
        )


class FtSdreController:
    """Finite-time SDRE tracking of z = [x_r, ẋ_r] for every bellow; refuses unstable designs."""

    def __init__(
        self,
        config: ControllerConfig,
        *,
        check_stability: bool = True,
        solver: Solver | None = None,
    ) -> None:
        """solver(A, z, w, τ) -> (P, g) replaces the batched closed form (benchmark baselines)."""
        self.config = config
        w = config.weights
        self._bellow = config.bellow
        self._problem = FiniteHorizonProblem(
            input_matrix(config.bellow), C_OUT, w.Q, w.R, w.terminal
        )
        self._solver: Solver = solver or self._batched
        self._B_d = disturbance_matrix(config.bellow)[:, 0]
        self._p_decay = math.exp(-config.dt_s / config.bellow.pressure_lag_s)
        tau_v = config.velocity_filter_s
        self._v_alpha = math.exp(-config.dt_s / tau_v) if tau_v > 0 else 0.0
        #: Run time at which the trajectory's cycles start (moves when the trajectory switches).
        self.cycle_origin_s = 0.0
        self.stability: StabilityReport | None = None
        if check_stability:
            self.stability = self._check()
        self.reset()

    def _check(self) -> StabilityReport:
        cfg = self.config
        report = check_sampled_loop(
            cfg.bellow,
            self._problem,
            cfg.rate_hz,
            cfg.weights.horizon,
            cfg.horizon_s,
            velocity_filter_s=cfg.velocity_filter_s,
            measured_pressure=cfg.use_measured_pressure,
        )
        if not report.stable:
            raise UnstableDesignError(
                f"the sampled loop is unstable at {cfg.rate_hz:g} Hz: spectral radius "
                f"{report.spectral_radius:.3g} > 1 per step at "
                f"x = {report.worst_disp_m * 1e3:.1f} mm "
                f"with Q = diag({cfg.weights.Q[0, 0]:.3g}, "
                f"{cfg.weights.Q[1, 1]:.3g}), R = {cfg.weights.R[0, 0]:.3g}; the gains are too "
                "high for this sampling period: lower the position weight Q[0,0], raise R, "
                "or raise the control rate"
            )
        return report

    def _batched(
        self, A: FloatArray, z: FloatArray, w: FloatArray, tau: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        P, g, _ = self._problem.solve(A, z, w, tau)
        return P, g

    def reset(self) -> None:
        """Forget the estimator state (start of a run)."""
        n = self.config.n_bellows
        b = self._bellow
        # Work arrays of the step, filled in place (the solver never keeps references to them).
        self._A = state_matrix(b, np.zeros(n))
        self._minus_k0_over_m = -b.stiffness_n_per_m / b.mass_kg
        self._k2_over_m = b.hardening_n_per_m3 / b.mass_kg
        self._X = np.zeros((n, 3, 1))
        self._z = np.zeros((n, 2))
        self._w = np.zeros((n, 3))
        self._tau = np.zeros(n)
        self._x_prev: FloatArray | None = None
        self._v_hat = np.zeros(n)
        self._p_hat = np.zeros(n)
        self.u_pa = np.zeros(n)

    @property
    def v_hat(self) -> FloatArray:
        """Latest velocity estimate (m/s)."""
        return self._v_hat

    @property
    def p_hat(self) -> FloatArray:
        """Pressure the next step will assume without a sensor (Pa)."""
        return self._p_hat

    def time_to_go(self, t_s: float) -> float:
        """τ = t_f − t for the configured horizon (s), always > 0 except at the run's end."""
        cfg = self.config
        horizon = cfg.weights.horizon
        if horizon == "cycle":
            phase_s = (t_s - self.cycle_origin_s) % cfg.cycle_period_s
            return cfg.cycle_period_s - phase_s
        if horizon == "run":
            return max(cfg.run_duration_s - t_s, 0.0)
        return cfg.weights.receding_horizon_s

    def estimate(
        self, disp_m: FloatArray, pressure_pa: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """Velocity (filtered difference, m/s) and pressure (sensor or ZOH model, Pa)."""
        if self._x_prev is not None:
            raw = (disp_m - self._x_prev) / self.config.dt_s
            self._v_hat = self._v_alpha * self._v_hat + (1.0 - self._v_alpha) * raw
        self._x_prev = disp_m.copy()
        if pressure_pa is not None and self.config.use_measured_pressure:
            self._p_hat = np.asarray(pressure_pa, dtype=float).copy()
        return self._v_hat, self._p_hat

    def step(
        self,
        t_s: float,
        disp_m: FloatArray,
        force_n: FloatArray,
        ref_m: FloatArray,
        ref_vel_m_s: FloatArray,
        pressure_pa: FloatArray | None = None,
    ) -> FloatArray:
        """One control step for every bellow; returns the saturated pressure command u (Pa)."""
        v_hat, p_hat = self.estimate(disp_m, pressure_pa)
        X, A, z, w = self._X, self._A, self._z, self._w
        X[:, 0, 0], X[:, 1, 0], X[:, 2, 0] = disp_m, v_hat, p_hat
        # A(X) differs between bellows only in the spring entry −k(x)/m.
        A[:, 1, 0] = self._minus_k0_over_m - self._k2_over_m * disp_m * disp_m
        z[:, 0], z[:, 1] = ref_m, ref_vel_m_s
        w[:, 1] = self._B_d[1] * force_n
        self._tau.fill(self.time_to_go(t_s))
        P, g = self._solver(A, z, w, self._tau)
        u = (self._problem.R_inv_Bt @ (g[..., None] - P @ X))[:, 0, 0]
        b = self._bellow
        self.u_pa = np.minimum(np.maximum(u, b.pressure_min_pa), b.pressure_max_pa)
        # The model pressure estimate advances with the command now held for one period.
        self._p_hat = self._p_decay * p_hat + (1.0 - self._p_decay) * self.u_pa
        return self.u_pa
