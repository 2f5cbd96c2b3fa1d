"""What the inner loop is designed from: its configuration, the finite-horizon problem it
solves, and the saturation of its command (shared by both laws and the pre-run check)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from controller.laws.ftsdre import FiniteHorizonProblem, StableBasis
from controller.laws.horizon import Horizon
from controller.laws.observer import ObserverTuning
from controller.model.discrete_model import plant_arrays
from controller.model.params import BellowParams, SdreWeights, default_weights
from controller.model.sdc import C_OUT, input_matrix, state_matrix
from controller.model.validation import non_negative, positive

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

    rate_hz: control rate; bellow: the design bellow (its dynamics, and the pressure limits and
    travel of every bellow); model: one BellowParams per bellow when the bellows differ (a rig
    profile), with the design's limits and travel; delay_s: the sensing-to-actuation delay the
    controller assumes and compensates (offset-free law); velocity_filter_s: the paper law's
    velocity filter; cycle_period_s / start_s: the trajectory period and each bellow's start
    lag, for the `cycle` horizon; run_duration_s: for the `run` horizon.
    """

    rate_hz: float = DEFAULT_RATE_HZ
    bellow: BellowParams = field(default_factory=BellowParams)
    model: tuple[BellowParams, ...] | None = None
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
        if self.model is not None:
            if len(self.model) != self.n_bellows:
                raise ValueError(
                    f"model: one BellowParams per bellow ({self.n_bellows}), got {len(self.model)}"
                )
            b = self.bellow
            limits = (b.pressure_min_pa, b.pressure_max_pa, b.travel_min_m, b.travel_max_m)
            for i, m in enumerate(self.model):
                if (m.pressure_min_pa, m.pressure_max_pa, m.travel_min_m, m.travel_max_m) != limits:
                    raise ValueError(f"model[{i}]: limits and travel must be the design bellow's")

    @property
    def models(self) -> tuple[BellowParams, ...]:
        """The model of each bellow: `model`, or the design bellow for every one."""
        return self.model if self.model is not None else (self.bellow,) * self.n_bellows

    @property
    def shared_model(self) -> tuple[BellowParams, ...]:
        """`models` folded to one entry when every bellow has the same (tables are shared)."""
        models = self.models
        return models[:1] if all(m == models[0] for m in models) else models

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


def design_problem(
    config: ControllerConfig, models: tuple[BellowParams, ...] | None = None
) -> FiniteHorizonProblem:
    """The finite-horizon problem: B, C, Q, R, F_T and the terminal pressure weight, batched over
    `models` (default config.shared_model: one bellow model, or one per bellow)."""
    models = config.shared_model if models is None else models
    w = config.weights
    B = np.stack([input_matrix(m) for m in models])  # (models, 3, 1)
    weights = w.terminal_pressure_weight
    S_x = np.zeros((len(models), 3, 3))
    if weights is None:
        plain = FiniteHorizonProblem(B, C_OUT, w.Q, w.R, w.terminal)
        A = state_matrix(plant_arrays(models), np.zeros(len(models)))  # A(0) per model
        S_x[:, 2, 2] = StableBasis(A, plain.E, plain.V).P_ss[:, 2, 2]
    else:
        S_x[:, 2, 2] = weights
    return FiniteHorizonProblem(B, C_OUT, w.Q, w.R, w.terminal, terminal_state_weight=S_x)


class Regulators:
    """Each bellow model's regulator, u_eff = g u + b: what it aims at for a command u (Pa).

    The gains and offsets are gathered once, not at every control step.
    """

    def __init__(self, models: tuple[BellowParams, ...]) -> None:
        self.gain = np.array([m.regulator_gain for m in models])
        self.offset_pa = np.array([m.regulator_offset_pa for m in models])

    def to_command(self, u_effective_pa: FloatArray) -> FloatArray:
        """The command u that makes each regulator aim at u_eff: u = (u_eff − b)/g."""
        return np.asarray((u_effective_pa - self.offset_pa) / self.gain)

    def to_effective(self, u_pa: FloatArray) -> FloatArray:
        """What each regulator aims at for a command u: u_eff = g u + b."""
        return np.asarray(self.gain * u_pa + self.offset_pa)


def check_reading(disp_m: FloatArray, force_n: FloatArray, pressure_pa: FloatArray | None) -> None:
    """Refuse a reading with a non-finite value (ValueError naming it) before it can reach an
    estimate or a command: one NaN would poison the observer for good."""
    for name, values in (("disp_m", disp_m), ("force_n", force_n), ("pressure_pa", pressure_pa)):
        if values is not None and not np.isfinite(values).all():
            raise ValueError(f"{name} must be finite, got {np.asarray(values)}")
