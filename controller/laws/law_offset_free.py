"""The offset-free FT-SDRE law: estimate, predict over the delay, feed forward, correct.

Per control step k, for every bellow (model.md §5 on the deviation from the reference):

    ξ̂_k = [X̂, d̂_F, d̂_p]        Kalman filter on the (delayed) reading, rolled forward over the
                                 delay with the commands already sent (controller.laws.observer)
    X_ref = [x_r, ẋ_r, p_ref]     p_ref holds the design model on x_r against F + d̂_F
    u_ff                          the held command that moves p_ref(t_k) to p_ref(t_{k+1})
    P(τ)                          finite-horizon Riccati solution at the frozen A(X̂)
    u_k = sat(u_ff − R⁻¹Bᵀ P(τ) (X̂ − X_ref))

Where the reference is an equilibrium of the frozen model, g(τ) = P(τ) X_ref solves the g
equation with the input penalised as u − u_eq, so this is exactly the paper's law with that
cost (checked in the tests); along a moving reference u_ff carries what a frozen z cannot.
The disturbance estimates make the tracking offset-free; the predictor makes a known delay
invisible to the law. Every model runs per bellow (a rig profile may give each bellow its own),
on the effective command u_eff = g u + b the regulator aims at; the rig is sent u.
"""

from __future__ import annotations

import numpy as np

from controller.laws.design import ControllerConfig, FloatArray, Solver, check_reading
from controller.laws.ftsdre import StableBasis
from controller.laws.law_base import SdreLaw
from controller.laws.observer import DelayedObserver
from controller.laws.reference import Feedforward, ReferencePoint, reference_pressure_pa
from controller.laws.riccati_table import RiccatiTable


class OffsetFreeLaw(SdreLaw):
    """The law of the module docstring for `config.n_bellows` bellows at once."""

    def __init__(self, config: ControllerConfig, *, solver: Solver | None = None) -> None:
        super().__init__(config, solver=solver)
        self._feedforward = Feedforward(self._plant, config.dt_s)
        self.observer = DelayedObserver(
            self._models,
            config.dt_s,
            config.n_bellows,
            measured_pressure=config.use_measured_pressure,
            delay_s=config.delay_s,
            tuning=config.observer,
        )
        # A fixed time to go makes P a function of x alone: tabulate it (riccati_table).
        receding = self._horizon.kind == "receding" and solver is None
        self._table = (
            RiccatiTable(self._models, self._problem, self._horizon.receding_s)
            if receding
            else None
        )
        self.reset()

    def reset(self) -> None:
        """Forget the estimates (start of a run)."""
        n = self.config.n_bellows
        self.observer.reset()
        self._xi = np.zeros((n, self.observer.n_states))
        self.u_pa = np.zeros(n)

    @property
    def v_hat(self) -> FloatArray:
        """Velocity estimate of now (m/s)."""
        return self._xi[:, 1].copy()

    @property
    def p_hat(self) -> FloatArray:
        """Pressure estimate of now (Pa)."""
        return self._xi[:, 2].copy()

    @property
    def force_offset_n(self) -> FloatArray:
        """d̂_F: the force the design model misses (N)."""
        return self._xi[:, 3].copy()

    def riccati(self, X: FloatArray, tau_s: FloatArray) -> FloatArray:
        """P(τ) (n, 3, 3) at the frozen A(X) of every bellow."""
        if self._table is not None:
            return self._table.at(X[:, 0])
        A = self.state_matrix(X[:, 0])
        if self._solver is not None:
            P, _ = self._solver(A, X[:, :2], np.zeros_like(X), tau_s)
            return P
        basis = StableBasis(A, self._problem.E, self._problem.V)
        return self._problem.riccati(basis, tau_s)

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
        observer = self.observer
        observer.update(disp_m, pressure_pa if observer.pressure else None, force_n)
        xi = self._xi = observer.now()
        X, d_force = xi[:, :3], xi[:, 3]
        d_pressure = xi[:, 4] if observer.pressure else 0.0
        p_now = reference_pressure_pa(self._plant, ref_now, force_n, d_force)
        p_next = reference_pressure_pa(self._plant, ref_next, force_n, d_force)
        u_ff = self._feedforward.command_pa(p_now, p_next, d_pressure)
        reference = np.empty_like(X)  # X_ref = [x_r, ẋ_r, p_ref] per bellow
        reference[:, 0], reference[:, 1], reference[:, 2] = ref_now.disp_m, ref_now.vel_m_s, p_now
        deviation = X - reference
        P = self.riccati(X, self._horizon.time_to_go(step, X.shape[0]))
        feedback = (self._problem.R_inv_Bt @ (P @ deviation[:, :, None]))[:, 0, 0]
        self.u_pa = self.command(u_ff - feedback)
        observer.sent(self._regulators.to_effective(self.u_pa))
        return self.u_pa
