"""What both FT-SDRE laws are built from, in one place (controller.laws.tracking).

Each law, for `config.n_bellows` bellows at once, designs from the same things: the bellow models
(one shared or one per bellow) as arrays, their regulators u_eff = g u + b, the finite-horizon
problem (B, C, Q, R, F_T and the terminal pressure weight, design.design_problem), the horizon
and its time to go, and the frozen SDC matrix A(X̂) of model.md §2, built through
`controller.model.sdc` (only its spring entry −k(x̂)/m is rewritten per step). Each ends a step
the same way: the effective command the law wants is turned into the rig's command and
saturated,

    u = sat((u_eff − b)/g, u_min, u_max)

The laws differ in how they estimate X̂ and what they feed back (law_offset_free, law_paper).
"""

from __future__ import annotations

from dataclasses import replace

from controller.laws.design import (
    ControllerConfig,
    FloatArray,
    Regulators,
    Solver,
    design_problem,
    saturate,
)
from controller.model.discrete_model import plant_arrays
from controller.model.sdc import FrozenStateMatrix


class SdreLaw:
    """The shared set-up of the two laws; a subclass adds its estimator, `reset` and `step`.

    solver(A, z, w, τ) -> (P, g), if given, replaces the batched closed form (benchmark
    baselines).
    """

    def __init__(self, config: ControllerConfig, *, solver: Solver | None = None) -> None:
        self.config = config
        self._models = config.shared_model
        self._plant = plant_arrays(self._models)
        self._regulators = Regulators(self._models)
        self._problem = design_problem(config)
        self._solver = solver
        self._horizon = config.horizon()
        self._sdc = FrozenStateMatrix(self._plant, config.n_bellows)

    def set_cycle(self, period_s: float, start_s: tuple[float, ...], origin_s: float) -> None:
        """A new trajectory: the cycle horizon follows its period, lags and origin."""
        self._horizon = replace(
            self._horizon, period_s=period_s, start_s=start_s, origin_s=origin_s
        )

    def state_matrix(self, disp_m: FloatArray) -> FloatArray:
        """A(X) (n, 3, 3) frozen at the displacements disp_m (n,) (m); reused by the next call."""
        return self._sdc.at(disp_m)

    def command(self, u_effective_pa: FloatArray) -> FloatArray:
        """The saturated command u (Pa) that makes each regulator aim at u_eff (Pa)."""
        return saturate(self._regulators.to_command(u_effective_pa), self.config.bellow)
