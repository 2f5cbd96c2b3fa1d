"""Finite-time SDRE: closed-form finite-horizon Riccati solution, batched (model.md §5).

For the frozen system Ẋ = A X + B u + w with output z = C X, the finite-horizon tracking problem

    J = ½ e(t_f)ᵀ F_T e(t_f) + ½ ∫ (eᵀ Q e + uᵀ R u) dt,    e = z_ref − C X

has the optimal law u = −R⁻¹ Bᵀ (P X − g), where, with E = B R⁻¹ Bᵀ and V = Cᵀ Q C,

    −Ṗ = P A + Aᵀ P − P E P + V,            P(t_f) = S_f = Cᵀ F_T C
    −ġ = (A − E P)ᵀ g + Cᵀ Q z_ref − P w,   g(t_f) = Cᵀ F_T z_ref

Both are evaluated in closed form at the time-to-go τ = t_f − t from the stabilising steady state
P_ss, the Lyapunov solution D of A_cl D + D A_clᵀ = E (A_cl = A − E P_ss) and Φ = exp(A_cl τ):

    W = Φ D Φᵀ − D,  Y = S_f − P_ss,   P(τ) = P_ss + Φᵀ (I + Y W)⁻¹ Y Φ
    g_ss = A_cl⁻ᵀ (P_ss w − Cᵀ Q z),   y_p = −A_cl⁻¹ (E g_ss + w)
    g(τ) = g_ss + Φᵀ (I + Y W)⁻¹ [(g_f − g_ss) + Y (Φ − I) y_p]

Only decaying exponentials appear and Y is never inverted, so F_T = 0 and long horizons are fine.

Speed: everything comes from ONE batched eigendecomposition of the Hamiltonian
H = [[A, −E], [−V, −Aᵀ]]. Its stable invariant subspace [U₁; U₂] gives P_ss = U₂ U₁⁻¹, and U₁
diagonalises A_cl (A_cl U₁ = U₁ Λ). In that eigenbasis the Lyapunov equation is elementwise,
D̃_ij = Ẽ_ij / (λ_i + λ_j), W = U₁ (Ẽ ∘ expm1((λ_i + λ_j) τ) / (λ_i + λ_j)) U₁ᵀ, Φ = U₁ e^{Λτ} U₁⁻¹
and A_cl⁻¹ = U₁ Λ⁻¹ U₁⁻¹: no matrix exponential, no Lyapunov or linear solver beyond one 3×3
solve. (The eigenvector route gives P_ss to ~1e-12 relative on this plant, checked against
scipy's Schur solver in the tests, so no Newton refinement is spent.)
"""

from __future__ import annotations

from typing import TypeVar, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.laws import small_linalg

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


_NO_SOLUTION = (
    "the Riccati equation has no stabilising solution: (A, B) is not stabilisable or (A, C) "
    "has an unobservable mode on or near the imaginary axis"
)


_Array = TypeVar("_Array", FloatArray, ComplexArray)


def _t(M: _Array) -> _Array:
    """Transpose of the last two axes (a stack of matrices); `.mT` is a view, no copy."""
    return cast(_Array, M.mT)


class StableBasis:
    """The stabilising ARE solution P_ss and the eigenbasis of A_cl = A − E P_ss, batched.

    Attributes: P_ss (..., n, n); lam (..., n) closed-loop eigenvalues; U (..., n, n) their
    eigenvectors and U_inv its inverse; s (..., n, n) = λ_i + λ_j.
    """

    def __init__(self, A: FloatArray, E: FloatArray, V: FloatArray) -> None:
        n = A.shape[-1]
        H = np.empty((*A.shape[:-2], 2 * n, 2 * n))
        H[..., :n, :n] = A
        H[..., :n, n:] = -E
        H[..., n:, :n] = -V
        H[..., n:, n:] = -_t(A)
        lam, vec = small_linalg.eig(H)
        # Hamiltonian eigenvalues come in pairs (λ, −λ): exactly n are stable when P_ss exists.
        stable = lam.real < 0.0
        if np.count_nonzero(stable) != stable.size // 2:
            raise np.linalg.LinAlgError(_NO_SOLUTION)
        batch = A.shape[:-2]
        lam = lam[stable].reshape(*batch, n)
        vec = _t(_t(vec)[stable].reshape(*batch, n, 2 * n))
        U = vec[..., :n, :]
        try:
            U_inv = small_linalg.inv(U)
        except np.linalg.LinAlgError:  # the stable subspace is not a graph: no P_ss
            raise np.linalg.LinAlgError(_NO_SOLUTION) from None
        # Symmetric up to rounding; P(τ) is symmetrised once at the end.
        self.P_ss: FloatArray = (vec[..., n:, :] @ U_inv).real
        self.lam: ComplexArray = lam
        self.U: ComplexArray = U
        self.U_inv: ComplexArray = U_inv
        self.s: ComplexArray = lam[..., :, None] + lam[..., None, :]

    def transition(self, tau_s: FloatArray) -> FloatArray:
        """Φ = exp(A_cl τ) for τ of the batch shape (or broadcastable to it)."""
        return ((self.U * np.exp(self.lam * tau_s[..., None])[..., None, :]) @ self.U_inv).real

    def gramian(self, B: FloatArray, R_inv: FloatArray, tau_s: FloatArray) -> FloatArray:
        """W = Φ D Φᵀ − D = ∫₀^τ e^{A_cl r} E e^{A_clᵀ r} dr ⪰ 0 (E = B R⁻¹ Bᵀ), stable as τ → 0."""
        G = self.U_inv @ B
        E_tilde = G @ R_inv @ _t(G)
        kernel = np.expm1(self.s * tau_s[..., None, None]) / self.s
        return (self.U @ (E_tilde * kernel) @ _t(self.U)).real

    def lyapunov_solution(self, E: FloatArray) -> FloatArray:
        """D with A_cl D + D A_clᵀ = E, elementwise in the eigenbasis: D̃_ij = Ẽ_ij/(λ_i + λ_j)."""
        E_tilde = self.U_inv @ E @ _t(self.U_inv)
        return (self.U @ (E_tilde / self.s) @ _t(self.U)).real

    def solve_closed_loop(self, b: FloatArray) -> FloatArray:
        """A_cl⁻¹ b for b of shape (..., n, k)."""
        return (self.U @ ((self.U_inv @ b) / self.lam[..., :, None])).real

    def solve_closed_loop_t(self, b: FloatArray) -> FloatArray:
        """A_cl⁻ᵀ b for b of shape (..., n, k)."""
        return (_t(self.U_inv) @ ((_t(self.U) @ b) / self.lam[..., :, None])).real


class FiniteHorizonProblem:
    """The constant part of the problem (B, C, Q, R, F_T) prepared once; `solve` per step.

    B: (..., n, m) in state units per input unit; C: (p, n); Q, F_T: (p, p); R: (m, m).
    terminal_state_weight: (n, n) ⪰ 0 added to S_f = Cᵀ F_T C, with its target state given to
    `solve` (g_f = Cᵀ F_T z + S_x x_f); it weights what C does not see at t_f, e.g. the pressure.
    """

    def __init__(
        self,
        B: ArrayLike,
        C: ArrayLike,
        Q: ArrayLike,
        R: ArrayLike,
        F_T: ArrayLike,
        terminal_state_weight: ArrayLike | None = None,
    ) -> None:
        B = np.asarray(B, dtype=float)
        C = np.asarray(C, dtype=float)
        self.B: FloatArray = B
        self.R_inv: FloatArray = np.linalg.inv(np.asarray(R, dtype=float))
        self.R_inv_Bt: FloatArray = self.R_inv @ _t(B)
        self.E: FloatArray = B @ self.R_inv_Bt
        self.CtQ: FloatArray = C.T @ np.asarray(Q, dtype=float)
        self.V: FloatArray = self.CtQ @ C
        self.CtF: FloatArray = C.T @ np.asarray(F_T, dtype=float)
        self.n: int = C.shape[1]
        self.S_x: FloatArray = (
            np.zeros((self.n, self.n))
            if terminal_state_weight is None
            else np.asarray(terminal_state_weight, dtype=float)
        )
        self.S_f: FloatArray = self.CtF @ C + self.S_x

    def solve(
        self,
        A: FloatArray,
        z: FloatArray,
        w: FloatArray,
        tau_s: FloatArray,
        x_terminal: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, StableBasis]:
        """P(τ), g(τ) (shapes (..., n, n) and (..., n)) and the basis they came from.

        A: (..., n, n); z: (..., p); w: (..., n); tau_s: (...), all of one batch shape;
        x_terminal: (..., n), the target state of the terminal state weight (0 if omitted).
        """
        basis = StableBasis(A, self.E, self.V)
        n = self.n
        Phi, Y, M = self._riccati_factors(basis, tau_s)
        w_col = w[..., None]
        z_col = z[..., None]
        g_ss = basis.solve_closed_loop_t(basis.P_ss @ w_col - self.CtQ @ z_col)
        y_p = basis.solve_closed_loop(-(self.E @ g_ss) - w_col)
        g_f = self.CtF @ z_col
        if x_terminal is not None:
            g_f = g_f + self.S_x @ x_terminal[..., None]
        rhs = (g_f - g_ss) + Y @ (Phi @ y_p - y_p)
        sol = np.linalg.solve(M, np.concatenate([Y @ Phi, rhs], axis=-1))
        correction = _t(Phi) @ sol
        P = basis.P_ss + correction[..., :n]
        # Symmetric in exact arithmetic; averaging with the transpose removes the rounding.
        return 0.5 * (P + _t(P)), (g_ss + correction[..., n:])[..., 0], basis

    def _riccati_factors(
        self, basis: StableBasis, tau_s: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        Phi = basis.transition(tau_s)
        Y = self.S_f - basis.P_ss
        M = np.eye(self.n) + Y @ basis.gramian(self.B, self.R_inv, tau_s)
        return Phi, Y, M

    def riccati(self, basis: StableBasis, tau_s: FloatArray) -> FloatArray:
        """P(τ) alone from a basis, for τ broadcast against the basis's batch shape."""
        Phi, Y, M = self._riccati_factors(basis, tau_s)
        P = basis.P_ss + _t(Phi) @ np.linalg.solve(M, Y @ Phi)
        return 0.5 * (P + _t(P))


def finite_horizon_solution(
    A: ArrayLike,
    B: ArrayLike,
    C: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    F_T: ArrayLike,
    z: ArrayLike,
    w: ArrayLike,
    tau_s: ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """P(τ) and g(τ) of the finite-horizon tracking problem, in closed form.

    A: (..., n, n); B: (..., n, m); C: (p, n); Q, F_T: (p, p); R: (m, m); z: (..., p) reference
    of the tracked output; w: (..., n) known disturbance held constant; tau_s: (...) time to go,
    τ ≥ 0 (s). Leading batch dimensions broadcast. Returns P: (..., n, n) symmetric and g: (..., n).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    z = np.asarray(z, dtype=float)
    w = np.asarray(w, dtype=float)
    tau = np.asarray(tau_s, dtype=float)
    if np.any(tau < 0.0):
        raise ValueError("tau_s: the time to go must be >= 0")
    batch = np.broadcast_shapes(A.shape[:-2], B.shape[:-2], z.shape[:-1], w.shape[:-1], tau.shape)
    n = A.shape[-1]
    problem = FiniteHorizonProblem(B, C, Q, R, F_T)
    P, g, _ = problem.solve(
        np.broadcast_to(A, (*batch, n, n)),
        np.broadcast_to(z, (*batch, z.shape[-1])),
        np.broadcast_to(w, (*batch, n)),
        np.broadcast_to(tau, batch),
    )
    return P, g
