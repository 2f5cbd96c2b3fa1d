"""State-dependent coefficient (SDC) model of the bellows, model.md §2.

State X = [x, v, p] (m, m/s, Pa), input u = commanded pressure (Pa), disturbance F = contact
force (N, ≥ 0, pushes the tip outward):

    Ẋ = A(X) X + B u + B_d F
    A(X) = [[0, 1, 0], [−k(x)/m, −c/m, A_b/m], [0, 0, −1/τ_p]],  k(x) = k0 + k2 x²
    B = [0, 0, 1/τ_p]ᵀ,  B_d = [0, −1/m, 0]ᵀ

The factorisation is exact: A(X) X reproduces the nonlinear spring force (k0 + k2 x²) x.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from controller.model.params import BellowParams

FloatArray = NDArray[np.float64]

#: Output map: the tracked quantities z = [x_r, ẋ_r] are position and velocity.
C_OUT: FloatArray = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def state_matrix(params: BellowParams, disp_m: FloatArray) -> FloatArray:
    """A(X) for every bellow: shape (n, 3, 3) for `disp_m` of shape (n,)."""
    disp_m = np.asarray(disp_m, dtype=float)
    A = np.zeros((*disp_m.shape, 3, 3))
    A[..., 0, 1] = 1.0
    A[..., 1, 0] = -params.stiffness_at(disp_m) / params.mass_kg
    A[..., 1, 1] = -params.damping_n_s_per_m / params.mass_kg
    A[..., 1, 2] = params.area_m2 / params.mass_kg
    A[..., 2, 2] = -1.0 / params.pressure_lag_s
    return A


def jacobian_matrix(params: BellowParams, disp_m: FloatArray) -> FloatArray:
    """∂f/∂X of the true dynamics (tangent stiffness k0 + 3 k2 x²), shape (n, 3, 3)."""
    A = state_matrix(params, disp_m)
    A[..., 1, 0] -= 2.0 * params.hardening_n_per_m3 * np.asarray(disp_m) ** 2 / params.mass_kg
    return A


def input_matrix(params: BellowParams) -> FloatArray:
    """B = [0, 0, 1/τ_p]ᵀ, shape (3, 1), in 1/s (pressure command to pressure rate)."""
    return np.array([[0.0], [0.0], [1.0 / params.pressure_lag_s]])


def disturbance_matrix(params: BellowParams) -> FloatArray:
    """B_d = [0, −1/m, 0]ᵀ, shape (3, 1), in 1/kg (contact force to acceleration)."""
    return np.array([[0.0], [-1.0 / params.mass_kg], [0.0]])


def derivative(
    params: BellowParams, X: FloatArray, u_pa: FloatArray, force_n: FloatArray
) -> FloatArray:
    """Ẋ = A(X) X + B u + B_d F for states X of shape (n, 3); returns shape (n, 3)."""
    x, v, p = X[..., 0], X[..., 1], X[..., 2]
    acc = (
        params.area_m2 * p - params.damping_n_s_per_m * v - params.stiffness_at(x) * x - force_n
    ) / params.mass_kg
    return np.stack([v, acc, (u_pa - p) / params.pressure_lag_s], axis=-1)
