"""One-step maps of the linearised sampled loop, plant and controller together (loop_check).

Every map acts on the lifted state of `controller.evaluation.loop_check`, in deviations from an
equilibrium at rest at x₀ (free space). It is built by pushing each unit vector through the
linearised step of the real law: the offset-free law's Kalman gain, its ZOH tables and predictor
(taken from a `DelayedObserver` built exactly as the controller builds it) and the FT-SDRE gain
K = R⁻¹Bᵀ P(τ) at A(x₀); or the paper law's filtered difference, model pressure and
u = R⁻¹Bᵀ (g − P X), whose dependence on x through A(x) and g is taken by a central difference.
The true plant is the exact ZOH of its Jacobian with its own (varied) parameters and delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.laws.design import ControllerConfig, design_problem
from controller.laws.ftsdre import FiniteHorizonProblem, StableBasis
from controller.laws.horizon import Horizon
from controller.laws.observer import DelayedObserver, augmented
from controller.model.discrete_model import PlantArrays, tangent_zoh
from controller.model.sdc import state_matrix

FloatArray = NDArray[np.float64]
_FD_STEP_M = 1e-6


@dataclass(frozen=True)
class PlantVariation:
    """Factors of the true plant on the design: stiffness (k0, k2), damping, area, lag. (A
    study's variations of a run's settings are backend.studies.spec.Variation.)"""

    stiffness: float = 1.0
    damping: float = 1.0
    area: float = 1.0
    lag: float = 1.0

    def apply(self, plant: PlantArrays) -> PlantArrays:
        return PlantArrays(
            plant.mass_kg,
            plant.stiffness_n_per_m * self.stiffness,
            plant.hardening_n_per_m3 * self.stiffness,
            plant.damping_n_s_per_m * self.damping,
            plant.area_m2 * self.area,
            plant.pressure_lag_s * self.lag,
        )


def horizon_taus(horizon: Horizon, max_window_s: float = 10.0) -> FloatArray:
    """The times to go one bellow visits, in order: one cycle, the run's last window, or τ."""
    if horizon.kind == "receding":
        return np.array([horizon.receding_s])
    window = horizon.period_s if horizon.kind == "cycle" else min(horizon.longest_s, max_window_s)
    n = max(1, round(window / horizon.dt_s))
    return np.asarray(window - horizon.dt_s * np.arange(n), dtype=np.float64)


class _Plant:
    """The true plant's ZOH pieces at each batch point, with a command delay δ_t inside T."""

    def __init__(self, plant: PlantArrays, disp_m: FloatArray, dt_s: float, frac_s: float):
        self.split = frac_s > 0
        if self.split:
            self.Phi1, self.G1, _ = tangent_zoh(plant, disp_m, frac_s)
            self.Phi2, self.G2, _ = tangent_zoh(plant, disp_m, dt_s - frac_s)
        else:
            self.Phi, self.G, _ = tangent_zoh(plant, disp_m, dt_s)

    def step(self, X: FloatArray, u_prev: FloatArray, u: FloatArray) -> FloatArray:
        """X (B, 3, C) to the next sample; u_prev acts for δ_t, then u."""
        if self.split:
            mid = self.Phi1 @ X + self.G1[:, :, None] * u_prev[:, None, :]
            return self.Phi2 @ mid + self.G2[:, :, None] * u[:, None, :]
        return self.Phi @ X + self.G[:, :, None] * u[:, None, :]


def _design_gains(config: ControllerConfig, disp_m: FloatArray, taus: FloatArray) -> FloatArray:
    """K = R⁻¹Bᵀ P(τ) at A(x₀): (steps, points, 3)."""
    problem = design_problem(config)
    basis = StableBasis(state_matrix(config.bellow, disp_m), problem.E, problem.V)
    P = problem.riccati(basis, taus[:, None])
    return np.asarray((problem.R_inv_Bt @ P)[..., 0, :])


def _paper_gains(config: ControllerConfig, disp_m: FloatArray, taus: FloatArray) -> FloatArray:
    """∂u/∂[x, v, p] of u = R⁻¹Bᵀ(g − P X) at X = [x₀, 0, p_eq], z = [x₀, 0]: (steps, pts, 3)."""
    b = config.bellow
    problem: FiniteHorizonProblem = design_problem(config)
    S, n = taus.size, disp_m.size

    def law(x: FloatArray) -> tuple[FloatArray, FloatArray]:
        z = np.broadcast_to(np.stack([disp_m, np.zeros(n)], axis=1), (S, n, 2))
        p_eq = b.stiffness_at(disp_m) * disp_m / b.area_m2
        X = np.stack([x, np.zeros(n), p_eq], axis=1)
        A = np.broadcast_to(state_matrix(b, x), (S, n, 3, 3))
        tau = np.broadcast_to(taus[:, None], (S, n))
        terminal = np.broadcast_to(np.stack([disp_m, np.zeros(n), p_eq], axis=1), (S, n, 3))
        P, g, _ = problem.solve(A, z, np.zeros((S, n, 3)), tau, terminal)
        u = (problem.R_inv_Bt @ (g[..., None] - P @ X[None, :, :, None]))[..., 0, 0]
        return u, (problem.R_inv_Bt @ P)[..., 0, :]

    u_plus, _ = law(disp_m + _FD_STEP_M)
    u_minus, _ = law(disp_m - _FD_STEP_M)
    _, K = law(disp_m)
    gains = -K
    gains[..., 0] = (u_plus - u_minus) / (2 * _FD_STEP_M)
    return np.asarray(gains)


class LinearisedLoop:
    """The controller's side of the linearised loop at the points disp_m, built once; `maps`
    closes it with a true plant (variations of the design) and a true delay. One bellow model:
    the design bellow of `config` (loop_check runs one loop per model of a rig profile)."""

    def __init__(self, config: ControllerConfig, disp_m: FloatArray) -> None:
        self.config = config
        self.disp_m = disp_m
        self.taus = horizon_taus(config.horizon())
        paper = config.law == "paper"
        self.gains = (_paper_gains if paper else _design_gains)(config, disp_m, self.taus)
        self.observer = None if paper else _observer(config)

    def maps(self, variations: list[PlantVariation], true_delay_s: float) -> FloatArray:
        """The maps (steps, variations · points, N, N) of one horizon period (one if receding)."""
        config, disp_m = self.config, self.disp_m
        dt = config.dt_s
        n_true = math.floor(true_delay_s / dt + 1e-9)
        frac_true = max(0.0, true_delay_s - n_true * dt)
        design = PlantArrays.of(config.bellow)
        plants = [v.apply(design) for v in variations]
        stacked = PlantArrays(
            *(
                np.repeat(np.stack([getattr(p, f) for p in plants]), disp_m.size)
                for f in PlantArrays.__dataclass_fields__
            )
        )
        x0 = np.tile(disp_m, len(variations))
        plant = _Plant(stacked, x0, dt, frac_true)
        gains = np.tile(self.gains, (1, len(variations), 1))
        builder: _PaperLoop | _OffsetFreeLoop
        if self.observer is None:
            builder = _PaperLoop(config, plant, n_true)
        else:
            builder = _OffsetFreeLoop(self.observer, config, plant, n_true, x0)
        return np.stack([builder.map(gains[s]) for s in range(self.taus.size)])


def _observer(config: ControllerConfig) -> DelayedObserver:
    """The observer exactly as the offset-free law builds it (one bellow is enough)."""
    return DelayedObserver(
        (config.bellow,),
        config.dt_s,
        1,
        measured_pressure=config.use_measured_pressure,
        delay_s=config.delay_s,
        tuning=config.observer,
    )


class _Layout:
    """Slices of the lifted state vector."""

    def __init__(self, sizes: dict[str, int]) -> None:
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size in sizes.items():
            self.slices[name] = slice(start, start + size)
            start += size
        self.size = start

    def get(self, Z: FloatArray, name: str) -> FloatArray:
        return Z[:, self.slices[name], :]


class _OffsetFreeLoop:
    """Plant, readings in flight, observer prior and command buffer of the offset-free law."""

    def __init__(
        self,
        obs: DelayedObserver,
        config: ControllerConfig,
        plant: _Plant,
        n_true: int,
        x0: FloatArray,
    ) -> None:
        self.plant = plant
        self.n_true = n_true
        self.obs = obs
        self.n_y = 2 if obs.pressure else 1
        self.n_u = obs.delay_steps + 1
        self.L = obs.gain_at(x0)  # (B, n_ξ, n_y)
        self.full = self._augment(obs.full_table.at(x0))
        self.head = self._augment(obs.head_table.at(x0)) if obs.head_table is not None else None
        self.tail = self._augment(obs.tail_table.at(x0)) if obs.tail_table is not None else None
        _, self.H = augmented(*obs.full_table.at(x0[:1]), obs.pressure)
        self.area = config.bellow.area_m2
        self.layout = _Layout(
            {
                "X": 3,
                "Y": self.n_true * self.n_y,
                "prior": obs.n_states,
                "U": self.n_u,
            }
        )

    def _augment(
        self, zoh: tuple[FloatArray, FloatArray, FloatArray]
    ) -> tuple[FloatArray, FloatArray]:
        F, _ = augmented(*zoh, self.obs.pressure)
        G = np.zeros(F.shape[:-1])
        G[:, :3] = zoh[1]
        return F, G

    def _advance(
        self, xi: FloatArray, u: FloatArray, model: tuple[FloatArray, FloatArray]
    ) -> FloatArray:
        F, G = model
        return F @ xi + G[:, :, None] * u[:, None, :]

    def map(self, K: FloatArray) -> FloatArray:
        lay = self.layout
        B = K.shape[0]
        Z = np.broadcast_to(np.eye(lay.size), (B, lay.size, lay.size))
        X, Y, prior = lay.get(Z, "X"), lay.get(Z, "Y"), lay.get(Z, "prior")
        U = [lay.get(Z, "U")[:, j, :] for j in range(self.n_u)]
        y = self.H[None, :, :3] @ X if self.n_true == 0 else Y[:, -self.n_y :, :]
        post = prior + self.L @ (y - self.H[None] @ prior)
        xi = post
        if self.head is not None:
            xi = self._advance(xi, U[0], self.head)
        for u_j in U[1:]:
            xi = self._advance(xi, u_j, self.full)
        d_force = xi[:, 3, :]
        d_press = xi[:, 4, :] if self.obs.pressure else 0.0
        p_ref = d_force / self.area
        deviation = xi[:, :3, :].copy()
        deviation[:, 2, :] -= p_ref
        u = p_ref - d_press - np.einsum("bi,bic->bc", K, deviation)
        nxt = post
        if self.head is not None and self.tail is not None:
            nxt = self._advance(nxt, U[0], self.head)
            nxt = self._advance(nxt, U[1] if self.n_u > 1 else u, self.tail)
        else:
            nxt = self._advance(nxt, U[1] if self.n_u > 1 else u, self.full)
        X_next = self.plant.step(X, U[-1], u)
        readings = self.H[None, :, :3] @ X
        Y_next = np.concatenate([readings, Y[:, : -self.n_y or None, :]], axis=1)[
            :, : self.n_true * self.n_y, :
        ]
        U_next = np.stack([*U[1:], u], axis=1)
        return np.concatenate([X_next, Y_next, nxt, U_next], axis=1)


class _PaperLoop:
    """Plant, readings in flight, the filtered-difference velocity, the model pressure and the
    previous command of the paper law."""

    def __init__(self, config: ControllerConfig, plant: _Plant, n_true: int) -> None:
        self.plant = plant
        self.n_true = n_true
        self.measured = config.use_measured_pressure
        self.n_y = 2
        dt = config.dt_s
        tau_v = config.velocity_filter_s
        self.alpha = math.exp(-dt / tau_v) if tau_v > 0 else 0.0
        self.a = math.exp(-dt / config.bellow.pressure_lag_s)
        self.dt = dt
        self.layout = _Layout({"X": 3, "Y": 2 * n_true, "est": 3, "u": 1})

    def map(self, K: FloatArray) -> FloatArray:
        lay = self.layout
        B = K.shape[0]
        Z = np.broadcast_to(np.eye(lay.size), (B, lay.size, lay.size))
        X, Y, est = lay.get(Z, "X"), lay.get(Z, "Y"), lay.get(Z, "est")
        u_prev = lay.get(Z, "u")[:, 0, :]
        reading = X[:, [0, 2], :] if self.n_true == 0 else Y[:, -2:, :]
        x_read, p_read = reading[:, 0, :], reading[:, 1, :]
        x_prev, v_prev, p_model = est[:, 0, :], est[:, 1, :], est[:, 2, :]
        v_hat = self.alpha * v_prev + (1 - self.alpha) * (x_read - x_prev) / self.dt
        p_used = p_read if self.measured else p_model
        u = K[:, 0, None] * x_read + K[:, 1, None] * v_hat + K[:, 2, None] * p_used
        p_next = self.a * p_used + (1 - self.a) * u
        X_next = self.plant.step(X, u_prev, u)
        readings = X[:, [0, 2], :]
        Y_next = np.concatenate([readings, Y[:, : -2 or None, :]], axis=1)[:, : 2 * self.n_true, :]
        est_next = np.stack([x_read, v_hat, p_next], axis=1)
        return np.concatenate([X_next, Y_next, est_next, u[:, None, :]], axis=1)
