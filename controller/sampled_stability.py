"""Check of the sampled closed loop at the controller's real rate (model.md §5).

The continuous-time SDRE loop is stable for any positive weights, but the controller samples the
plant, estimates the velocity by a filtered difference and the pressure by a model, and holds u for
one period. With the state z_k = [x, v, p, x_{k−1}, v̂_{k−1}, p̂]_k the linearised sampled loop is

    v̂_k = α v̂_{k−1} + (1 − α)(x_k − x_{k−1})/T,   u_k = −K [x_k, v̂_k, p̂_k]
    X_{k+1} = Φ_d X_k + Γ_d u_k,                   p̂_{k+1} = a p̂_k + (1 − a) u_k

with Φ_d, Γ_d the exact ZOH of the plant Jacobian, a = e^{−T/τ_p}, α = e^{−T/τ_v}. It is stable
iff the spectral radius of that 6×6 map is below one. The gain K = R⁻¹ Bᵀ P(τ) varies with the
time-to-go, so the check covers the travel range and the sequence of τ the horizon visits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from controller.ftsdre import FiniteHorizonProblem, StableBasis
from controller.params import BellowParams
from controller.sdc import input_matrix, jacobian_matrix, state_matrix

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


def _horizon_taus(horizon: str, dt_s: float, horizon_s: float, max_window_s: float) -> FloatArray:
    """The times to go the loop visits, in order: one cycle, the run's last window, or τ fixed."""
    if horizon == "receding":
        return np.array([horizon_s])
    window = horizon_s if horizon == "cycle" else min(horizon_s, max_window_s)
    n = max(1, round(window / dt_s))
    return np.asarray(window - dt_s * np.arange(n), dtype=np.float64)


def _product_radius(M: FloatArray) -> FloatArray:
    """Per-step spectral radius ρ(M_{N−1} ⋯ M_0)^{1/N} of each chain M: (chains, N, 6, 6)."""
    n_steps = M.shape[1]
    prod = np.broadcast_to(np.eye(M.shape[-1]), (M.shape[0], *M.shape[-2:])).copy()
    log_scale = np.zeros(M.shape[0])
    for k in range(n_steps):
        prod = M[:, k] @ prod
        norm = np.abs(prod).max(axis=(-2, -1))
        prod /= norm[:, None, None]  # renormalise: a 500 Hz cycle is 5000 factors
        log_scale += np.log(norm)
    rho = np.abs(np.linalg.eigvals(prod)).max(axis=-1)
    with np.errstate(divide="ignore"):
        return np.asarray(np.exp((np.log(rho) + log_scale) / n_steps), dtype=np.float64)


def check_sampled_loop(
    params: BellowParams,
    problem: FiniteHorizonProblem,
    rate_hz: float,
    horizon: str,
    horizon_s: float,
    *,
    velocity_filter_s: float,
    measured_pressure: bool,
    n_disp: int = 9,
    max_window_s: float = 10.0,
) -> StabilityReport:
    """Worst per-step spectral radius of the sampled loop over the travel range.

    The gain follows the time to go, so the loop is periodic (`cycle`), finite (`run`) or
    constant (`receding`). The criterion is the spectral radius of the product of the one-step
    maps over the τ sequence the horizon visits (Floquet for the cycle; the run's last
    `max_window_s`), together with the frozen loop at the steady-state gain P_ss, which is what a
    long run or cycle spends most of its time on. Freezing the brief high gains near t_f alone
    would refuse designs that are in fact stable.
    """
    dt_s = 1.0 / rate_hz
    disp = np.linspace(params.travel_min_m, params.travel_max_m, n_disp)
    basis = StableBasis(state_matrix(params, disp), problem.E, problem.V)
    taus = _horizon_taus(horizon, dt_s, horizon_s, max_window_s)
    gains_seq = (problem.R_inv_Bt @ problem.riccati(basis, taus[:, None]))[..., 0, :]  # (N, d, 3)
    gains_ss = (problem.R_inv_Bt @ basis.P_ss)[..., 0, :]  # (d, 3)
    gains = np.concatenate([gains_ss[None], gains_seq], axis=0)  # (1 + N, d, 3)
    M = sampled_loop_matrices(params, gains, disp, dt_s, velocity_filter_s, measured_pressure)
    rho_ss = np.abs(np.linalg.eigvals(M[0])).max(axis=-1)
    rho_seq = _product_radius(np.swapaxes(M[1:], 0, 1))
    rho = np.maximum(rho_ss, rho_seq)
    worst = int(np.argmax(rho))
    return StabilityReport(
        spectral_radius=float(rho[worst]),
        worst_disp_m=float(disp[worst]),
        worst_tau_s=float("inf") if rho_ss[worst] >= rho_seq[worst] else float(taus[0]),
        rate_hz=rate_hz,
    )
