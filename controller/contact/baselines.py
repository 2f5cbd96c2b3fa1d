"""The three baselines the three-phase model is ranked against (model.md §3, step 5).

On the same loading data: linear a δ + b; power law a δ^b (nonlinear least squares in force,
started from the log-space fit, because a log-space fit weights the small forces far too much);
and the continuous piecewise-linear model with breakpoints of its own: a fair baseline gets its
best two breakpoints, not the three-phase model's. Coefficient layouts: linear (a, b), power law
(a, b), piecewise linear (c0, c1, c2, c3, b1, b2) with

    F = c0 + c1 δ + c2 (δ − b1)₊ + c3 (δ − b2)₊,   b1 < b2 inside the data,

(b1, b2) = argmin SSE(b1, b2), where for fixed breakpoints the c are linear least squares
(variable projection). SSE(b1, b2) = fᵀf − cᵀ Hᵀf with c from the 4×4 normal equations
HᵀH c = Hᵀf, whose entries for a hinge (δ − b)₊ are sums over the samples above b: suffix sums
of 1, δ, δ², f, δf on the sorted samples make each pair O(1). Every pair of GRID quantiles is
tried, then the best is refined by Nelder–Mead on the same SSE. (A stored fit of four
coefficients used the three-phase breakpoints; it is still drawn that way.)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares, minimize

from controller.contact.model import FloatArray

BASELINES = ("linear", "power_law", "piecewise_linear")
_EXP_CAP = 700.0
#: Breakpoint candidates of the piecewise-linear search: this many quantiles of δ.
GRID = 48


class _HingeSums:
    """Suffix sums of the sorted samples (δ scaled by `scale` to order one), for the normal
    equations of the hinge basis [1, u, (u − a)₊, (u − b)₊] at any breakpoints a < b."""

    def __init__(self, u: FloatArray, f: FloatArray) -> None:
        order = np.argsort(u)
        self.u, f = u[order], f[order]
        rows = np.stack([np.ones_like(self.u), self.u, self.u**2, f, self.u * f])
        self.suffix = np.concatenate(
            [np.cumsum(rows[:, ::-1], axis=1)[:, ::-1], np.zeros((5, 1))], axis=1
        )
        self.ff = float(f @ f)

    def _above(self, b: FloatArray) -> FloatArray:
        """(5, P) sums of 1, u, u², f, uf over the samples with u > b."""
        return self.suffix[:, np.searchsorted(self.u, b, side="right")]

    def normal(self, a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(P, 4, 4) HᵀH and (P, 4) Hᵀf at breakpoint pairs a < b."""
        n, su, suu, sf, suf = self.suffix[:, 0]
        na, ua, uua, fa, ufa = self._above(a)
        nb, ub, uub, fb, ufb = self._above(b)
        p = a.size
        m = np.empty((p, 4, 4))
        m[:, 0, 0], m[:, 0, 1], m[:, 1, 1] = n, su, suu
        m[:, 0, 2] = ua - a * na
        m[:, 0, 3] = ub - b * nb
        m[:, 1, 2] = uua - a * ua
        m[:, 1, 3] = uub - b * ub
        m[:, 2, 2] = uua - 2 * a * ua + a * a * na
        m[:, 3, 3] = uub - 2 * b * ub + b * b * nb
        m[:, 2, 3] = uub - (a + b) * ub + a * b * nb  # above b both hinges are positive
        for i, j in ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)):
            m[:, j, i] = m[:, i, j]
        rhs = np.stack([np.full(p, sf), np.full(p, suf), ufa - a * fa, ufb - b * fb], axis=1)
        return m, rhs

    def sse(self, a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(P,) SSE and (P, 4) coefficients at each pair; inf where the system is singular."""
        m, rhs = self.normal(a, b)
        ok = np.abs(np.linalg.det(m)) > 1e-12 * np.abs(m).max(axis=(1, 2)) ** 4
        c = np.full_like(rhs, np.nan)
        if ok.any():
            c[ok] = np.linalg.solve(m[ok], rhs[ok][..., None])[..., 0]
        sse = np.where(ok, self.ff - np.einsum("pi,pi->p", c, rhs), np.inf)
        return sse, c


def fit_piecewise_linear(d: FloatArray, f: FloatArray) -> tuple[float, ...]:
    """(c0, c1, c2, c3, b1, b2) of the continuous two-breakpoint piecewise-linear least squares
    (module docstring): a grid of breakpoint pairs, then Nelder–Mead from the best."""
    scale = float(np.max(np.abs(d))) or 1.0
    u = d / scale
    sums = _HingeSums(u, f)
    q = np.unique(np.quantile(u, np.linspace(0.02, 0.98, GRID)))
    i, j = np.triu_indices(q.size, k=1)
    sse, _ = sums.sse(q[i], q[j])
    best = int(np.argmin(sse))
    lo, hi = float(u.min()), float(u.max())

    def objective(x: FloatArray) -> float:
        a, b = float(x[0]), float(x[1])
        if not lo < a < b < hi:
            return math.inf
        return float(sums.sse(np.array([a]), np.array([b]))[0][0])

    start = np.array([q[i[best]], q[j[best]]])
    refined = minimize(
        objective, start, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 0.0}
    )
    x = refined.x if refined.fun <= sse[best] else start
    _, c = sums.sse(np.array([x[0]]), np.array([x[1]]))
    c0, c1, c2, c3 = c[0]
    return (
        float(c0),
        float(c1 / scale),
        float(c2 / scale),
        float(c3 / scale),
        float(x[0] * scale),
        float(x[1] * scale),
    )


def power_ols(d: FloatArray, f: FloatArray) -> tuple[float, float]:
    """(ln k, n) of the ordinary least squares `ln F = ln k + n ln δ`; NaN if δ is constant."""
    x = np.log(d)
    if np.ptp(x) == 0.0:
        return math.nan, math.nan
    n, ln_k = np.polyfit(x, np.log(f), 1)
    return float(ln_k), float(n)


def fit_baselines(d: FloatArray, f: FloatArray) -> dict[str, tuple[float, ...]]:
    """Least-squares coefficients of the three baselines (layouts in the module docstring)."""
    lin = np.linalg.lstsq(np.column_stack([d, np.ones_like(d)]), f, rcond=None)[0]
    ln_d = np.log(d)

    def model(q: FloatArray) -> FloatArray:
        return np.exp(np.minimum(q[0] + q[1] * ln_d, _EXP_CAP))

    power = least_squares(
        lambda q: model(q) - f,
        x0=power_ols(d, f),
        jac=lambda q: np.column_stack([model(q), model(q) * ln_d]),
        method="lm",  # MINPACK: far faster than TRF for two parameters and 10k residuals
    ).x
    return {
        "linear": (float(lin[0]), float(lin[1])),
        "power_law": (math.exp(float(power[0])), float(power[1])),
        "piecewise_linear": fit_piecewise_linear(d, f),
    }


def baseline_force(
    name: str, c: tuple[float, ...], bounds: tuple[float, float], d: FloatArray
) -> FloatArray:
    """Force (N) of one baseline at δ (m), 0 for δ <= 0; `bounds` (the three-phase breakpoints)
    only for a piecewise-linear fit stored with four coefficients."""
    dp = np.maximum(d, 0.0)
    if name == "linear":
        f = c[0] * dp + c[1]
    elif name == "power_law":
        f = c[0] * dp ** c[1]
    else:
        b1, b2 = (c[4], c[5]) if len(c) == 6 else bounds  # four: a fit stored before (docstring)
        hinges = c[2] * np.maximum(dp - b1, 0.0) + c[3] * np.maximum(dp - b2, 0.0)
        f = c[0] + c[1] * dp + hinges
    return np.where(d > 0.0, f, 0.0)


def r_squared(f: FloatArray, model: FloatArray) -> float:
    """Coefficient of determination 1 − SSE/SST (NaN if F is constant)."""
    sst = float(np.sum((f - f.mean()) ** 2))
    return 1.0 - float(np.sum((f - model) ** 2)) / sst if sst > 0.0 else math.nan
