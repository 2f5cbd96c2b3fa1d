"""Identification of the three-phase contact model from a compression record (model.md section 3).

On the pooled samples with δ > 0 and F > 0, sorted by δ:

1. bin, then Savitzky–Golay local stiffness `k = dF/dδ` and its log-slope `κ = d ln k / d ln δ`
   (Hertz 0.5, GW ≈ δ/σ_s, power law n − 1); first guesses of δ1, δ2 where κ falls through 0.25
   and then rises through 1.2. Grid search on the raw samples, minimising the piecewise SSE with at
   least 8 samples a phase, as coordinate scans: δ2 over [g2/2, 2 g2] (δ1 at its guess), δ1 over
   [g1/2, 2 g1], δ2 again, then both on fine grids; a δ2 optimum on its window's edge widens the
   scan to the whole range. Without a 0.25 crossing (GW's κ = δ/σ_s > 0.25 when σ_s < 4 δ1) the
   δ1 guess is the dip of κ below Hertz's 0.5;
2. phase I: `k_H = Σ F δ^1.5 / Σ δ³`, least squares through the origin;
3. phase II: nonlinear least squares on (C_GW, σ_s), solved as (s, λ) = (C_GW/σ_s, 1/σ_s) in
   `F − F_I(δ1) = s expm1(λ (δ − δ1)) / λ`, which stays well-posed as the phase turns linear;
4. phase III: `ln F = ln k_P + n ln δ` by ordinary least squares;
5. sigmoid widths w1, w2 by a small grid search on the smooth model's SSE, and R² of the smooth
   model beside three baselines on the same samples: linear `aδ + b`, power law `aδ^b` (nonlinear
   least squares in force, started from the log-space OLS, so it is the best power law by R²) and
   continuous piecewise-linear with its own least-squares breakpoints (contact.baselines).

Known limit: δ1 is weakly identifiable when the Hertz and GW slopes nearly match at δ1, as in both
presets (Cramér–Rao spread ≈ 10 % and 25 % for 3000 samples at 3 % noise); the force curve is not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares, minimize_scalar
from scipy.signal import savgol_filter

from controller.contact.baselines import (
    BASELINES,
    baseline_force,
    fit_baselines,
    power_ols,
    r_squared,
)
from controller.contact.model import FloatArray, ThreePhaseParams, force_smooth

MIN_POINTS_PER_PHASE = 8
KAPPA_END_OF_HERTZ = 0.25  # κ falls from 0.5 (Hertz) to δ1/σ_s (GW) at δ1
KAPPA_START_OF_POWER = 1.2  # κ rises from δ2/σ_s (GW) to n − 1 (power law) at δ2
_EXP_CAP = 700.0


class ContactFitError(ValueError):
    """The record cannot be fitted (too few samples, bad values, no three-phase structure)."""


@dataclass(frozen=True)
class ThreePhaseFit:
    """Result of `fit_three_phase`, SI units.

    r2: R² of "three_phase" (the smooth model, as `predict`) and of each baseline on the n_points
    samples used. baseline_coefficients: "linear" (a, b) for `aδ + b`; "power_law" (a, b) for
    `aδ^b`; "piecewise_linear" (c0, c1, c2, c3, b1, b2) for
    `c0 + c1 δ + c2 (δ − b1)₊ + c3 (δ − b2)₊` (its own breakpoints b1 < b2, not the three-phase
    ones).
    kappa_guesses_m: the κ-crossing first guesses of (δ1, δ2), NaN where κ never crossed.
    """

    params: ThreePhaseParams
    phase_boundaries_m: tuple[float, float]
    r2: dict[str, float]
    n_points: int
    baseline_coefficients: dict[str, tuple[float, ...]]
    kappa_guesses_m: tuple[float, float] = (math.nan, math.nan)

    def predict(self, delta_m: npt.ArrayLike) -> FloatArray:
        """Smooth three-phase force (N) at compression δ (m), 0 for δ <= 0."""
        return force_smooth(self.params, delta_m)

    def predict_baseline(self, name: str, delta_m: npt.ArrayLike) -> FloatArray:
        """Force (N) of baseline "linear", "power_law" or "piecewise_linear"; 0 for δ <= 0."""
        if name not in BASELINES:
            raise ValueError(f"name: unknown baseline {name!r}, expected one of {BASELINES}")
        d = np.asarray(delta_m, dtype=np.float64)
        return baseline_force(name, self.baseline_coefficients[name], self.phase_boundaries_m, d)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (numbers, lists and strings only); inverse `from_dict`."""
        return {
            "params": self.params.to_dict(),
            "phase_boundaries_m": list(self.phase_boundaries_m),
            "r2": dict(self.r2),
            "n_points": self.n_points,
            "baseline_coefficients": {k: list(v) for k, v in self.baseline_coefficients.items()},
            "kappa_guesses_m": list(self.kappa_guesses_m),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ThreePhaseFit:
        """Rebuild a fit stored with `to_dict`."""
        b1, b2 = (float(v) for v in data["phase_boundaries_m"])
        g1, g2 = (float(v) for v in data["kappa_guesses_m"])
        coefficients = data["baseline_coefficients"]
        return cls(
            params=ThreePhaseParams.from_dict(data["params"]),
            phase_boundaries_m=(b1, b2),
            r2={str(k): float(v) for k, v in data["r2"].items()},
            n_points=int(data["n_points"]),
            baseline_coefficients={str(k): tuple(map(float, v)) for k, v in coefficients.items()},
            kappa_guesses_m=(g1, g2),
        )


def fit_three_phase(
    delta_m: npt.ArrayLike, force_n: npt.ArrayLike, *, loading_only: bool = False
) -> ThreePhaseFit:
    """Fit the three-phase model to compression δ (m) and force F (N) samples of equal shape.

    Any shape is accepted and pooled (e.g. (N, 5) for five channels). Samples with δ <= 0 or F <= 0
    are dropped (no contact, or a sensor clamped at zero). With `loading_only`, axis 0 is time and
    only samples whose δ rose since the previous sample of the same channel are kept; otherwise all
    samples are used, which on a hysteretic record fits between the two branches.
    Raises ContactFitError (a ValueError) for mismatched shapes, NaN/inf, too few samples, or a
    record without three increasing phases.
    """
    d, f = contact_samples(delta_m, force_n, loading_only)
    g1, g2 = _kappa_guesses(*_bins(d, f))
    rec = _Record(d, f)
    delta1_m, delta2_m, start = _search_breakpoints(rec, g1, g2)
    params = _fit_widths(rec, _fit_phases(rec, delta1_m, delta2_m, start))
    bounds = (delta1_m, delta2_m)
    coefficients = fit_baselines(d, f)
    r2 = {"three_phase": r_squared(f, force_smooth(params, d))}
    for name in BASELINES:
        r2[name] = r_squared(f, baseline_force(name, coefficients[name], bounds, d))
    return ThreePhaseFit(params, bounds, r2, int(d.size), coefficients, (g1, g2))


def contact_samples(
    delta_m: npt.ArrayLike, force_n: npt.ArrayLike, loading_only: bool
) -> tuple[FloatArray, FloatArray]:
    """Validated samples in contact, flattened and sorted by δ."""
    d = np.asarray(delta_m, dtype=np.float64)
    f = np.asarray(force_n, dtype=np.float64)
    if d.shape != f.shape:
        raise ContactFitError(f"delta_m and force_n: shapes {d.shape} and {f.shape} differ")
    for name, a in (("delta_m", d), ("force_n", f)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        if bad:
            raise ContactFitError(f"{name}: {bad} NaN or infinite values; drop those samples first")
    keep = (d > 0.0) & (f > 0.0)
    if loading_only:
        if d.ndim not in (1, 2):
            raise ContactFitError(f"loading_only: expected (N,) or (N, channels), found {d.shape}")
        rising = np.zeros(d.shape, dtype=bool)
        rising[1:] = d[1:] > d[:-1]
        keep &= rising
    d, f = d[keep], f[keep]
    if d.size < 3 * MIN_POINTS_PER_PHASE:
        raise ContactFitError(
            f"need at least {3 * MIN_POINTS_PER_PHASE} samples with δ > 0 and F > 0, got {d.size}"
        )
    order = np.argsort(d, kind="stable")
    return d[order], f[order]


def _bins(d: FloatArray, f: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean δ and mean F in equal-width δ bins (empty bins dropped)."""
    n_bins = int(np.clip(d.size // 10, 30, 200))
    idx = np.minimum((d / d[-1] * n_bins).astype(np.int64), n_bins - 1)
    count = np.bincount(idx, minlength=n_bins).astype(np.float64)
    ok = count > 0
    sum_d = np.bincount(idx, weights=d, minlength=n_bins)[ok]
    return sum_d / count[ok], np.bincount(idx, weights=f, minlength=n_bins)[ok] / count[ok]


def _kappa(bd: FloatArray, bf: FloatArray) -> tuple[FloatArray, FloatArray, int]:
    """(δ grid, κ, filter window) with κ = δ k'/k from Savitzky–Golay derivatives of the bins.

    The bins are resampled onto a uniform grid first (the filter assumes equal spacing); the window
    is ~1/8 of the range because κ involves the second derivative of noisy data.
    """
    grid = np.linspace(bd[0], bd[-1], bd.size)
    fg = np.interp(grid, bd, bf)
    window = min(max(7, (bd.size // 8) | 1), bd.size if bd.size % 2 else bd.size - 1)
    h = float(grid[1] - grid[0])
    k = savgol_filter(fg, window, 2, deriv=1, delta=h)
    dk = savgol_filter(fg, window, 2, deriv=2, delta=h)
    kappa = np.full_like(grid, np.nan)
    pos = k > 0.0
    kappa[pos] = grid[pos] * dk[pos] / k[pos]
    return grid, kappa, window


def _kappa_guesses(bd: FloatArray, bf: FloatArray) -> tuple[float, float]:
    """δ where κ first falls through 0.25, then where it first rises through 1.2 (NaN if never)."""
    if bd.size < 7:  # too few distinct compressions for a smoothed second derivative
        return math.nan, math.nan
    grid, kappa, window = _kappa(bd, bf)
    g1 = _crossing(grid, kappa, KAPPA_END_OF_HERTZ, rising=False, after=float(grid[0]))
    after = g1 if math.isfinite(g1) else float(grid[0])
    g2 = _crossing(grid, kappa, KAPPA_START_OF_POWER, rising=True, after=after)
    if not math.isfinite(g1):
        # κ = δ/σ_s of the GW phase stays above 0.25 when σ_s < 4 δ1: then take the dip of κ
        # below Hertz's 0.5, past the filter's edge effects and before the δ2 guess.
        ok = np.isfinite(kappa) & (grid > grid[window // 2]) & (grid < (g2 if g2 > 0 else np.inf))
        if ok.any() and np.min(kappa[ok]) < 0.5:
            g1 = float(grid[ok][np.argmin(kappa[ok])])
    return g1, g2


def _crossing(
    grid: FloatArray, kappa: FloatArray, level: float, *, rising: bool, after: float
) -> float:
    """First δ > after where κ crosses `level` in the given direction; undefined κ never crosses."""
    above = np.where(np.isfinite(kappa), kappa > level, not rising)
    hit = np.flatnonzero((above[1:] != above[:-1]) & (above[1:] == rising) & (grid[1:] > after))
    return float(grid[hit[0] + 1]) if hit.size else math.nan


def _phase2_profile(
    x: FloatArray, y: FloatArray, lam_lo: float, lam_hi: float
) -> tuple[float, ...]:
    """(SSE, s, λ) of `y = s expm1(λ x)/λ`, s > 0, least SSE over λ in [lam_lo, lam_hi].

    For fixed λ the model is linear in s, so s is closed-form; λ is bracketed on a log grid, then
    polished by bounded Brent. SSE is inf if no λ gives an increasing phase (s > 0).
    """

    yy = float(y @ y)

    def sse_s(log_lam: float) -> tuple[float, float]:
        # s is clamped at 0 (its constraint), where the SSE is Σ y²: finite, so Brent stays sane
        lam = math.exp(log_lam)
        g = np.expm1(np.minimum(lam * x, _EXP_CAP)) / lam
        syg, sgg = float(g @ y), float(g @ g)
        return (yy - syg * syg / sgg, syg / sgg) if syg > 0.0 and sgg > 0.0 else (yy, 0.0)

    grid = np.linspace(math.log(lam_lo), math.log(lam_hi), 16)
    lam = np.exp(grid)[:, None]
    g = np.expm1(np.minimum(lam * x, _EXP_CAP)) / lam  # all 16 λ at once
    syg, sgg = g @ y, np.einsum("ij,ij->i", g, g)
    positive = (syg > 0.0) & (sgg > 0.0)
    if not positive.any():
        return math.inf, 0.0, lam_lo
    values = np.where(positive, yy - syg**2 / np.maximum(sgg, 1e-300), yy)
    k = int(np.argmin(values))
    lo, hi = float(grid[max(k - 1, 0)]), float(grid[min(k + 1, grid.size - 1)])
    res = minimize_scalar(lambda v: sse_s(v)[0], bounds=(lo, hi), options={"xatol": 1e-3})
    log_lam = float(res.x) if res.fun < values[k] else float(grid[k])
    sse, s = sse_s(log_lam)
    return (sse if s > 0.0 else math.inf), s, math.exp(log_lam)


class _Record:
    """Sorted samples with running sums, so a candidate split costs O(samples above δ1)."""

    def __init__(self, d: FloatArray, f: FloatArray) -> None:
        self.d, self.f = d, f
        self.sum_fd15 = np.concatenate([[0.0], np.cumsum(f * d**1.5)])
        self.sum_d3 = np.concatenate([[0.0], np.cumsum(d**3)])
        self.sum_ff = np.concatenate([[0.0], np.cumsum(f * f)])
        # λ = 1/σ_s from nearly linear (σ_s = 1000 δ_max) to very curved (σ_s = δ_max / 200)
        self.lam_lo, self.lam_hi = 1e-3 / float(d[-1]), 200.0 / float(d[-1])

    def split(self, delta1_m: float, delta2_m: float) -> tuple[int, int]:
        """Sample indices i, j: phase I is [:i], phase II [i:j], phase III [j:]."""
        i, j = np.searchsorted(self.d, [delta1_m, delta2_m], side="right")
        return int(i), int(j)

    def k_h(self, i: int) -> float:
        return float(self.sum_fd15[i] / self.sum_d3[i])

    def split_sse(self, delta1_m: float, delta2_m: float) -> tuple[float, float, float]:
        """(SSE, s, λ) of the piecewise model split at δ1, δ2; SSE inf if not admissible."""
        d, f = self.d, self.f
        i, j = self.split(delta1_m, delta2_m)
        if min(i, j - i, d.size - j) < MIN_POINTS_PER_PHASE:
            return math.inf, 0.0, 0.0
        k_h = self.k_h(i)
        sse1 = float(self.sum_ff[i] - k_h * self.sum_fd15[i])
        y = f[i:j] - k_h * delta1_m**1.5
        sse2, s, lam = _phase2_profile(d[i:j] - delta1_m, y, self.lam_lo, self.lam_hi)
        ln_k_p, n = power_ols(d[j:], f[j:])
        if not n > 1.0:  # also rejects NaN
            return math.inf, 0.0, 0.0
        sse3 = float(np.sum((f[j:] - np.exp(ln_k_p + n * np.log(d[j:]))) ** 2))
        return sse1 + sse2 + sse3, s, lam


def _search_breakpoints(
    rec: _Record, g1: float, g2: float
) -> tuple[float, float, tuple[float, float]]:
    """Step 1's grid search as coordinate scans: (δ1, δ2) and the phase-II (s, λ) found there."""
    d = rec.d
    lo, hi = float(d[MIN_POINTS_PER_PHASE - 1]), float(d[-MIN_POINTS_PER_PHASE])
    w2 = _window(g2, lo, hi)
    start1 = g1 if math.isfinite(g1) else float(np.quantile(d, 0.25))
    delta2_m, _ = _scan_delta2(rec, w2, start1, (lo, hi))
    w1 = _window(g1, lo, delta2_m)
    delta1_m, sse = _best(rec, np.linspace(*w1, 41), delta2_m, vary_first=True)
    if not math.isfinite(sse):  # the δ1 window lies where no admissible split is
        w1 = (lo, delta2_m)
        delta1_m, sse = _best(rec, np.linspace(*w1, 41), delta2_m, vary_first=True)
    delta2_m, step2 = _scan_delta2(rec, w2, _admissible(delta1_m, sse), (lo, hi))
    step1 = (w1[1] - w1[0]) / 40.0
    delta1_m, sse = _best(rec, delta1_m + np.linspace(-step1, step1, 11), delta2_m, vary_first=True)
    fine2 = delta2_m + np.linspace(-step2, step2, 21)
    delta2_m, sse = _best(rec, fine2, _admissible(delta1_m, sse), vary_first=False)
    # The SSE only sees which samples fall in which phase: report the middle of each gap.
    i, j = rec.split(delta1_m, _admissible(delta2_m, sse))
    delta1_m, delta2_m = 0.5 * float(d[i - 1] + d[i]), 0.5 * float(d[j - 1] + d[j])
    _, s, lam = rec.split_sse(delta1_m, delta2_m)
    return delta1_m, delta2_m, (s, lam)


def _scan_delta2(
    rec: _Record, w2: tuple[float, float], delta1_m: float, full: tuple[float, float]
) -> tuple[float, float]:
    """(δ2, grid step) on 41 points over w2, or 81 over the full range when the optimum is on the
    edge of w2 or nothing there is admissible: the guess was off (the GW phase's own κ = δ/σ_s
    passes 1.2 inside phase II when δ2 > 1.2 σ_s). The SSE is sharp in δ2, so this is safe."""
    grid = np.linspace(*w2, 41)
    delta2_m, sse = _best(rec, grid, delta1_m, vary_first=False)
    if w2 != full and (not math.isfinite(sse) or delta2_m in (grid[0], grid[-1])):
        grid = np.linspace(*full, 81)
        delta2_m, sse = _best(rec, grid, delta1_m, vary_first=False)
    return _admissible(delta2_m, sse), float(grid[1] - grid[0])


def _window(guess: float, lo: float, hi: float) -> tuple[float, float]:
    """[guess/2, 2 guess] clipped to [lo, hi]; all of [lo, hi] without a usable guess."""
    a, b = (max(lo, 0.5 * guess), min(hi, 2.0 * guess)) if math.isfinite(guess) else (lo, hi)
    return (a, b) if a < b else (lo, hi)


def _best(
    rec: _Record, candidates: FloatArray, other_m: float, *, vary_first: bool
) -> tuple[float, float]:
    """(candidate, SSE) with least split SSE, the other boundary held at other_m."""
    pairs = [(float(c), other_m) if vary_first else (other_m, float(c)) for c in candidates]
    sse = [rec.split_sse(*pair)[0] for pair in pairs]
    k = int(np.argmin(sse))
    return float(candidates[k]), sse[k]


def _admissible(boundary_m: float, sse: float) -> float:
    """boundary_m, or ContactFitError if no admissible split was found (SSE inf)."""
    if not math.isfinite(sse):
        raise ContactFitError(
            "no split into three increasing phases with >= 8 samples each: is this a compression "
            "record of a three-phase object (stiffening, not buckling like the balloon)?"
        )
    return boundary_m


def _fit_phases(
    rec: _Record, delta1_m: float, delta2_m: float, start: tuple[float, float]
) -> ThreePhaseParams:
    """Steps 2-4 on the raw samples; sigmoid widths left at 0."""
    d, f = rec.d, rec.f
    i, j = rec.split(delta1_m, delta2_m)
    k_h = rec.k_h(i)
    x, y = d[i:j] - delta1_m, f[i:j] - k_h * delta1_m**1.5
    sol = least_squares(
        lambda q: q[0] * np.expm1(np.minimum(q[1] * x, _EXP_CAP)) / q[1] - y,
        x0=[start[0], float(np.clip(start[1], rec.lam_lo, rec.lam_hi))],
        bounds=([1e-12, rec.lam_lo], [np.inf, rec.lam_hi]),
        x_scale="jac",
    )
    s, lam = (float(v) for v in sol.x)
    ln_k_p, n = power_ols(d[j:], f[j:])
    return ThreePhaseParams(
        k_h, delta1_m, s / lam, 1.0 / lam, delta2_m, math.exp(ln_k_p), n, 0.0, 0.0
    )


def _fit_widths(rec: _Record, p: ThreePhaseParams) -> ThreePhaseParams:
    """w1, w2 on a grid of fractions of the neighbouring phase widths, least smooth-model SSE.

    At most 0.2 of the narrower neighbour keeps the phases distinct and δ_j/w_j >= 5, so the
    blend weight's contact tail (δ/δ_j)^(δ_j/w_j) rises much slower than Hertz; w2 <= 0.2 σ_s
    lets (1 − S2) outrun the phase-II exponential above δ2 (module contact).
    """
    scale1 = min(p.delta1_m, p.delta2_m - p.delta1_m)
    scale2 = min(p.delta2_m - p.delta1_m, float(rec.d[-1]) - p.delta2_m, p.sigma_s_m)
    candidates = [
        replace(p, w1_m=a * scale1, w2_m=b * scale2)
        for a in (0.01, 0.03, 0.1, 0.2)
        for b in (0.01, 0.03, 0.1, 0.2)
    ]
    sse = [float(np.sum((rec.f - force_smooth(q, rec.d)) ** 2)) for q in candidates]
    return candidates[int(np.argmin(sse))]
