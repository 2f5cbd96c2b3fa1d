"""Design parameters of one bellow (model.md §2) and the FT-SDRE weights (§5), in SI units."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from controller.laws.horizon import HORIZONS
from controller.model import validation as check


@dataclass(frozen=True)
class BellowParams:
    """m ẍ + c ẋ + (k0 + k2 x²) x = A_b p − F ;  ṗ = (g u + b − p)/τ_p.  Every field in SI.

    The regulator's gain g and offset b (Pa) are 1 and 0 by design; a rig profile may identify
    others (controller.identification.rig_profile).
    """

    mass_kg: float = 0.005
    stiffness_n_per_m: float = 60.0
    hardening_n_per_m3: float = 5.0e4
    damping_n_s_per_m: float = 0.77
    area_m2: float = 3.318e-5
    pressure_lag_s: float = 0.20
    pressure_min_pa: float = -80e3
    pressure_max_pa: float = 150e3
    travel_min_m: float = -2e-3
    travel_max_m: float = 20.8e-3
    regulator_gain: float = 1.0
    regulator_offset_pa: float = 0.0

    def __post_init__(self) -> None:
        check.positive("regulator_gain", self.regulator_gain)
        if not math.isfinite(self.regulator_offset_pa):
            raise ValueError(f"regulator_offset_pa must be finite, got {self.regulator_offset_pa}")
        check.positive("mass_kg", self.mass_kg)
        check.positive("stiffness_n_per_m", self.stiffness_n_per_m)
        check.non_negative("hardening_n_per_m3", self.hardening_n_per_m3)
        check.non_negative("damping_n_s_per_m", self.damping_n_s_per_m)
        check.positive("area_m2", self.area_m2)
        check.positive("pressure_lag_s", self.pressure_lag_s)
        if not self.pressure_min_pa < self.pressure_max_pa:
            raise ValueError(
                f"pressure_min_pa ({self.pressure_min_pa}) must be below "
                f"pressure_max_pa ({self.pressure_max_pa})"
            )
        if not self.travel_min_m < self.travel_max_m:
            raise ValueError(
                f"travel_min_m ({self.travel_min_m}) must be below "
                f"travel_max_m ({self.travel_max_m})"
            )

    def stiffness_at(self, disp_m: NDArray[np.float64]) -> NDArray[np.float64]:
        """Secant stiffness k(x) = k0 + k2 x² (N/m) of the SDC factorisation."""
        return self.stiffness_n_per_m + self.hardening_n_per_m3 * disp_m**2


#: model.md §5's defaults: Q = diag(1e5 m⁻², 10 s²/m²), R = 1e-9 Pa⁻², F_T = 5 Q.
DEFAULT_Q_POSITION_PER_M2 = 1e5
DEFAULT_Q_VELOCITY_S2_PER_M2 = 10.0
DEFAULT_R_PER_PA2 = 1e-9
DEFAULT_TERMINAL_SCALE = 5.0


def _default_q() -> NDArray[np.float64]:
    return np.diag([DEFAULT_Q_POSITION_PER_M2, DEFAULT_Q_VELOCITY_S2_PER_M2])


@dataclass(frozen=True)
class SdreWeights:
    """Cost J = ½ eᵀ(t_f) F_T e(t_f) + ½∫(eᵀ Q e + R u²) dt on e = [x_r − x, ẋ_r − v].

    Q: (2, 2), units m⁻² and s²/m²; R: (1, 1) in Pa⁻²; F_T: (2, 2) terminal weight (default 5 Q).
    terminal_pressure_weight (Pa⁻²): weight on the pressure's distance from the one that holds
    the reference at t_f; without it P(0) has no pressure row and the command of the last step
    of a finite horizon collapses to zero (None: the steady-state P_ss[2, 2] at rest).
    horizon: `receding` (τ fixed at receding_horizon_s, the default), `cycle` (the paper's:
    t_f the end of each bellow's trajectory period) or `run` (t_f the end of the run).
    """

    Q: NDArray[np.float64] = field(default_factory=_default_q)
    R: NDArray[np.float64] = field(default_factory=lambda: np.array([[DEFAULT_R_PER_PA2]]))
    F_T: NDArray[np.float64] | None = None
    horizon: str = "receding"
    receding_horizon_s: float = 1.0
    terminal_pressure_weight: float | None = None

    def __post_init__(self) -> None:
        Q = check.matrix("Q", self.Q, (2, 2))
        R = check.matrix("R", self.R, (1, 1))
        F_T = (
            DEFAULT_TERMINAL_SCALE * Q
            if self.F_T is None
            else check.matrix("F_T", self.F_T, (2, 2))
        )
        check.symmetric("Q", Q, definite=False)
        check.symmetric("R", R, definite=True)
        check.symmetric("F_T", F_T, definite=False)
        if self.horizon not in HORIZONS:
            raise ValueError(f"horizon must be one of {HORIZONS}, got {self.horizon!r}")
        check.positive("receding_horizon_s", self.receding_horizon_s)
        if self.terminal_pressure_weight is not None:
            check.non_negative("terminal_pressure_weight", self.terminal_pressure_weight)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "F_T", F_T)

    @property
    def terminal(self) -> NDArray[np.float64]:
        """F_T, resolved (never None after construction)."""
        assert self.F_T is not None
        return self.F_T

    def scaled(self, position_factor: float) -> SdreWeights:
        """The same weights with Q[0, 0] (and F_T by default) multiplied by `position_factor`."""
        Q = self.Q.copy()
        Q[0, 0] *= position_factor
        return replace(self, Q=Q, F_T=None)


#: R of the offset-free law (Pa⁻²), ten times model.md's 1e-9. That law penalises u − u_ff, the
#: departure from the feed-forward that already holds the reference, so R sets only how hard the
#: feedback corrects. With 1e-9 the continuous-time gain moves the pressure pole from −5 to
#: −27 rad/s (ωT ≈ 1.5 at 18 Hz): stable on the design plant, unstable on the corner of ±30 %
#: with a softer, larger-area, faster bellow (spectral radius 1.49). 1e-8 keeps all 16 corners
#: stable at 18 Hz for sensing delays of 0–2 periods and changes the free-space tracking RMS by
#: under 0.01 mm (controller/evaluation/loop_check.py, bench/bench_robustness.py).
OFFSET_FREE_R_PER_PA2 = 1e-8


def default_weights(law: str) -> SdreWeights:
    """The default weights of a law: model.md's for `paper`, R = OFFSET_FREE_R_PER_PA2 else."""
    if law == "paper":
        return SdreWeights()
    return SdreWeights(R=np.array([[OFFSET_FREE_R_PER_PA2]]))
