"""State-dependent coefficient (SDC) model of the bellows, model.md §2.

State X = [x, v, p] (m, m/s, Pa), input u = commanded pressure (Pa), disturbance F = contact
force (N, ≥ 0, pushes the tip outward):

    Ẋ = A(X) X + B u + B_d F
    A(X) = [[0, 1, 0], [−k(x)/m, −c/m, A_b/m], [0, 0, −1/τ_p]],  k(x) = k0 + k2 x²
    B = [0, 0, 1/τ_p]ᵀ,  B_d = [0, −1/m, 0]ᵀ

The factorisation is exact: A(X) X reproduces the nonlinear spring force (k0 + k2 x²) x.
A(X) depends on the state only through its spring entry −k(x)/m; the two laws keep one A per
bellow (`FrozenStateMatrix`) and rewrite that entry each control step with the same operations
`state_matrix` uses, so a law's A and a table's or a check's A are the same floats.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from controller.model.params import BellowParams

FloatArray = NDArray[np.float64]


class SdcParams(Protocol):
    """What A(X) is built from: one bellow's `BellowParams` (floats) or a batch of them
    (`controller.model.discrete_model.PlantArrays`, arrays of one shape), SI units."""

    @property
    def mass_kg(self) -> float | FloatArray: ...
    @property
    def stiffness_n_per_m(self) -> float | FloatArray: ...
    @property
    def hardening_n_per_m3(self) -> float | FloatArray: ...
    @property
    def damping_n_s_per_m(self) -> float | FloatArray: ...
    @property
    def area_m2(self) -> float | FloatArray: ...
    @property
    def pressure_lag_s(self) -> float | FloatArray: ...


#: Output map: the tracked quantities z = [x_r, ẋ_r] are position and velocity.
C_OUT: FloatArray = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def spring_entry(params: SdcParams, disp_m: FloatArray) -> FloatArray:
    """A(X)[1, 0] = −k(x)/m = −(k0 + k2 x²)/m (1/s²), the only entry that depends on X."""
    return np.asarray(
        -(params.stiffness_n_per_m + params.hardening_n_per_m3 * disp_m**2) / params.mass_kg
    )


def state_matrix(params: SdcParams, disp_m: FloatArray) -> FloatArray:
    """A(X) for every bellow: shape (..., 3, 3), the batch shape of `disp_m` broadcast against
    the parameters' ((n,) displacements give (n, 3, 3))."""
    disp_m = np.asarray(disp_m, dtype=float)
    batch = np.broadcast_shapes(disp_m.shape, np.shape(params.mass_kg))
    A = np.zeros((*batch, 3, 3))
    A[..., 0, 1] = 1.0
    A[..., 1, 0] = spring_entry(params, disp_m)
    A[..., 1, 1] = -np.asarray(params.damping_n_s_per_m) / params.mass_kg
    A[..., 1, 2] = np.asarray(params.area_m2) / params.mass_kg
    A[..., 2, 2] = -1.0 / np.asarray(params.pressure_lag_s)
    return A


class FrozenStateMatrix:
    """A(X̂) of n bellows, frozen at each control step (the SDRE idea), in one array.

    Built once by `state_matrix`; `at(x)` rewrites only the spring entry with `spring_entry`,
    in place: a control step allocates nothing and computes the floats `state_matrix` would.
    params: one bellow's or a batch broadcastable to (n,).
    """

    def __init__(self, params: SdcParams, n_bellows: int) -> None:
        self._params = params
        self._A = state_matrix(params, np.zeros(n_bellows))

    def at(self, disp_m: FloatArray) -> FloatArray:
        """A(X) (n, 3, 3) at displacements disp_m (n,) (m); the array is reused by the next call."""
        self._A[:, 1, 0] = spring_entry(self._params, disp_m)
        return self._A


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
