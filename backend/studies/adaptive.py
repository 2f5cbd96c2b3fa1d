"""The adaptive search: Optuna's NSGA-II proposes gains a generation at a time (ask/tell).

Why NSGA-II: the study has two objectives to trade (force change, tracking error) and no single
score, which is what a multi-objective evolutionary sampler is for; it works in generations of a
fixed population, which is exactly a batch of candidates run together on the cluster; it needs
no gradient and no smoothness (a point can abort or be unstable); and with a seed it is
deterministic. A generation is asked whole, run, then told whole.

Candidates that could not be scored (any point unstable, aborted or failed) are told as failed
trials, which NSGA-II leaves out of its populations. A resumed study tells the sampler every
candidate already scored, with its generation, and goes on from there: the continuation is a
valid NSGA-II run, though not bit for bit the one that was interrupted.
"""

from __future__ import annotations

from typing import Any

import optuna
from optuna.distributions import BaseDistribution, CategoricalDistribution, FloatDistribution
from optuna.trial import TrialState, create_trial

from backend.studies.spec import ParameterRange

GENERATION_KEY = "NSGAIISampler:generation"
optuna.logging.set_verbosity(optuna.logging.WARNING)


def distributions(space: dict[str, ParameterRange]) -> dict[str, BaseDistribution]:
    """Each parameter as Optuna samples it: a (log-)uniform float, or a choice of values."""
    out: dict[str, BaseDistribution] = {}
    for name, r in space.items():
        if r.values is not None:
            out[name] = CategoricalDistribution([float(v) for v in r.values])
        else:
            assert r.low is not None and r.high is not None
            out[name] = FloatDistribution(r.low, r.high, log=r.log)
    return out


class NsgaSearch:
    """Ask generations of candidates, tell their two objectives (both minimised)."""

    def __init__(self, space: dict[str, ParameterRange], seed: int, population: int) -> None:
        self.distributions = distributions(space)
        sampler = optuna.samplers.NSGAIISampler(population_size=population, seed=seed)
        self.study = optuna.create_study(directions=["minimize", "minimize"], sampler=sampler)
        self._open: dict[int, optuna.trial.Trial] = {}

    def ask(self, candidates: list[int]) -> list[tuple[int, dict[str, float], int]]:
        """New candidates under the given indices: (index, params, generation) each."""
        out = []
        for index in candidates:
            trial = self.study.ask(self.distributions)
            self._open[index] = trial
            attrs = self.study._storage.get_trial_system_attrs(trial._trial_id)
            params = {k: float(v) for k, v in trial.params.items()}
            out.append((index, params, int(attrs.get(GENERATION_KEY, 0))))
        return out

    def tell(
        self,
        index: int,
        params: dict[str, Any],
        generation: int | None,
        values: tuple[float, float] | None,
    ) -> None:
        """The objectives of a candidate (None: it could not be scored). A candidate asked in
        an earlier process is added as a finished trial with its generation."""
        state = TrialState.COMPLETE if values is not None else TrialState.FAIL
        trial = self._open.pop(index, None)
        if trial is not None:
            self.study.tell(trial, list(values) if values is not None else None, state=state)
            return
        attrs = {GENERATION_KEY: int(generation or 0)}
        self.study.add_trial(
            create_trial(
                params={k: params[k] for k in self.distributions},
                distributions=self.distributions,
                values=list(values) if values is not None else None,
                state=state,
                system_attrs=attrs,
            )
        )
