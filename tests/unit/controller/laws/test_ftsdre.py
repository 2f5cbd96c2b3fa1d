"""The closed-form finite-horizon solution against independent references."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from controller.laws.ftsdre import FiniteHorizonProblem, StableBasis, finite_horizon_solution
from controller.laws.ftsdre_reference import solve_each
from controller.model.params import BellowParams
from controller.model.sdc import C_OUT, disturbance_matrix, input_matrix, state_matrix


def backward_integration(A, B, C, Q, R, F_T, z, w, tau_s):
    """P(τ), g(τ) by integrating the DRE and the g equation backward from t_f (Radau, stiff).

    tau_s: one time to go, or an increasing array of them (one integration, several outputs).
    """
    taus = np.atleast_1d(np.asarray(tau_s, dtype=float))
    n = A.shape[0]
    E = B @ np.linalg.solve(R, B.T)
    V = C.T @ Q @ C
    CtQz = C.T @ Q @ z

    def rhs(_tau, y):
        P = y[: n * n].reshape(n, n)
        g = y[n * n :]
        dP = P @ A + A.T @ P - P @ E @ P + V  # d/dτ = −d/dt
        dg = (A - E @ P).T @ g + CtQz - P @ w
        return np.concatenate([dP.ravel(), dg])

    y0 = np.concatenate([(C.T @ F_T @ C).ravel(), C.T @ F_T @ z])
    if taus[-1] == 0:
        ys = np.tile(y0[:, None], (1, taus.size))
    else:
        sol = solve_ivp(
            rhs, (0.0, taus[-1]), y0, method="Radau", rtol=1e-11, atol=1e-13, t_eval=taus
        )
        assert sol.success
        ys = sol.y
    P = np.moveaxis(ys[: n * n].reshape(n, n, -1), -1, 0)
    g = ys[n * n :].T
    if np.ndim(tau_s) == 0:
        return P[0], g[0]
    return P, g


def random_system(rng, n, m, p):
    """A random stabilisable, detectable system: A with eigenvalues of either sign."""
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    Q = np.diag(rng.uniform(0.5, 2.0, p))
    R = np.diag(rng.uniform(0.5, 2.0, m))
    return A, B, C, Q, R


def rel_err(a, b, scale=0.0):
    """Largest error relative to the reference's size (or `scale` where the reference is ~0)."""
    return np.abs(a - b).max() / max(np.abs(b).max(), scale)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("terminal", ["zero", "below", "far_above"])
def test_closed_form_equals_backward_integration(seed, terminal):
    rng = np.random.default_rng(seed)
    n, m, p = int(rng.integers(2, 5)), int(rng.integers(1, 3)), 2
    A, B, C, Q, R = random_system(rng, n, m, p)
    P_ss = scipy.linalg.solve_continuous_are(A, B, C.T @ Q @ C, R)
    CPC = C @ P_ss @ C.T  # P_ss seen through the output
    F_T = {"zero": np.zeros((p, p)), "below": 0.3 * CPC, "far_above": 1e3 * CPC}[terminal]
    F_T = 0.5 * (F_T + F_T.T)
    z = rng.normal(size=p)
    w = rng.normal(size=n)
    taus = np.array([0.0, 1e-3, 0.05, 0.5, 2.0, 10.0])
    P, g = finite_horizon_solution(A, B, C, Q, R, F_T, np.tile(z, (6, 1)), np.tile(w, (6, 1)), taus)
    P_refs, g_refs = backward_integration(A, B, C, Q, R, F_T, z, w, taus)
    for k, tau in enumerate(taus):
        P_ref, g_ref = P_refs[k], g_refs[k]
        # At τ = 0 with F_T = 0 the reference is exactly zero: measure against P_ss's size.
        assert rel_err(P[k], P_ref, np.abs(P_ss).max()) < 1e-6, (tau, P[k], P_ref)
        assert rel_err(g[k], g_ref, np.abs(g).max()) < 1e-6, (tau, g[k], g_ref)
        np.testing.assert_array_equal(P[k], P[k].T)


def bellow_problem(disp_m):
    p = BellowParams()
    A = state_matrix(p, disp_m)
    B = input_matrix(p)
    Q = np.diag([1e5, 10.0])
    R = np.array([[1e-9]])
    return A, B, Q, R


@pytest.mark.parametrize("tau", [0.0, 0.02, 0.3, 3.0, 10.0])
def test_bellow_plant_matches_backward_integration(tau):
    """The real plant is badly scaled (x in m, p in Pa, R = 1e-9): the closed form still holds."""
    A, B, Q, R = bellow_problem(np.array([0.0, 12e-3]))
    F_T = 5 * Q
    z = np.array([[10e-3, 2e-3], [18e-3, -1e-3]])
    w = 0.4 * disturbance_matrix(BellowParams())[:, 0] * np.ones((2, 1))
    P, g = finite_horizon_solution(A, B, C_OUT, Q, R, F_T, z, w, np.full(2, tau))
    for k in range(2):
        P_ref, g_ref = backward_integration(A[k], B, C_OUT, Q, R, F_T, z[k], w[k], tau)
        assert rel_err(P[k], P_ref) < 1e-6
        assert rel_err(g[k], g_ref) < 1e-6


def test_terminal_value_and_steady_state():
    A, B, Q, R = bellow_problem(np.array([5e-3]))
    F_T = 5 * Q
    P0, g0 = finite_horizon_solution(A, B, C_OUT, Q, R, F_T, [[0.01, 0.0]], [[0, 0, 0]], [0.0])
    np.testing.assert_allclose(P0[0], C_OUT.T @ F_T @ C_OUT, atol=1e-9)
    np.testing.assert_allclose(g0[0], C_OUT.T @ F_T @ np.array([0.01, 0.0]), atol=1e-12)
    P_long, _ = finite_horizon_solution(A, B, C_OUT, Q, R, F_T, [[0.01, 0]], [[0, 0, 0]], [50.0])
    P_ss = scipy.linalg.solve_continuous_are(A[0], B, C_OUT.T @ Q @ C_OUT, R)
    assert rel_err(P_long[0], P_ss) < 1e-9


@pytest.mark.parametrize("q_over_r", [0.25, 1.0, 30.0])
def test_scalar_integrator_closed_form(q_over_r):
    """ẋ = u with F_T = 0: the gain is √(Q/R)·tanh(√(Q/R)·τ)."""
    R = np.array([[2.0]])
    Q = np.array([[2.0 * q_over_r]])
    taus = np.linspace(0.0, 5.0, 11)
    P, _ = finite_horizon_solution(
        np.zeros((1, 1)),
        np.ones((1, 1)),
        np.eye(1),
        Q,
        R,
        np.zeros((1, 1)),
        np.zeros((11, 1)),
        np.zeros((11, 1)),
        taus,
    )
    gain = P[:, 0, 0] / R[0, 0]
    s = np.sqrt(q_over_r)
    np.testing.assert_allclose(gain, s * np.tanh(s * taus), rtol=1e-10, atol=1e-14)


def test_are_and_lyapunov_residuals():
    rng = np.random.default_rng(7)
    for _ in range(5):
        A, B, C, Q, R = random_system(rng, 3, 1, 2)
        E = B @ np.linalg.solve(R, B.T)
        V = C.T @ Q @ C
        basis = StableBasis(A[None], E[None], V[None])
        P = basis.P_ss[0]
        res = P @ A + A.T @ P - P @ E @ P + V
        assert np.abs(res).max() < 1e-9 * max(1.0, np.abs(P).max() ** 2)
        A_cl = A - E @ P
        assert np.all(np.linalg.eigvals(A_cl).real < 0)
        D = basis.lyapunov_solution(E[None])[0]
        assert np.abs(A_cl @ D + D @ A_cl.T - E).max() < 1e-10 * np.abs(E).max()
        np.testing.assert_allclose(
            D, scipy.linalg.solve_continuous_lyapunov(A_cl, E), rtol=1e-8, atol=1e-12
        )
        tau = np.array([0.7])
        Phi = basis.transition(tau)[0]
        np.testing.assert_allclose(Phi, scipy.linalg.expm(A_cl * 0.7), rtol=1e-9, atol=1e-12)
        W = basis.gramian(B[None], np.linalg.inv(R), tau)[0]
        np.testing.assert_allclose(W, Phi @ D @ Phi.T - D, rtol=1e-8, atol=1e-12)


def test_batched_equals_scipy_baseline_on_the_plant():
    disp = np.linspace(-2e-3, 31e-3, 5)
    A, B, Q, R = bellow_problem(disp)
    rng = np.random.default_rng(3)
    z = rng.normal(scale=[5e-3, 5e-3], size=(5, 2))
    w = rng.uniform(0, 1, 5)[:, None] * disturbance_matrix(BellowParams())[:, 0]
    tau = rng.uniform(0.0, 10.0, 5)
    problem = FiniteHorizonProblem(B, C_OUT, Q, R, 5 * Q)
    P, g, _ = problem.solve(A, z, w, tau)
    P_ref, g_ref = solve_each(A, B, C_OUT, Q, R, 5 * Q, z, w, tau)
    for k in range(5):
        assert rel_err(P[k], P_ref[k]) < 1e-8
        assert rel_err(g[k], g_ref[k]) < 1e-8


def test_broadcasting_of_leading_dimensions():
    A, B, Q, R = bellow_problem(np.array([1e-3, 2e-3, 3e-3]))
    A2 = np.stack([A, A])  # (2, 3, 3, 3)
    P, g = finite_horizon_solution(A2, B, C_OUT, Q, R, 5 * Q, [0.01, 0.0], [0.0, 0.0, 0.0], 1.0)
    assert P.shape == (2, 3, 3, 3) and g.shape == (2, 3, 3)
    np.testing.assert_allclose(P[0], P[1])


def test_refuses_unstabilisable_and_negative_horizon():
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])  # the unstable mode is not reachable
    with pytest.raises(np.linalg.LinAlgError, match="stabilising"):
        finite_horizon_solution(
            A, B, np.eye(2), np.eye(2), np.eye(1), np.zeros((2, 2)), [0, 0], [0, 0], 1.0
        )
    Ab, Bb, Q, R = bellow_problem(np.array([0.0]))
    with pytest.raises(ValueError, match="tau_s"):
        finite_horizon_solution(Ab, Bb, C_OUT, Q, R, Q, [[0, 0]], [[0, 0, 0]], [-1.0])


def test_small_linalg_eig_agrees_with_numpy():
    from controller.laws import small_linalg

    rng = np.random.default_rng(11)
    H = rng.normal(size=(7, 6, 6))
    lam, vec = small_linalg.eig(H)
    assert lam.dtype == np.complex128 and vec.dtype == np.complex128
    np.testing.assert_allclose(H @ vec, vec * lam[..., None, :], atol=1e-10)
    ref = np.sort_complex(np.linalg.eigvals(H).astype(complex))
    np.testing.assert_allclose(np.sort_complex(lam), ref, atol=1e-10)
    np.testing.assert_allclose(
        small_linalg.inv(vec) @ vec, np.broadcast_to(np.eye(6), vec.shape), atol=1e-9
    )
    with pytest.raises(np.linalg.LinAlgError):
        small_linalg.inv(np.zeros((2, 3, 3), dtype=complex))
