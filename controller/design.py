"""What the inner loop is designed from: its configuration, the finite-horizon problem it
solves, and the saturation of its command (shared by both laws and the pre-run check)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controller.ftsdre import FiniteHorizonProblem, StableBasis
from controller.horizon import Horizon
from controller.observer import ObserverTuning
from controller.params import BellowParams, SdreWeights, default_weights
from controller.sdc import C_OUT, input_matrix, state_matrix
from controller.validation import non_negative, positive

FloatArray = NDArray[np.float64]
#: solver(A, z, w, τ) -> (P, g): a replacement of the batched closed form (benchmark baselines).
Solver = Callable[[FloatArray, FloatArray, FloatArray, FloatArray], tuple[FloatArray, FloatArray]]

LAWS = ("offset-free", "paper")
DEFAULT_RATE_HZ = 18.0  # the paper's control rate [paper]


class UnstableDesignError(ValueError):
    """The weights, rate and delay give an unstable sampled loop; the message says why."""


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the inner loop is designed from (SI units).

    rate_hz: control rate; delay_s: the sensing-to-actuation delay the controller assumes and
    compensates (offset-free law); velocity_filter_s: the paper law's velocity filter;
    cycle_period_s / start_s: the trajectory period and each bellow's start lag, for the
    `cycle` horizon; run_duration_s: for the `run` horizon.
    """

    rate_hz: float = DEFAULT_RATE_HZ
    bellow: BellowParams = field(default_factory=BellowParams)
    weights: SdreWeights = None  # type: ignore[assignment]  # None: the law's default_weights
    law: str = "offset-free"
    n_bellows: int = 5
    delay_s: float = 0.0
    observer: ObserverTuning = field(default_factory=ObserverTuning)
    velocity_filter_s: float = 0.02
    use_measured_pressure: bool = True
    cycle_period_s: float = 10.0
    start_s: tuple[float, ...] = (0.0,) * 5
    run_duration_s: float = 60.0

    def __post_init__(self) -> None:
        positive("rate_hz", self.rate_hz)
        non_negative("delay_s", self.delay_s)
        non_negative("velocity_filter_s", self.velocity_filter_s)
        positive("cycle_period_s", self.cycle_period_s)
        positive("run_duration_s", self.run_duration_s)
        if self.law not in LAWS:
            raise ValueError(f"law must be one of {LAWS}, got {self.law!r}")
        if self.weights is None:
            object.__setattr__(self, "weights", default_weights(self.law))
        if self.n_bellows < 1:
            raise ValueError(f"n_bellows must be >= 1, got {self.n_bellows}")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    def horizon(self, origin_s: float = 0.0) -> Horizon:
        w = self.weights
        return Horizon(
            kind=w.horizon,
            dt_s=self.dt_s,
            receding_s=w.receding_horizon_s,
            run_duration_s=self.run_duration_s,
            period_s=self.cycle_period_s,
            start_s=self.start_s,
            origin_s=origin_s,
        )


def saturate(u_pa: FloatArray, params: BellowParams) -> FloatArray:
    """u clipped to [u_min, u_max] of the design parameters (Pa)."""
    return np.minimum(np.maximum(u_pa, params.pressure_min_pa), params.pressure_max_pa)


def design_problem(config: ControllerConfig) -> FiniteHorizonProblem:
    """The finite-horizon problem of config: B, C, Q, R, F_T and the terminal pressure weight."""
    b, w = config.bellow, config.weights
    B = input_matrix(b)
    weight = w.terminal_pressure_weight
    if weight is None:
        plain = FiniteHorizonProblem(B, C_OUT, w.Q, w.R, w.terminal)
        at_rest = StableBasis(state_matrix(b, np.zeros(1)), plain.E, plain.V)
        weight = float(at_rest.P_ss[0, 2, 2])
    S_x = np.zeros((3, 3))
    S_x[2, 2] = weight
    return FiniteHorizonProblem(B, C_OUT, w.Q, w.R, w.terminal, terminal_state_weight=S_x)
