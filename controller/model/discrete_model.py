"""The sampled bellow model: exact zero-order hold of the tangent linearisation (model.md §2).

Around a displacement x₀ the dynamics m ẍ + c ẋ + (k0 + k2 x²) x = A_b p − F, ṗ = (u − p)/τ_p
are affine to first order:

    Ẋ = J(x₀) X + b_u u + b_f f,   J = [[0, 1, 0], [−k_t/m, −c/m, A_b/m], [0, 0, −1/τ_p]]
    k_t = k0 + 3 k2 x₀²   (tangent stiffness),   b_u = [0, 0, 1/τ_p],   b_f = [0, 1/m, 0]
    f = 2 k2 x₀³ − F     (N: what the tangent spring misses at x₀, and the contact force)

which reproduces the true Ẋ exactly at x = x₀. With u and f held over a step h this integrates
exactly (the augmented matrix exponential):

    X(t + h) = Φ X(t) + Γ_u u + Γ_f f,   [[Φ, Γ_u, Γ_f], [0, 1, 0], [0, 0, 1]] = expm(M h)

Re-linearising at every step gives a one-step map whose Jacobian at an equilibrium is exactly
Φ(x₀), the ZOH of the true Jacobian. The matrices depend on x₀ only through k_t, so they are
tabulated once over the travel and interpolated linearly (error below 2e-4 of the largest entry
at 18 Hz with the default grid, checked in the tests against a direct matrix exponential).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from controller.laws.grid_table import GridTable
from controller.model.params import BellowParams

FloatArray = NDArray[np.float64]

#: Grid points of the table over the travel (plus a margin on both ends).
GRID_POINTS = 401
GRID_MARGIN_M = 5e-3


@dataclass(frozen=True)
class PlantArrays:
    """Per-bellow plant parameters as arrays (so a perturbed plant is one more instance).

    Every field has the batch shape (...), in SI units as in `BellowParams`.
    """

    mass_kg: FloatArray
    stiffness_n_per_m: FloatArray
    hardening_n_per_m3: FloatArray
    damping_n_s_per_m: FloatArray
    area_m2: FloatArray
    pressure_lag_s: FloatArray

    @classmethod
    def of(cls, params: BellowParams, shape: tuple[int, ...] = ()) -> PlantArrays:
        """The design parameters broadcast to `shape`."""

        def full(value: float) -> FloatArray:
            return np.full(shape, value, dtype=float)

        return cls(
            full(params.mass_kg),
            full(params.stiffness_n_per_m),
            full(params.hardening_n_per_m3),
            full(params.damping_n_s_per_m),
            full(params.area_m2),
            full(params.pressure_lag_s),
        )


def tangent_zoh(
    plant: PlantArrays, disp_m: ArrayLike, h_s: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Φ (..., 3, 3), Γ_u (..., 3) and Γ_f (..., 3) of the tangent model at x₀ = disp_m over h_s.

    disp_m broadcasts against the plant's batch shape. h_s = 0 gives Φ = I, Γ = 0.
    """
    x0 = np.asarray(disp_m, dtype=float)
    shape = np.broadcast_shapes(x0.shape, plant.mass_kg.shape)
    m = np.broadcast_to(plant.mass_kg, shape)
    k_t = plant.stiffness_n_per_m + 3.0 * plant.hardening_n_per_m3 * x0**2
    M = np.zeros((*shape, 5, 5))
    M[..., 0, 1] = 1.0
    M[..., 1, 0] = -np.broadcast_to(k_t, shape) / m
    M[..., 1, 1] = -np.broadcast_to(plant.damping_n_s_per_m, shape) / m
    M[..., 1, 2] = np.broadcast_to(plant.area_m2, shape) / m
    M[..., 2, 2] = -1.0 / np.broadcast_to(plant.pressure_lag_s, shape)
    M[..., 2, 3] = 1.0 / np.broadcast_to(plant.pressure_lag_s, shape)
    M[..., 1, 4] = 1.0 / m
    E = scipy.linalg.expm(M * h_s) if h_s > 0 else np.broadcast_to(np.eye(5), M.shape).copy()
    return E[..., :3, :3].copy(), E[..., :3, 3].copy(), E[..., :3, 4].copy()


def tangent_force_n(plant: PlantArrays, disp_m: FloatArray, force_n: FloatArray) -> FloatArray:
    """f = 2 k2 x₀³ − F (N), the held force input of the tangent model at x₀ = disp_m."""
    return 2.0 * plant.hardening_n_per_m3 * disp_m**3 - force_n


Models = tuple[BellowParams, ...]


@functools.lru_cache(maxsize=64)
def zoh_table(models: Models, h_s: float) -> ZohTable:
    """The table of (models, h_s), built once per process (it is never modified)."""
    return ZohTable(models, h_s)


def plant_arrays(models: Models) -> PlantArrays:
    """The models' parameters as arrays of shape (len(models),)."""
    fields = PlantArrays.__dataclass_fields__
    return PlantArrays(*(np.array([getattr(m, f) for m in models], dtype=float) for f in fields))


class ZohTable:
    """Φ, Γ_u, Γ_f of one step h_s tabulated over x₀, per bellow model.

    models: one BellowParams per bellow (or one for all); every model's travel must be the same
    (the grid is shared). `at(x)` interpolates linearly for every bellow at once, bellow i in
    table i (x outside the grid is clamped).
    """

    def __init__(self, models: Models, h_s: float, n_points: int = GRID_POINTS) -> None:
        self.h_s = h_s
        first = models[0]
        travel = (first.travel_min_m, first.travel_max_m)
        if any((m.travel_min_m, m.travel_max_m) != travel for m in models):
            raise ValueError("every bellow model must have the same travel (one shared grid)")
        lo = first.travel_min_m - GRID_MARGIN_M
        hi = first.travel_max_m + GRID_MARGIN_M
        self.grid_m = np.linspace(lo, hi, n_points)
        self._lo, self._step = lo, (hi - lo) / (n_points - 1)
        plant = plant_arrays(models)
        grid = np.broadcast_to(self.grid_m[:, None], (n_points, len(models)))
        Phi, G_u, G_f = tangent_zoh(plant, grid, h_s)
        # One row of 15 numbers per (model, grid point): one gather serves all three.
        table = np.concatenate([Phi.reshape(n_points, len(models), 9), G_u, G_f], axis=2)
        # Never written: shared between controllers (zoh_table).
        self._table = GridTable(lo, self._step, np.swapaxes(table, 0, 1))  # (models, points, 15)

    def at(self, disp_m: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Interpolated Φ (n, 3, 3), Γ_u (n, 3), Γ_f (n, 3) at x₀ = disp_m (n,)."""
        rows = self._table.rows(disp_m)
        return rows[:, :9].reshape(-1, 3, 3), rows[:, 9:12], rows[:, 12:15]
