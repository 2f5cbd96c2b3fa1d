"""A study's points: scenarios, candidates, and the RunConfig of each point.

Indices are fixed by the spec alone, so a resumed study finds the same point under the same
index: scenario s (in the order object, mode, variation, seed) has its baseline at index s, and
candidate c runs scenario s at index S + c·S + s (S scenarios). A point's RunConfig is the run
request a lab would send for it (base, then the scenario, then the candidate's values), through
the one resolver; so the same lookups (stored calibrations and rig profiles) and the same
refusals apply, and a refusal names the point.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import ValidationError

from backend.runconfig.model import RunConfig
from backend.runconfig.protocol import ProtocolSteps
from backend.runconfig.refusal import split_sentence
from backend.runconfig.request import RunCreate, given
from backend.runconfig.resolve import Lookups, ServiceDefaults, readable, resolve
from backend.runs.admission import check_gains
from backend.studies.spec import PARAMETERS, ParameterRange, StudyBase, StudySpec, Variation
from controller.evaluation.metrics import MetricsWindowError, kept_window_start
from controller.model.params import BellowParams

Params = dict[str, float]


@dataclass(frozen=True)
class Scenario:
    """Where a candidate is tried: object, mode, rig variation (None: the base rig), seed."""

    index: int
    object: str
    mode: str
    variation: Variation | None
    seed: int

    @property
    def variation_label(self) -> str:
        return "base" if self.variation is None else self.variation.label


def scenarios(spec: StudySpec) -> list[Scenario]:
    variations: list[Variation | None] = list(spec.variations) or [None]
    product = itertools.product(spec.objects, spec.modes, variations, spec.seeds)
    return [Scenario(i, o, m, v, s) for i, (o, m, v, s) in enumerate(product)]


def baseline_index(scenario: int) -> int:
    return scenario


def candidate_index(spec: StudySpec, candidate: int, scenario: int) -> int:
    return spec.n_scenarios * (1 + candidate) + scenario


def grid_candidates(space: dict[str, ParameterRange]) -> list[Params]:
    """Every combination of every parameter's grid, the first parameter varying slowest."""
    names = list(space)
    grids = [space[name].grid() for name in names]
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*grids)]


def random_candidates(space: dict[str, ParameterRange], n: int, seed: int) -> list[Params]:
    """n draws: a uniform (or log-uniform) value in each range, a uniform choice of values."""
    rng = np.random.default_rng(seed)
    out: list[Params] = []
    for _ in range(n):
        params: Params = {}
        for name, r in space.items():
            if r.values is not None:
                params[name] = float(r.values[int(rng.integers(len(r.values)))])
            else:
                assert r.low is not None and r.high is not None
                if r.log:
                    params[name] = float(np.exp(rng.uniform(np.log(r.low), np.log(r.high))))
                else:
                    params[name] = float(rng.uniform(r.low, r.high))
        out.append(params)
    return out


def _section(model: Any) -> dict[str, Any]:
    return given(model) if model is not None else {}


def point_request(spec: StudySpec, scenario: Scenario, params: Params | None) -> RunCreate:
    """The run request of one point: a baseline (params None: admittance off, base gains) or a
    candidate (admittance on with its values over the base's)."""
    base = spec.base
    enabled = params is not None
    params = params or {}
    gains = _section(base.admittance) | {
        k: v for k, v in params.items() if PARAMETERS[k] == "admittance"
    }
    controller = _section(base.controller)
    weights = controller.get("weights", {}) | {
        k: v for k, v in params.items() if PARAMETERS[k] == "weights"
    }
    if weights:
        controller["weights"] = weights
    simulation = _section(base.simulation)
    variation = scenario.variation
    if variation is not None:
        controller |= _section(variation.controller)
        extra = _section(variation.simulation)
        options = simulation.get("options", {}) | extra.pop("options", {})
        simulation |= extra
        if options:
            simulation["options"] = options
    simulation["seed"] = scenario.seed
    return RunCreate.model_validate(
        {
            "object": scenario.object,
            "mode": scenario.mode,
            "duration_s": base.duration_s,
            "rate_hz": base.rate_hz,
            "realtime": False,
            "admittance": {**gains, "enabled": enabled},
            "trajectory": _section(base.trajectory) or None,
            "controller": controller or None,
            "simulation": simulation,
        }
    )


class CachedLookups:
    """A resolver's lookups read once per id (a study resolves thousands of points)."""

    def __init__(self, inner: Lookups) -> None:
        self.inner = inner
        self._calibrations: dict[int, Any] = {}
        self._profiles: dict[int, Any] = {}

    def calibration(self, calibration_id: int) -> tuple[dict[str, Any], list[float]] | None:
        if calibration_id not in self._calibrations:
            self._calibrations[calibration_id] = self.inner.calibration(calibration_id)
        return self._calibrations[calibration_id]

    def profile(self, profile_id: int) -> tuple[BellowParams, ...] | None:
        if profile_id not in self._profiles:
            self._profiles[profile_id] = self.inner.profile(profile_id)
        return self._profiles[profile_id]

    def protocol(self, protocol_id: int) -> tuple[ProtocolSteps, int] | None:
        return self.inner.protocol(protocol_id)  # a study's points run no protocol


def _check_scorable(config: RunConfig) -> None:
    """A point is scored over its run after the first reference cycle (loop.experiment
    .score): refuse, before anything runs, a duration that keeps less than one full cycle."""
    n = config.n_steps
    kept_window_start(0.0, (n - 1) / config.rate_hz, n, config.trajectory.period_s)


def point_config(
    spec: StudySpec,
    scenario: Scenario,
    params: Params | None,
    defaults: ServiceDefaults,
    lookups: Lookups,
) -> RunConfig:
    """The RunConfig of one point on the simulated rig (a study never drives the real one);
    ValueError when it is refused, starting with the study's field the refusal is about
    (`study_field`: "objects: unknown object 'pizza' ... (baseline on pizza, ...)"), so a form
    can show it beside that field, and naming the point."""
    try:
        request = point_request(spec, scenario, params)
        config = resolve(request, dataclasses.replace(defaults, rig="sim"), lookups)
        _check_scorable(config)
        return config
    except ValidationError as exc:
        problem = readable(exc)
    except MetricsWindowError as exc:
        problem = f"duration_s: {exc}"
    except ValueError as exc:
        problem = str(exc)
    what = "baseline" if params is None else candidate_words(params)
    where = (
        f"{what} on {scenario.object}, {scenario.mode}, {scenario.variation_label}, "
        f"seed {scenario.seed}"
    )
    path, words = split_sentence(problem)
    field = study_field(path, params, scenario.variation)
    if not field:
        raise ValueError(f"{where}: {problem}")
    raise ValueError(f"{field}: {words} ({where})")


def candidate_words(params: Params) -> str:
    """A candidate as a refusal names it: "candidate mass_kg = 10, stiffness_n_per_m = 500"."""
    return "candidate " + ", ".join(f"{name} = {value:g}" for name, value in params.items())


def study_field(path: list[str | int], params: Params | None, variation: Variation | None) -> str:
    """The study's field ("objects", "space.mass_kg", "base.rate_hz", "variations") that a
    point's refusal at path `path` of its run request is about, or "" for none."""
    if not path:
        return ""
    head, name = str(path[0]), str(path[-1])
    if head == "object":
        return "objects"
    if params is not None and name in params:
        return f"space.{name}"
    if variation is not None and _sets(_section(getattr(variation, head, None)), path[1:]):
        return "variations"
    if head in StudyBase.model_fields:
        return ".".join(["base", *(str(p) for p in path)])
    return ""


def _sets(section: dict[str, Any], path: list[str | int]) -> bool:
    """Whether a variation's section (given fields only) holds a value at path."""
    here: Any = section
    for key in path:
        if not isinstance(here, dict) or key not in here:
            return False
        here = here[key]
    return bool(section)


def admittance_refusal(config: RunConfig) -> str | None:
    """Why a point's admittance filter cannot run at its rate (the check POST /api/runs makes;
    a grid can hold such a combination of gains), or None. A baseline runs with admittance off:
    its gains are never used, so they are never checked."""
    if not config.admittance.enabled:
        return None
    try:
        check_gains(config.admittance.gains, config.rate_hz)
    except ValueError as exc:
        return f"admittance: {exc}"
    return None


def planned_candidates(spec: StudySpec) -> list[Params]:
    """The candidates a grid or random search will run; for optuna, the corners of its space
    (each range's lowest and highest value). The filter's checks (ω_a = √(K/M) below Nyquist, a
    damped ZOH discretisation) are passed most easily at a range's end (low K, high M, high D),
    so an optuna space none of whose corners can run has no runnable point inside. Corners, not
    its grid: an optuna space's grid is not bounded by MAX_POINTS (1000 steps on four gains is
    10^12 points), the corners are at most 2^4."""
    if spec.search.kind == "random":
        return random_candidates(spec.space, spec.n_candidates, spec.search.seed)
    if spec.search.kind == "grid":
        return grid_candidates(spec.space)
    grids = {name: r.grid() for name, r in spec.space.items()}  # each at most 1000 values
    corners = [sorted({min(g), max(g)}) for g in grids.values()]
    return [dict(zip(grids, c, strict=True)) for c in itertools.product(*corners)]


def check_runnable(spec: StudySpec, baselines: list[RunConfig]) -> None:
    """ValueError unless at least one candidate's admittance filter can run in some scenario:
    a study none of whose candidates can run has nothing to recommend, so it is refused when it
    is planned, not run to a "completed" with no answer. baselines: each scenario's resolved
    baseline; a candidate's gains are its baseline's with the candidate's values over them."""
    base_gains = {dataclasses.astuple(c.admittance.gains): c for c in baselines}
    first = ""
    for params in planned_candidates(spec):
        values = {k: v for k, v in params.items() if PARAMETERS[k] == "admittance"}
        for config in base_gains.values():
            try:
                gains = dataclasses.replace(config.admittance.gains, **values)  # type: ignore[arg-type]
                check_gains(gains, config.rate_hz)
                return
            except ValueError as exc:
                first = first or f"{candidate_words(params)}: {exc}"
    varied = [name for name in spec.space if PARAMETERS[name] == "admittance"]
    field = (
        "base.admittance" if not varied else f"space.{varied[0]}" if len(varied) == 1 else "space"
    )
    raise ValueError(
        f"{field}: no candidate of this study can run: every one is refused by the admittance "
        f"filter's check at {spec.base.rate_hz:g} Hz (the first: {first}); change the gains' "
        "ranges or raise base.rate_hz"
    )


def check_plannable(spec: StudySpec, defaults: ServiceDefaults, lookups: Lookups) -> None:
    """ValueError, naming the point, unless every scenario's baseline and a first candidate
    resolve (objects, calibrations and profiles exist, the options are valid) and some
    candidate can run (check_runnable): refused now rather than a failed or empty study later."""
    cached = CachedLookups(lookups)
    every = scenarios(spec)
    baselines = [point_config(spec, s, None, defaults, cached) for s in every]
    first = {name: r.grid()[0] for name, r in spec.space.items()}
    point_config(spec, every[0], first, defaults, cached)
    check_runnable(spec, baselines)
