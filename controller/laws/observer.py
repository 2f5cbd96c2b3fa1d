"""State and disturbance estimation with a known sensing delay: offset-free and delay-robust.

Augmented state per bellow ξ = [x, v, p, d_F, d_p] (m, m/s, Pa, N, Pa): the plant of
`controller.model.discrete_model` plus two constant disturbances, an unmeasured force d_F that adds
to the contact force and a regulator offset d_p that adds to the command (model.md §2 with what the
design values miss):

    X⁺ = Φ X + Γ_u (u + d_p) + Γ_f (2 k2 x₀³ − F − d_F),   d⁺ = d
    y  = [x, p] + noise          (y = x alone on a rig without pressure sensors: ξ has no d_p)

As many disturbances as measured outputs is what makes tracking offset-free (Pannocchia and
Rawlings 2003): at a steady state the innovations vanish, so the estimate equals the measurement
and a law that brings the estimate to the reference brings the plant there too.

The filter is the steady-state Kalman filter of that model, its gain L(x₀) tabulated over the
travel like Φ. A reading arrives D = n T + δ after it was taken (n whole periods, 0 ≤ δ < T);
the filter runs on the readings' own time line and the estimate of *now* rolls the newest
posterior forward over D with the commands already sent (a model-based predictor):

    ξ_{j|j} = ξ_{j|j−1} + L (y_j − H ξ_{j|j−1})
    now:  δ with u_{k−n−1}, then u_{k−n}, …, u_{k−1} for one period each
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.laws.grid_table import GridTable
from controller.model import validation as check
from controller.model.discrete_model import (
    Models,
    PlantArrays,
    ZohTable,
    plant_arrays,
    tangent_force_n,
    tangent_zoh,
    zoh_table,
)

FloatArray = NDArray[np.float64]

#: Points over the travel at which the Kalman gain is designed (it varies slowly with x₀).
GAIN_POINTS = 33


@dataclass(frozen=True)
class ObserverTuning:
    """Noise levels the Kalman gain is designed for (standard deviations, SI units).

    Measurement: displacement and pressure sensors (noise and quantisation together). Process,
    per control period: model error on x, v, p, and the random walks of d_F and d_p, whose sizes
    set how fast an offset is learned (larger: faster, noisier).
    """

    disp_noise_m: float = 25e-6
    pressure_noise_pa: float = 250.0
    disp_process_m: float = 2e-6
    vel_process_m_s: float = 1e-4
    pressure_process_pa: float = 100.0
    force_walk_n: float = 2e-3
    offset_walk_pa: float = 60.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            check.positive(name, getattr(self, name))


def filter_riccati(
    F: FloatArray, H: FloatArray, Q_n: FloatArray, R_n: FloatArray, max_iter: int = 64
) -> FloatArray:
    """Prior covariances P⁻ (..., n, n) of the filter DARE, for a stack of F (..., n, n):

        P = F P Fᵀ − F P Hᵀ (H P Hᵀ + R)⁻¹ H P Fᵀ + Q

    by the structure-preserving doubling algorithm (Chu, Fan and Lin 2005) on the dual control
    form X = Q + Aᵀ X (I + G X)⁻¹ A, A = Fᵀ, G = Hᵀ R⁻¹ H, batched: A ← A (I + G X)⁻¹ A,
    G ← G + A (I + G X)⁻¹ G Aᵀ, X ← X + Aᵀ X (I + G X)⁻¹ A converges quadratically (a few
    tens of microseconds per point, against milliseconds for one scipy solve; the tests check
    it against `scipy.linalg.solve_discrete_are`). Raises LinAlgError if it does not converge.
    """
    n = F.shape[-1]
    A = np.swapaxes(F, -1, -2).copy()
    G = np.broadcast_to(H.T @ np.linalg.solve(R_n, H), A.shape).copy()
    X = np.broadcast_to(Q_n, A.shape).copy()
    eye = np.eye(n)
    for _ in range(max_iter):
        W = np.linalg.inv(eye + G @ X)
        A_W = A @ W
        X_next = X + np.swapaxes(A, -1, -2) @ X @ W @ A
        G = G + A_W @ G @ np.swapaxes(A, -1, -2)
        A = A_W @ A
        done = np.abs(X_next - X).max() <= 1e-13 * max(1.0, float(np.abs(X_next).max()))
        X = X_next
        if done:
            return np.asarray(0.5 * (X + np.swapaxes(X, -1, -2)))
    raise np.linalg.LinAlgError(
        "the filter Riccati equation did not converge: (F, H) undetectable?"
    )


def kalman_gain(F: FloatArray, H: FloatArray, Q_n: FloatArray, R_n: FloatArray) -> FloatArray:
    """Steady-state filter gains L = P⁻Hᵀ(H P⁻ Hᵀ + R)⁻¹ for a stack of F: (..., n, outputs)."""
    P = filter_riccati(F, H, Q_n, R_n)
    S = H @ P @ H.T + R_n
    return np.asarray(np.swapaxes(np.linalg.solve(S, H @ P), -1, -2))


def augmented(
    Phi: FloatArray, G_u: FloatArray, G_f: FloatArray, pressure: bool
) -> tuple[FloatArray, FloatArray]:
    """Augmented transition F (..., n, n) and output map H for ξ = [X, d_F(, d_p)]."""
    n = 5 if pressure else 4
    F = np.zeros((*Phi.shape[:-2], n, n))
    F[..., :3, :3] = Phi
    F[..., :3, 3] = -G_f
    F[..., 3:, 3:] = np.eye(n - 3)
    if pressure:
        F[..., :3, 4] = G_u
    H = np.zeros((2, n)) if pressure else np.zeros((1, n))
    H[0, 0] = 1.0
    if pressure:
        H[1, 2] = 1.0
    return F, H


def noise_covariances(tuning: ObserverTuning, pressure: bool) -> tuple[FloatArray, FloatArray]:
    """Process Q_n (n, n) and measurement R_n covariances of the augmented model."""
    t = tuning
    process = [t.disp_process_m, t.vel_process_m_s, t.pressure_process_pa, t.force_walk_n]
    measure = [t.disp_noise_m]
    if pressure:
        process.append(t.offset_walk_pa)
        measure.append(t.pressure_noise_pa)
    return np.diag(np.square(process)), np.diag(np.square(measure))


@functools.lru_cache(maxsize=64)
def _gain_table(models: Models, dt_s: float, pressure: bool, tuning: ObserverTuning) -> FloatArray:
    """Kalman gains (models, GAIN_POINTS, n_states, outputs) over the table's grid (built once)."""
    grid = zoh_table(models, dt_s).grid_m
    points = np.linspace(grid[0], grid[-1], GAIN_POINTS)
    plant = plant_arrays(models)
    x0 = np.broadcast_to(points[None, :], (len(models), GAIN_POINTS))
    expand = PlantArrays(*(getattr(plant, f)[:, None] for f in PlantArrays.__dataclass_fields__))
    F, H = augmented(*tangent_zoh(expand, x0, dt_s), pressure)
    Q_n, R_n = noise_covariances(tuning, pressure)
    gains = kalman_gain(F, H, Q_n, R_n)
    gains.flags.writeable = False
    return gains


class DelayedObserver:
    """The Kalman filter on the readings' time line and its predictor to now, for n bellows.

    models: one BellowParams for every bellow, or one per bellow (a rig profile).
    """

    def __init__(
        self,
        models: Models,
        dt_s: float,
        n_bellows: int,
        *,
        measured_pressure: bool,
        delay_s: float = 0.0,
        tuning: ObserverTuning | None = None,
    ) -> None:
        check.positive("dt_s", dt_s)
        check.non_negative("delay_s", delay_s)
        self.models = models
        self.dt_s = dt_s
        self.n_bellows = n_bellows
        self.pressure = measured_pressure
        self.tuning = tuning or ObserverTuning()
        self.delay_steps = math.floor(delay_s / dt_s + 1e-9)
        self.delay_frac_s = max(0.0, delay_s - self.delay_steps * dt_s)
        self._plant = plant_arrays(models)
        self.full_table = zoh_table(models, dt_s)
        frac = self.delay_frac_s
        self.head_table = zoh_table(models, frac) if frac > 0 else None
        self.tail_table = zoh_table(models, dt_s - frac) if self.head_table else None
        self._gain_table = self._gains()
        self.reset()

    @property
    def delay_s(self) -> float:
        return self.delay_steps * self.dt_s + self.delay_frac_s

    @property
    def n_states(self) -> int:
        return 5 if self.pressure else 4

    def _gains(self) -> GridTable:
        """L per model at GAIN_POINTS displacements over the table's grid, as rows of
        n_states · outputs numbers."""
        grid = self.full_table.grid_m
        step = (grid[-1] - grid[0]) / (GAIN_POINTS - 1)
        table = _gain_table(self.models, self.dt_s, self.pressure, self.tuning)
        return GridTable(grid[0], step, table.reshape(*table.shape[:2], -1))

    def gain_at(self, disp_m: FloatArray) -> FloatArray:
        """Kalman gain (n, n_states, outputs) interpolated at x₀ = disp_m (n,), bellow i with
        model i (or the one model)."""
        return self._gain_table.rows(disp_m).reshape(disp_m.shape[0], self.n_states, -1)

    def reset(self) -> None:
        """Every bellow at rest, no disturbance learned, no command sent yet."""
        n = self.n_bellows
        self.prior = np.zeros((n, self.n_states))  # ξ_{j|j−1} at the next reading's time
        self.posterior = self.prior.copy()
        # u_{k−n−1}, …, u_{k−1}: the commands sent since the newest reading was taken.
        self._commands: deque[FloatArray] = deque(
            [np.zeros(n) for _ in range(self.delay_steps + 1)], maxlen=self.delay_steps + 1
        )
        self._force = np.zeros(n)

    def update(
        self, disp_m: FloatArray, pressure_pa: FloatArray | None, force_n: FloatArray
    ) -> None:
        """Correct the prior with a reading (taken D ago) and its contact force."""
        xi = self.prior
        L = self.gain_at(xi[:, 0])
        innovation = np.empty((xi.shape[0], L.shape[2], 1))
        innovation[:, 0, 0] = disp_m - xi[:, 0]
        if self.pressure:
            if pressure_pa is None:
                raise ValueError("pressure_pa: this observer was built for a measured pressure")
            innovation[:, 1, 0] = pressure_pa - xi[:, 2]
        self.posterior = xi + (L @ innovation)[:, :, 0]
        self._force = np.asarray(force_n, dtype=float)

    def now(self) -> FloatArray:
        """ξ at the present control instant: the posterior rolled forward over the delay."""
        xi = self.posterior.copy()
        commands = list(self._commands)
        if self.head_table is not None:
            self._advance(xi, commands[0], self.head_table)
        for u in commands[1:]:
            self._advance(xi, u, self.full_table)
        return xi

    def sent(self, u_pa: FloatArray) -> None:
        """Record the command just sent; the prior moves to the next reading's time."""
        xi = self.posterior.copy()
        commands = list(self._commands)
        if self.head_table is not None and self.tail_table is not None:
            self._advance(xi, commands[0], self.head_table)
            first = commands[1] if len(commands) > 1 else u_pa
            self._advance(xi, first, self.tail_table)
        else:
            self._advance(xi, commands[1] if len(commands) > 1 else u_pa, self.full_table)
        self.prior = xi
        self._commands.append(np.asarray(u_pa, dtype=float).copy())

    def _advance(self, xi: FloatArray, u_pa: FloatArray, table: ZohTable) -> None:
        """One step of the augmented model in place, re-linearised at each bellow's x."""
        x = xi[:, 0]
        Phi, G_u, G_f = table.at(x)
        drive = u_pa + (xi[:, 4] if self.pressure else 0.0)
        f = tangent_force_n(self._plant, x, self._force) - xi[:, 3]
        xi[:, :3] = (Phi @ xi[:, :3, None])[:, :, 0] + G_u * drive[:, None] + G_f * f[:, None]
