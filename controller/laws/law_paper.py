"""The paper-literal FT-SDRE law of model.md §5, kept selectable (`law: paper`).

Per control step, for every bellow: estimate v (filtered difference of x) and p (the sensor, or
the exact ZOH model of the regulator lag); freeze A(X), B, w = B_d F and z = [x_r, ẋ_r];
evaluate P(τ), g(τ) in closed form for the horizon's time to go; apply

    u = sat(−R⁻¹ Bᵀ (P X − g), u_min, u_max)

The cost penalises the absolute pressure, which trades a steady position error for pressure,
and nothing compensates a sensing delay: `offset-free` is the law for a real rig. The terminal
condition carries a pressure weight (S_f = Cᵀ F_T C + s_p e₃e₃ᵀ, g_f = Cᵀ F_T z + s_p p_eq e₃,
p_eq = (k(x_r) x_r + F)/A_b), so the command does not collapse to zero as τ → 0.
"""

from __future__ import annotations

import math

import numpy as np

from controller.laws.design import ControllerConfig, FloatArray, Solver, check_reading
from controller.laws.law_base import SdreLaw
from controller.laws.reference import ReferencePoint


class PaperLaw(SdreLaw):
    """Finite-time SDRE tracking of z = [x_r, ẋ_r] for every bellow, as the paper states it."""

    def __init__(self, config: ControllerConfig, *, solver: Solver | None = None) -> None:
        super().__init__(config, solver=solver)
        self._p_decay = np.exp(-config.dt_s / self._plant.pressure_lag_s)
        tau_v = config.velocity_filter_s
        self._v_alpha = math.exp(-config.dt_s / tau_v) if tau_v > 0 else 0.0
        self.reset()

    def reset(self) -> None:
        """Forget the estimator state (start of a run)."""
        n = self.config.n_bellows
        self._X = np.zeros((n, 3, 1))
        self._z = np.zeros((n, 2))
        self._w = np.zeros((n, 3))
        self._x_terminal = np.zeros((n, 3))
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
        step: int,
        disp_m: FloatArray,
        force_n: FloatArray,
        ref_now: ReferencePoint,
        ref_next: ReferencePoint,
        pressure_pa: FloatArray | None = None,
    ) -> FloatArray:
        """One control step for every bellow; returns the saturated pressure command u (Pa)."""
        check_reading(disp_m, force_n, pressure_pa)
        v_hat, p_hat = self.estimate(disp_m, pressure_pa)
        X, z, w = self._X, self._z, self._w
        X[:, 0, 0], X[:, 1, 0], X[:, 2, 0] = disp_m, v_hat, p_hat
        A = self.state_matrix(disp_m)
        z[:, 0], z[:, 1] = ref_now.disp_m, ref_now.vel_m_s
        plant = self._plant
        w[:, 1] = -force_n / plant.mass_kg  # B_d F
        tau = self._horizon.time_to_go(step, disp_m.shape[0])
        x_r = ref_now.disp_m
        self._x_terminal[:, :2] = z
        spring = (plant.stiffness_n_per_m + plant.hardening_n_per_m3 * x_r * x_r) * x_r
        self._x_terminal[:, 2] = (spring + force_n) / plant.area_m2
        if self._solver is not None:
            P, g = self._solver(A, z, w, tau)
        else:
            P, g, _ = self._problem.solve(A, z, w, tau, self._x_terminal)
        u_eff = (self._problem.R_inv_Bt @ (g[..., None] - P @ X))[:, 0, 0]
        self.u_pa = self.command(u_eff)
        # The model pressure estimate advances with the command now held for one period.
        applied = self._regulators.to_effective(self.u_pa)
        self._p_hat = self._p_decay * p_hat + (1.0 - self._p_decay) * applied
        return self.u_pa
