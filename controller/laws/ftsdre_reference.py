"""The slow, obvious FT-SDRE solution: one system at a time through generic scipy solvers.

P_ss from `scipy.linalg.solve_continuous_are` (Schur method), D from
`solve_continuous_lyapunov`, Φ from `expm`, then the same closed form as `controller.laws.ftsdre`.
It is the baseline the batched solver is benchmarked against and an independent check of its
eigenbasis shortcuts in the tests; the control loop never uses it.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def finite_horizon_solution_scipy(
    A: FloatArray,
    B: FloatArray,
    C: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    F_T: FloatArray,
    z: FloatArray,
    w: FloatArray,
    tau_s: float,
) -> tuple[FloatArray, FloatArray]:
    """P(τ), g(τ) for ONE system (A: (n, n), B: (n, m), z: (p,), w: (n,), τ scalar)."""
    n = A.shape[0]
    R_inv_Bt = np.linalg.solve(R, B.T)
    E = B @ R_inv_Bt
    V = C.T @ Q @ C
    S_f = C.T @ F_T @ C
    P_ss = scipy.linalg.solve_continuous_are(A, B, V, R)
    A_cl = A - E @ P_ss
    D = scipy.linalg.solve_continuous_lyapunov(A_cl, E)
    Phi = scipy.linalg.expm(A_cl * tau_s)
    W = Phi @ D @ Phi.T - D
    Y = S_f - P_ss
    M = np.eye(n) + Y @ W
    P = P_ss + Phi.T @ np.linalg.solve(M, Y @ Phi)
    g_ss = np.linalg.solve(A_cl.T, P_ss @ w - C.T @ Q @ z)
    y_p = -np.linalg.solve(A_cl, E @ g_ss + w)
    g_f = C.T @ F_T @ z
    g = g_ss + Phi.T @ np.linalg.solve(M, (g_f - g_ss) + Y @ (Phi - np.eye(n)) @ y_p)
    return 0.5 * (P + P.T), g


def solve_each(
    A: FloatArray,
    B: FloatArray,
    C: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    F_T: FloatArray,
    z: FloatArray,
    w: FloatArray,
    tau_s: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """The baseline for a batch: one scipy solve per system, in a Python loop."""
    P = np.empty(A.shape)
    g = np.empty(A.shape[:-1])
    for i in range(A.shape[0]):
        P[i], g[i] = finite_horizon_solution_scipy(
            A[i], B, C, Q, R, F_T, z[i], w[i], float(tau_s[i])
        )
    return P, g
