"""Three-phase contact model of a bellow pressing on soft contents (model.md section 3).

Compression `δ = x − x_c` (m), force `F` (N), `F = 0` for `δ ≤ 0`:

    Phase I   Hertz            F_I(δ)   = k_H δ^1.5
    Phase II  simplified GW    F_II(δ)  = F_I(δ1) + C_GW (exp((δ − δ1)/σ_s) − 1)
    Phase III power law        F_III(δ) = k_P δ^n
    blend                      F = (1 − S1) F_I + S1 (1 − S2) F_II + S1 S2 F_III

Deviation from model.md, on purpose: the blend weight `S_j` is model.md's logistic
`1 / (1 + exp(−(δ − δ_j)/w_j))` for `δ ≥ δ_j`, but below `δ_j` its argument is
`(δ_j/w_j) ln(δ/δ_j)` instead of `(δ − δ_j)/w_j`. The two agree in value and slope at `δ_j`, so
the weight stays C1, but the new tail vanishes at contact, `S_j ≈ (δ/δ_j)^(δ_j/w_j)`. With the
literal logistic, `S1(0) = exp(−δ1/w1)` leaks the phase-II function into first contact, where it is
negative (`F_II(0) = −7.2 mN` for the irregular gelatin): the literal blend then starts at
`F(0+) ≈ −2.5 µN`, stays negative for the first ~2 µm and decreases over the first ~1e-10 m, so it
is neither continuous at `δ = 0` nor non-decreasing. Above `δ_j` nothing changes; below, the force
moves by at most 0.16 % of F plus 5 µN for the presets (the 5 µN is the literal blend's negative
leak near contact).

Evaluation is clipped to `δ ≤ DELTA_CAP_M` and phase-II exponents to `_EXP_CAP`, so huge inputs give
finite forces without overflow warnings; the cap is 30x the longest bellow travel.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from numbers import Real
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.special import expit

FloatArray = npt.NDArray[np.float64]

DELTA_CAP_M = 1.0  # the model is held constant beyond 1 m of compression (travel is <= 31.2 mm)
_EXP_CAP = 700.0  # exp(700) ~ 1e304: finite, and always multiplied by a vanishing weight there

_FIELDS = ("k_h", "delta1_m", "c_gw_n", "sigma_s_m", "delta2_m", "k_p", "n", "w1_m", "w2_m")


@dataclass(frozen=True)
class ThreePhaseParams:
    """Parameters θ of the three-phase model, SI units.

    k_h: Hertz coefficient (N/m^1.5); delta1_m, delta2_m: phase boundaries (m), 0 < δ1 < δ2;
    c_gw_n: GW amplitude C_GW (N); sigma_s_m: asperity height scale σ_s (m); k_p: power-law
    coefficient (N/m^n); n: power-law exponent (> 1); w1_m, w2_m: sigmoid widths (m, >= 0;
    0, or below 1e-12 δ_j, gives the piecewise step; w1 = 0 with w2 > 0 leaves a small jump
    S2(δ1) (F_III − F_II)(δ1) at δ1). w2_m < sigma_s_m: otherwise the phase-II exponential
    outgrows its fading weight (1 − S2) above δ2 and the blend never becomes phase III.
    """

    k_h: float
    delta1_m: float
    c_gw_n: float
    sigma_s_m: float
    delta2_m: float
    k_p: float
    n: float
    w1_m: float
    w2_m: float

    def __post_init__(self) -> None:
        for name in _FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, Real):
                raise TypeError(f"{name}: expected a real number, got {type(value).__name__}")
            if not math.isfinite(value):
                raise ValueError(f"{name}: must be finite, got {value}")
            object.__setattr__(self, name, float(value))  # plain floats for JSON and hashing
        _require(self.k_h > 0.0, "k_h", "must be > 0", self.k_h)
        _require(self.delta1_m > 0.0, "delta1_m", "must be > 0", self.delta1_m)
        _require(self.delta2_m > self.delta1_m, "delta2_m", "must be > delta1_m", self.delta2_m)
        _require(self.c_gw_n > 0.0, "c_gw_n", "must be > 0", self.c_gw_n)
        _require(self.sigma_s_m > 0.0, "sigma_s_m", "must be > 0", self.sigma_s_m)
        _require(self.k_p > 0.0, "k_p", "must be > 0", self.k_p)
        _require(self.n > 1.0, "n", "must be > 1", self.n)
        _require(self.w1_m >= 0.0, "w1_m", "must be >= 0", self.w1_m)
        _require(self.w2_m >= 0.0, "w2_m", "must be >= 0", self.w2_m)
        _require(self.w2_m < self.sigma_s_m, "w2_m", "must be < sigma_s_m", self.w2_m)

    @classmethod
    def with_continuous_k_p(
        cls,
        *,
        k_h: float,
        delta1_m: float,
        c_gw_n: float,
        sigma_s_m: float,
        delta2_m: float,
        n: float,
        w1_m: float,
        w2_m: float,
    ) -> ThreePhaseParams:
        """Parameters with `k_P = F_II(δ2) / δ2^n`, so the piecewise model is continuous at δ2."""
        trial = cls(k_h, delta1_m, c_gw_n, sigma_s_m, delta2_m, 1.0, n, w1_m, w2_m)  # validates
        f2 = float(gw_force(trial, np.float64(trial.delta2_m)))
        return dataclasses.replace(trial, k_p=f2 / trial.delta2_m**trial.n)

    def to_dict(self) -> dict[str, float]:
        """Field name -> value, JSON-ready."""
        return {name: getattr(self, name) for name in _FIELDS}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ThreePhaseParams:
        """Inverse of `to_dict`; the keys must be exactly the nine field names."""
        missing = sorted(set(_FIELDS) - set(data))
        extra = sorted(set(data) - set(_FIELDS))
        if missing or extra:
            raise ValueError(f"ThreePhaseParams.from_dict: missing keys {missing}, unknown {extra}")
        return cls(**{name: data[name] for name in _FIELDS})


def _require(ok: bool, field: str, rule: str, value: float) -> None:
    if not ok:
        raise ValueError(f"{field}: {rule}, got {value!r}")


def _as_delta(delta_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
    """(raw δ, δ clipped to [0, cap] for evaluation, contact mask δ > 0)."""
    raw = np.asarray(delta_m, dtype=np.float64)
    return raw, np.clip(raw, 0.0, DELTA_CAP_M), raw > 0.0


def hertz_force(p: ThreePhaseParams, delta_m: npt.ArrayLike) -> FloatArray:
    """Phase I, `F_I = k_H δ^1.5` (N); 0 for δ <= 0."""
    _, d, contact = _as_delta(delta_m)
    return np.where(contact, p.k_h * d**1.5, 0.0)


def gw_force(p: ThreePhaseParams, delta_m: npt.ArrayLike) -> FloatArray:
    """Phase II, `F_II = F_I(δ1) + C_GW (exp((δ − δ1)/σ_s) − 1)` (N), its analytic form at any δ."""
    d = np.minimum(np.asarray(delta_m, dtype=np.float64), DELTA_CAP_M)
    f1 = p.k_h * p.delta1_m**1.5
    return f1 + p.c_gw_n * np.expm1(np.minimum((d - p.delta1_m) / p.sigma_s_m, _EXP_CAP))


def power_force(p: ThreePhaseParams, delta_m: npt.ArrayLike) -> FloatArray:
    """Phase III, `F_III = k_P δ^n` (N); 0 for δ <= 0."""
    _, d, contact = _as_delta(delta_m)
    return np.where(contact, p.k_p * d**p.n, 0.0)


def _phase_slopes(p: ThreePhaseParams, d: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """dF_I/dδ, dF_II/dδ, dF_III/dδ (N/m) at clipped δ >= 0."""
    k1 = 1.5 * p.k_h * np.sqrt(d)
    k2 = (p.c_gw_n / p.sigma_s_m) * np.exp(np.minimum((d - p.delta1_m) / p.sigma_s_m, _EXP_CAP))
    k3 = p.n * p.k_p * d ** (p.n - 1.0)
    return k1, k2, k3


def _weight(d: FloatArray, delta_j: float, w_j: float) -> tuple[FloatArray, FloatArray]:
    """Blend weight S_j and dS_j/dδ (1/m) at clipped δ > 0; see the module docstring.

    `S_j = expit(u)` with `u = (δ − δ_j)/w_j` for δ >= δ_j and `u = (δ_j/w_j) ln(δ/δ_j)` below;
    `w_j = 0` is the step of the piecewise model (S = 1/2 exactly at δ_j); so is any
    `w_j <= 1e-12 δ_j`, whose δ_j/w_j would overflow. Values at δ = 0 are placeholders, masked by
    the callers.
    """
    if w_j <= 1e-12 * delta_j:
        step = np.where(d > delta_j, 1.0, np.where(d < delta_j, 0.0, 0.5))
        return step, np.zeros_like(d)
    d = np.where(d > 0.0, d, delta_j)  # ln(0) would warn; δ = 0 is masked anyway
    above = d >= delta_j
    u = np.where(above, (d - delta_j) / w_j, (delta_j / w_j) * np.log(d / delta_j))
    log_du = np.where(above, -math.log(w_j), math.log(delta_j / w_j) - np.log(d))
    # S' = S (1 − S) u' in log space: near contact u' ~ 1/δ overflows while S underflows.
    log_ds = -np.logaddexp(0.0, -u) - np.logaddexp(0.0, u) + log_du
    return expit(u), np.exp(np.minimum(log_ds, _EXP_CAP))


def blend_weights(p: ThreePhaseParams, delta_m: npt.ArrayLike) -> tuple[FloatArray, ...]:
    """Weights of phases I, II, III in the smooth model: `(1 − S1, S1 (1 − S2), S1 S2)`.

    Each lies in [0, 1] and they sum to one; for δ <= 0 they are (1, 0, 0).
    """
    _, d, contact = _as_delta(delta_m)
    s1 = np.where(contact, _weight(d, p.delta1_m, p.w1_m)[0], 0.0)
    s2 = np.where(contact, _weight(d, p.delta2_m, p.w2_m)[0], 0.0)
    return 1.0 - s1, s1 * (1.0 - s2), s1 * s2


def force_piecewise(p: ThreePhaseParams, delta_m: npt.ArrayLike) -> FloatArray:
    """Piecewise model (N): F_I on (0, δ1], F_II on (δ1, δ2], F_III above δ2, 0 for δ <= 0."""
    _, d, contact = _as_delta(delta_m)
    f = np.where(
        d <= p.delta1_m,
        hertz_force(p, d),
        np.where(d <= p.delta2_m, gw_force(p, d), power_force(p, d)),
    )
    return np.where(contact, f, 0.0)


def force_smooth(p: ThreePhaseParams, delta_m: npt.ArrayLike) -> FloatArray:
    """Smooth three-phase force (N), `F = F_I + S1 (G − F_I)`, `G = F_II + S2 (F_III − F_II)`."""
    _, d, contact = _as_delta(delta_m)
    s1, _ = _weight(d, p.delta1_m, p.w1_m)
    s2, _ = _weight(d, p.delta2_m, p.w2_m)
    f1, f2, f3 = hertz_force(p, d), gw_force(p, d), power_force(p, d)
    # Weighted sum rather than nested differences: exact 0 * finite where a weight underflows.
    f = (1.0 - s1) * f1 + s1 * ((1.0 - s2) * f2 + s2 * f3)
    return np.where(contact, f, 0.0)


def stiffness_smooth(p: ThreePhaseParams, delta_m: npt.ArrayLike) -> FloatArray:
    """Analytic dF/dδ (N/m) of `force_smooth`; 0 for δ <= 0 and beyond the evaluation cap.

    F' = (1 − S1) F_I' + S1 G' + S1' (G − F_I)
    G' = (1 − S2) F_II' + S2 F_III' + S2' (F_III − F_II)
    """
    raw, d, contact = _as_delta(delta_m)
    s1, ds1 = _weight(d, p.delta1_m, p.w1_m)
    s2, ds2 = _weight(d, p.delta2_m, p.w2_m)
    f1, f2, f3 = hertz_force(p, d), gw_force(p, d), power_force(p, d)
    k1, k2, k3 = _phase_slopes(p, d)
    g = (1.0 - s2) * f2 + s2 * f3
    dg = (1.0 - s2) * k2 + s2 * k3 + ds2 * (f3 - f2)
    k = (1.0 - s1) * k1 + s1 * dg + ds1 * (g - f1)
    return np.where(contact & (raw < DELTA_CAP_M), k, 0.0)


# Object presets, calibrated to what an object is: its force under displacement control. The
# digital twin (`antrum simulate --mode custom`, 20.8 mm at 0.1 Hz, 18 Hz control, seed 1, 60 s)
# without admittance reproduces the paper's no-admittance mean force (model.md §7, Table 3):
#
#   object              paper, admittance off    this preset, admittance off
#   irregular gelatin   0.0277 N                 0.0277 N
#   round gelatin       0.2078 N                 0.2078 N
#
# and nothing else is fitted: what admittance then does to the force is the controller's result
# (README, "The digital twin of the paper"). How: model.md's shapes (δ1, δ2, σ_s, blend widths)
# with the force level, k_H and C_GW together, scaled to the paper's mean force; the irregular
# piece hardens faster (n = 4: the contact area of an uneven piece grows quickly as its corners
# flatten) and the round one more gently (n = 2.5, which keeps κ = n − 1 above the fit's 1.2
# threshold). The scale was first set under the paper-literal law, whose steady position error
# (about −1.1 mm at full stroke) kept the bellows out of the deepest millimetre; the offset-free
# law reaches the full stroke, so the same force needs a softer object: irregular 0.46 and round
# 0.59 of the earlier level. Both stay soft-gel values: the equivalent Hertz modulus
# E* = 3 k_H / (4 √R) is about 2 kPa and 14 kPa for R ≈ 10 mm. k_P follows from force
# continuity at δ2.
GELATIN_IRREGULAR = ThreePhaseParams.with_continuous_k_p(
    k_h=267.0,
    delta1_m=0.8e-3,
    c_gw_n=0.0534,
    sigma_s_m=5e-3,
    delta2_m=3.0e-3,
    n=4.0,
    w1_m=1e-4,
    w2_m=1e-4,
)
GELATIN_ROUND = ThreePhaseParams.with_continuous_k_p(
    k_h=1860.0,
    delta1_m=1.0e-3,
    c_gw_n=0.443,
    sigma_s_m=5e-3,
    delta2_m=4.0e-3,
    n=2.5,
    w1_m=1e-4,
    w2_m=1e-4,
)


__all__ = [
    "DELTA_CAP_M",
    "GELATIN_IRREGULAR",
    "GELATIN_ROUND",
    "ThreePhaseParams",
    "blend_weights",
    "force_piecewise",
    "force_smooth",
    "gw_force",
    "hertz_force",
    "power_force",
    "stiffness_smooth",
]
