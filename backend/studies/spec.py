"""What a study is: gains to try × scenarios to try them in, and how to search the gains.

A study runs every *candidate* (a set of admittance gains, optionally SDRE weights) in every
*scenario* (object × mode × rig variation × seed), plus one admittance-off *baseline* per
scenario, which the force changes of that scenario's candidates are measured against (and whose
threshold scores their time above threshold). Every point is a RunConfig resolved by the one
resolver (backend.runconfig.resolve) from `base` with the scenario's and the candidate's values,
so a point can be run again alone, stored as a run, or compared with `antrum simulate`.

    space      the varied parameters: each `values` (grid and a categorical choice), or a range
               `low`..`high` (`steps` points on a grid, uniform or log-uniform when drawn)
    search     grid (the product of every parameter's values), random (n_candidates drawn with
               a seed) or optuna (NSGA-II, n_candidates in generations of `population`)

Checked here (422 for the API): parameter names, ranges, sizes, and the study's size in points
(how long they may run is the service's limit: backend.studies.estimate). What only the
resolver can check (an unknown object, calibration or rig profile) is checked when the study
is planned.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic.json_schema import JsonDict

from backend.runconfig.model import MAX_RATE_HZ, MIN_RATE_HZ
from backend.runconfig.request import (
    OBJECT_PATTERN,
    REQUEST,
    WHOLE,
    ControllerIn,
    GainsIn,
    Integer,
    OptionsIn,
    RowId,
    Seed,
    SimulationIn,
    Text,
    TrajectoryIn,
)
from controller.laws.design import DEFAULT_RATE_HZ

#: What a study may vary, and the section of a run request each value goes to.
PARAMETERS = {
    "mass_kg": "admittance",
    "damping_n_s_per_m": "admittance",
    "stiffness_n_per_m": "admittance",
    "force_setpoint_n": "admittance",
    "q_position_per_m2": "weights",
    "q_velocity_s2_per_m2": "weights",
    "r_per_pa2": "weights",
}
SEARCHES = ("grid", "random", "optuna")
STUDY_MODES = ("fasting", "postprandial", "custom")
#: Most points any study has (baselines included; a stored study is read back with it). What the
#: service takes is smaller: what it runs in ANTRUM_STUDY_MAX_S and stores in MAX_STORED_BYTES
#: (backend.studies.estimate.check_size).
MAX_POINTS = 100_000
#: The longest point: a study explores gains; long digestions are runs of their own.
MAX_POINT_DURATION_S = 3600.0
MAX_LIST = 1000


#: ParameterRange's rules as its JSON schema states them: `values` (and no range), or both
#: `low` and `high` (and no values); a log range's low above 0. (low <= high it cannot state.)
_RANGE_SHAPE: JsonDict = {
    "anyOf": [
        {
            "required": ["values"],
            "properties": {"values": {"type": "array"}, "low": {"type": "null"},
                           "high": {"type": "null"}},
        },
        {
            "required": ["low", "high"],
            "properties": {"values": {"type": "null"}, "low": {"type": "number"},
                           "high": {"type": "number"}},
        },
    ],
    "if": {"required": ["log"], "properties": {"log": {"const": True}}},
    "then": {"properties": {"low": {"exclusiveMinimum": 0}}},
}  # fmt: skip


class ParameterRange(BaseModel):
    """One varied parameter (SI units, as in its name): `values`, or `low`..`high`."""

    model_config = ConfigDict(**REQUEST, json_schema_extra=_RANGE_SHAPE)
    values: list[float] | None = Field(None, min_length=1, max_length=MAX_LIST)
    low: float | None = None
    high: float | None = None
    steps: Integer = Field(5, ge=1, le=MAX_LIST, description="grid points over low..high")
    log: bool = Field(False, description="log-spaced grid, log-uniform draws (low > 0)")

    @model_validator(mode="after")
    def _check(self) -> ParameterRange:
        if self.values is not None:
            if self.low is not None or self.high is not None:
                raise ValueError("give values or low/high, not both")
            return self
        if self.low is None or self.high is None:
            raise ValueError("give values, or both low and high")
        if not self.low <= self.high:
            raise ValueError(f"need low <= high, got {self.low} > {self.high}")
        if self.log and not self.low > 0:
            raise ValueError("a log range needs low > 0")
        return self

    def grid(self) -> list[float]:
        """The grid values: `values`, or `steps` points from low to high (log-spaced if log),
        whose ends are low and high exactly (exp(log(3000)) is 2999.9999999999977)."""
        if self.values is not None:
            return list(self.values)
        assert self.low is not None and self.high is not None
        if self.steps == 1 or self.low == self.high:
            return [self.low]
        n = self.steps - 1
        if self.log:
            a, b = math.log(self.low), math.log(self.high)
            inner = [math.exp(a + (b - a) * i / n) for i in range(1, n)]
        else:
            inner = [self.low + (self.high - self.low) * i / n for i in range(1, n)]
        return [self.low, *inner, self.high]


class VariationController(BaseModel):
    """What a rig variation changes in the controller: the delay it assumes (s) and a rig
    profile as its per-bellow model."""

    model_config = REQUEST
    assumed_delay_s: float | None = Field(None, ge=0, le=1.0)
    profile_id: RowId | None = None


class VariationSimulation(BaseModel):
    """What a rig variation changes in the simulated rig: options (delay, valves, noise, ...)
    and a stored rig profile for it to play. Its seed comes from the study's `seeds`."""

    model_config = REQUEST
    options: OptionsIn | None = None  # type: ignore[valid-type]
    profile_id: RowId | None = None


class Variation(BaseModel):
    """One rig the points run on besides the base one (a label for the tables and plots)."""

    model_config = REQUEST
    label: Text = Field(min_length=1, max_length=100)
    simulation: VariationSimulation | None = None
    controller: VariationController | None = None


class StudyBase(BaseModel):
    """What every point shares: duration, rate, the base gains (the baselines' and every
    parameter not varied), the custom wave's overrides, the inner loop and the simulated rig."""

    model_config = REQUEST
    duration_s: float = Field(60.0, gt=0, le=MAX_POINT_DURATION_S)
    rate_hz: float = Field(DEFAULT_RATE_HZ, ge=MIN_RATE_HZ, le=MAX_RATE_HZ)
    admittance: GainsIn | None = None  # type: ignore[valid-type]
    trajectory: TrajectoryIn | None = None
    controller: ControllerIn | None = None
    simulation: SimulationIn | None = None


#: A random or optuna search needs n_candidates (SearchSpec's rule as its JSON schema).
_DRAWN_NEEDS_COUNT: JsonDict = {
    "if": {"required": ["kind"], "properties": {"kind": {"enum": ["random", "optuna"]}}},
    "then": {"required": ["n_candidates"], "properties": {"n_candidates": {"type": "integer"}}},
}


class SearchSpec(BaseModel):
    """How candidates are chosen (module docstring). batch_points: most points per Dask task
    (one batched numpy loop); smaller tasks balance better, larger ones amortise more."""

    model_config = ConfigDict(**REQUEST, json_schema_extra=_DRAWN_NEEDS_COUNT)
    kind: Literal[SEARCHES] = "grid"  # type: ignore[valid-type]
    n_candidates: Annotated[int, Field(ge=1, le=MAX_POINTS), WHOLE] | None = None
    seed: Seed = 0
    population: Integer = Field(16, ge=2, le=1000)
    batch_points: Integer = Field(200, ge=1, le=2000)


def base_defaults() -> dict[str, dict[str, float]]:
    """The default and bounds of the numbers of a study's `base` the page offers (duration_s,
    rate_hz), from StudyBase's own JSON schema: the page restates none of them."""
    properties = StudyBase.model_json_schema()["properties"]
    keys = ("default", "minimum", "exclusiveMinimum", "maximum")
    return {
        name: {key: properties[name][key] for key in keys if key in properties[name]}
        for name in ("duration_s", "rate_hz")
    }


#: objects, modes and seeds name each value once (StudySpec._check; uniqueItems in the schema).
_EACH_ONCE: JsonDict = {"uniqueItems": True}


class StudySpec(BaseModel):
    """POST /api/studies and `antrum study`'s spec file (module docstring)."""

    model_config = REQUEST
    name: Text = Field("", max_length=200)
    notes: Text = Field("", max_length=10_000)
    base: StudyBase = Field(default_factory=StudyBase)
    space: dict[str, ParameterRange] = Field(
        min_length=1, json_schema_extra={"propertyNames": {"enum": list(PARAMETERS)}}
    )
    objects: list[
        Annotated[
            Text,
            Field(min_length=1, max_length=200, json_schema_extra={"pattern": OBJECT_PATTERN}),
        ]
    ] = Field(
        default_factory=lambda: ["gelatin-round"],
        min_length=1,
        max_length=MAX_LIST,
        json_schema_extra=_EACH_ONCE,
    )
    modes: list[Literal[STUDY_MODES]] = Field(  # type: ignore[valid-type]
        default_factory=lambda: ["custom"],
        min_length=1,
        max_length=len(STUDY_MODES),
        json_schema_extra=_EACH_ONCE,
    )
    seeds: list[Seed] = Field(
        default_factory=lambda: [1], min_length=1, max_length=MAX_LIST, json_schema_extra=_EACH_ONCE
    )
    variations: list[Variation] = Field(default_factory=list, max_length=MAX_LIST)
    search: SearchSpec = Field(default_factory=SearchSpec)

    @model_validator(mode="after")
    def _check(self) -> StudySpec:
        unknown = sorted(set(self.space) - set(PARAMETERS))
        if unknown:
            raise ValueError(f"space: unknown parameter(s) {unknown}; vary {sorted(PARAMETERS)}")
        if self.search.kind != "grid" and self.search.n_candidates is None:
            raise ValueError(f"search.n_candidates: a {self.search.kind} search needs it")
        if self.search.kind != "grid":
            bad = [k for k, r in self.space.items() if r.values is None and r.low == r.high]
            if bad:
                raise ValueError(f"space: {bad} have low == high; give values instead")
        for name in ("objects", "modes", "seeds"):
            values = getattr(self, name)
            if len(set(values)) != len(values):
                raise ValueError(f"{name}: each value once")
        labels = [v.label for v in self.variations]
        if len(set(labels)) != len(labels):
            raise ValueError("variations: each label once")
        points = self.n_points
        if points > MAX_POINTS:
            field = "space" if self.search.kind == "grid" else "search.n_candidates"
            raise ValueError(
                f"{field}: the study has {points} points ({self.n_scenarios} scenarios x (1 + "
                f"{self.n_candidates} candidates)), more than {MAX_POINTS}"
            )
        return self

    @property
    def n_scenarios(self) -> int:
        return len(self.objects) * len(self.modes) * max(1, len(self.variations)) * len(self.seeds)

    @property
    def n_candidates(self) -> int:
        if self.search.kind == "grid":
            return math.prod(len(r.grid()) for r in self.space.values())
        assert self.search.n_candidates is not None
        return self.search.n_candidates

    @property
    def n_points(self) -> int:
        """Baselines (one per scenario) and every candidate in every scenario."""
        return self.n_scenarios * (1 + self.n_candidates)

    def to_dict(self) -> dict[str, Any]:
        return self.model_dump(mode="json", exclude_none=True)
