"""The FT-SDRE inner loop for all bellows at once: the two laws behind one interface.

Per control step, for every bellow: estimate the state, freeze the SDC model A(X̂), B, evaluate
the finite-horizon Riccati solution P(τ) (and g(τ)) in closed form for the horizon's time to go,
apply the law, saturate, and hold u until the next step. Two laws share that core
(`controller.laws.law_base.SdreLaw`: their models, regulators, problem, horizon, A(X̂) through
`controller.model.sdc` and the saturated command):

- `offset-free` (the default, `controller.laws.law_offset_free`): a Kalman filter with force and
  regulator offsets estimates the state, a model-based predictor rolls it over the rig's known
  delay, and the FT-SDRE acts on the deviation from the reference with the exact feed-forward
  u_ff that holds the model on it: u = u_ff − R⁻¹Bᵀ P(τ) (X̂ − X_ref). For a reference at rest
  this is the FT-SDRE of model.md §5 with the input penalised as u − u_eq.
- `paper` (`controller.laws.law_paper`): model.md §5 as written, u = −R⁻¹Bᵀ (P X − g), with the
  velocity from a filtered difference and the absolute pressure in the cost.

Both are refused before they run when the pre-run check (`controller.evaluation.loop_check`) finds
the sampled loop unstable at the rate and the declared delay.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from controller.evaluation.loop_check import require_stable
from controller.laws.design import ControllerConfig, Solver
from controller.laws.law_offset_free import OffsetFreeLaw
from controller.laws.law_paper import PaperLaw
from controller.laws.reference import ReferencePoint

FloatArray = NDArray[np.float64]


class Controller(Protocol):
    """What the closed loop needs of a law."""

    config: ControllerConfig
    u_pa: FloatArray

    @property
    def v_hat(self) -> FloatArray: ...

    @property
    def p_hat(self) -> FloatArray: ...

    def set_cycle(self, period_s: float, start_s: tuple[float, ...], origin_s: float) -> None: ...

    def reset(self) -> None: ...

    def step(
        self,
        step: int,
        disp_m: FloatArray,
        force_n: FloatArray,
        ref_now: ReferencePoint,
        ref_next: ReferencePoint,
        pressure_pa: FloatArray | None = None,
    ) -> FloatArray: ...


def make_controller(
    config: ControllerConfig, *, check_stability: bool = True, solver: Solver | None = None
) -> Controller:
    """The law `config.law` names. solver(A, z, w, τ) -> (P, g) replaces the batched closed form
    (benchmark baselines); with check_stability an unstable sampled loop is refused first
    (UnstableDesignError, with the reason)."""
    if check_stability:
        require_stable(config)
    if config.law == "paper":
        return PaperLaw(config, solver=solver)
    return OffsetFreeLaw(config, solver=solver)
