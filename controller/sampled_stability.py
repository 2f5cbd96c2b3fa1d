"""Check of the sampled closed loop at the controller's real rate (model.md §5).

The continuous-time SDRE loop is stable for any positive weights, but the controller samples the
plant, estimates the velocity by a filtered difference and the pressure by a model, and holds u for
one period. With the state z_k = [x, v, p, x_{k−1}, v̂_{k−1}, p̂]_k the linearised sampled loop is

    v̂_k = α v̂_{k−1} + (1 − α)(x_k − x_{k−1})/T,   u_k = −K [x_k, v̂_k, p̂_k]
    X_{k+1} = Φ_d X_k + Γ_d u_k,                   p̂_{k+1} = a p̂_k + (1 − a) u_k

with Φ_d, Γ_d the exact ZOH of the plant Jacobian, a = e^{−T/τ_p}, α = e^{−T/τ_v}. It is stable
iff the spectral radius of that 6×6 map is below one. The gain K = R⁻¹ Bᵀ P(τ) varies with the
time-to-go, so the check covers the travel range and the horizon's range of τ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from controller.ftsdre import FiniteHorizonProblem
from controller.params import BellowParams
from controller.sdc import C_OUT, input_matrix, jacobian_matrix, state_matrix

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StabilityReport:
    """Worst spectral radius found and where: displacement (m) and time to go (s, inf = P_ss)."""

    spectral_radius: float
    worst_disp_m: float
    worst_tau_s: float
    rate_hz: float

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0


def sampled_loop_matrices(
    params: BellowParams,
    gains: FloatArray,
    disp_m: FloatArray,
    dt_s: float,
    velocity_filter_s: float,
    measured_pressure: bool,
) -> FloatArray:
    """The 6×6 transition matrices of the sampled loop, one per (disp, gain) pair, batched.

    gains: (..., 3) state-feedback rows K; disp_m: (...) linearisation points; returns (..., 6, 6).
    """
    A = jacobian_matrix(params, disp_m)
    B = np.broadcast_to(input_matrix(params), (*A.shape[:-1], 1))
    aug = np.zeros((*A.shape[:-2], 4, 4))
    aug[..., :3, :3] = A * dt_s
    aug[..., :3, 3:] = B * dt_s
    zoh = scipy.linalg.expm(aug)
    Phi_d, Gamma_d = zoh[..., :3, :3], zoh[..., :3, 3]
    alpha = np.exp(-dt_s / velocity_filter_s) if velocity_filter_s > 0 else 0.0
    a = np.exp(-dt_s / params.pressure_lag_s)
    v_hat = np.array([(1 - alpha) / dt_s, 0, 0, -(1 - alpha) / dt_s, alpha, 0])
    p_used = np.eye(6)[2] if measured_pressure else np.eye(6)[5]
    x_row = np.eye(6)[0]
    u_row = -(
        gains[..., 0, None] * x_row + gains[..., 1, None] * v_hat + gains[..., 2, None] * p_used
    )
    M = np.zeros((*u_row.shape[:-1], 6, 6))
    M[..., :3, :3] = Phi_d
    M[..., :3, :] += Gamma_d[..., :, None] * u_row[..., None, :]
    M[..., 3, :] = x_row
    M[..., 4, :] = v_hat
    M[..., 5, :] = (1 - a) * u_row + a * np.eye(6)[5]
    return M


def check_sampled_loop(
    params: BellowParams,
    problem: FiniteHorizonProblem,
    rate_hz: float,
    horizon_s: float,
    *,
    velocity_filter_s: float,
    measured_pressure: bool,
    n_disp: int = 9,
) -> StabilityReport:
    """Worst spectral radius of the sampled loop over the travel range and τ in (0, horizon]."""
    dt_s = 1.0 / rate_hz
    disp = np.linspace(params.travel_min_m, params.travel_max_m, n_disp)
    taus = np.array([dt_s, 2 * dt_s, 5 * dt_s, 0.5, 2.0, 1e3])
    taus = np.unique(np.clip(taus, dt_s, max(horizon_s, dt_s)))
    d, tau = np.meshgrid(disp, taus, indexing="ij")
    A = state_matrix(params, d.ravel())
    zeros2 = np.zeros((d.size, 2))
    P, _, _ = problem.solve(A, zeros2, np.zeros((d.size, 3)), tau.ravel())
    K = (problem.R_inv_Bt @ P)[..., 0, :]
    M = sampled_loop_matrices(params, K, d.ravel(), dt_s, velocity_filter_s, measured_pressure)
    rho = np.abs(np.linalg.eigvals(M)).max(axis=-1)
    worst = int(np.argmax(rho))
    return StabilityReport(
        spectral_radius=float(rho[worst]),
        worst_disp_m=float(d.ravel()[worst]),
        worst_tau_s=float(tau.ravel()[worst]),
        rate_hz=rate_hz,
    )


__all__ = ["C_OUT", "StabilityReport", "check_sampled_loop", "sampled_loop_matrices"]
