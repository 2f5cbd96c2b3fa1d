"""The answer of a study: each candidate's figures per object and across objects, the Pareto
front of force reduction against tracking error, and the recommended gain set.

Both objectives are minimised: the mean force change against the scenario's admittance-off
baseline (%; more negative is more reduction) and the tracking RMS against x_d (m).

- Per object: a candidate's figure is the mean over that object's scenarios (modes, rig
  variations, seeds). It counts only when every one of those points is done and has its
  baseline (a point aborted at the force limit, unstable or failed rules the candidate out).
- Across objects ("the gains that do best for all of them together"): the mean over objects of
  the per-object figures, each object weighing the same; it counts only where it counts for
  every object.
- The front: candidates no other candidate dominates (at most as bad in both, better in one).
- Recommended: the front's knee, the candidate nearest the ideal corner once each objective is
  scaled to [0, 1] over the front (ties: the lower candidate index).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

ALL_OBJECTS = "all objects"


class PointFigures(Protocol):
    """What the aggregation reads of a stored point (a StudyPoint, or store.PointRow)."""

    @property
    def candidate(self) -> int | None: ...
    @property
    def scenario(self) -> int: ...
    @property
    def status(self) -> str: ...
    @property
    def params(self) -> dict[str, Any] | None: ...
    @property
    def point_index(self) -> int: ...
    @property
    def mean_force_change_pct(self) -> float | None: ...
    @property
    def peak_force_change_pct(self) -> float | None: ...
    @property
    def tracking_rms_m(self) -> float | None: ...
    @property
    def mean_force_n(self) -> float | None: ...


@dataclass(frozen=True)
class CandidateFigures:
    """One candidate in one group (an object, or ALL_OBJECTS)."""

    candidate: int
    group: str
    params: dict[str, float]
    mean_force_change_pct: float | None
    peak_force_change_pct: float | None
    tracking_rms_m: float | None
    mean_force_n: float | None
    feasible: bool
    reason: str = ""
    points: list[int] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Its fields as a dict (params and points copied, not deep-copied: dataclasses.asdict
        took 12 of a 99,000-point study's 21 s of summary)."""
        out = {name: getattr(self, name) for name in _FIELDS}
        return out | {"params": dict(self.params), "points": list(self.points)}


_VALUES = ("mean_force_change_pct", "peak_force_change_pct", "tracking_rms_m", "mean_force_n")


def _mean(values: Iterable[float | None]) -> float | None:
    """The mean of the values given (math.fsum: np.mean on a handful of numbers cost 8 us)."""
    kept = [v for v in values if v is not None]
    return math.fsum(kept) / len(kept) if kept else None


_FIELDS = tuple(f.name for f in fields(CandidateFigures))


def _object_figures(
    candidate: int, obj: str, points: list[PointFigures], expected: int
) -> CandidateFigures:
    params = dict(points[0].params or {}) if points else {}
    done = [p for p in points if p.status == "done"]
    reason = ""
    if len(points) < expected:
        reason = f"{expected - len(points)} of {expected} points not planned yet"
    elif len(done) < expected:
        states = sorted({p.status for p in points if p.status != "done"})
        reason = f"{expected - len(done)} of {expected} points {'/'.join(states)}"
    elif any(p.mean_force_change_pct is None for p in done):
        reason = "no admittance-off baseline to compare with"
    figures = {name: _mean(getattr(p, name) for p in done) for name in _VALUES}
    return CandidateFigures(
        candidate,
        obj,
        params,
        **figures,
        feasible=not reason,
        reason=reason,
        points=sorted(p.point_index for p in points),
    )


def candidate_figures(
    points: Iterable[PointFigures], scenario_objects: Sequence[str]
) -> dict[str, list[CandidateFigures]]:
    """Each candidate's figures per object and across objects (module docstring), by group;
    scenario_objects[s] is the object of scenario s."""
    per_object: dict[str, int] = defaultdict(int)
    for obj in scenario_objects:
        per_object[obj] += 1
    grouped: dict[tuple[int, str], list[PointFigures]] = defaultdict(list)
    candidates: set[int] = set()
    for p in points:
        if p.candidate is None:
            continue
        candidates.add(p.candidate)
        grouped[(p.candidate, scenario_objects[p.scenario])].append(p)
    out: dict[str, list[CandidateFigures]] = {ALL_OBJECTS: [], **{o: [] for o in per_object}}
    for c in sorted(candidates):
        mine = [_object_figures(c, o, grouped[(c, o)], n) for o, n in per_object.items()]
        for figures in mine:
            out[figures.group].append(figures)
        out[ALL_OBJECTS].append(_across(c, mine))
    return out


def _across(candidate: int, mine: list[CandidateFigures]) -> CandidateFigures:
    """The across-objects figures of a candidate from its per-object ones."""
    bad = [f"{f.group}: {f.reason}" for f in mine if not f.feasible]
    values = {name: _mean(getattr(f, name) for f in mine) for name in _VALUES}
    params = next((f.params for f in mine if f.params), {})
    points = sorted(i for f in mine for i in f.points)
    return CandidateFigures(
        candidate,
        ALL_OBJECTS,
        params,
        **values,
        feasible=not bad,
        reason="; ".join(bad),
        points=points,
    )


def non_dominated(values: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Mask of the rows of values (n, 2) that no other row dominates (both minimised).

    One sort by (first, second), then a sweep: a row is kept when its second value is the
    smallest of its first-value group and below every second value of smaller first values.
    Equal rows are kept together (neither dominates the other). O(n log n)."""
    values = np.asarray(values, dtype=float)
    n = values.shape[0]
    keep = np.zeros(n, dtype=bool)
    order = np.lexsort((values[:, 1], values[:, 0]))
    best = math.inf
    k = 0
    while k < n:
        x = values[order[k], 0]
        end = k
        while end < n and values[order[end], 0] == x:
            end += 1
        group_best = values[order[k], 1]
        if group_best < best:
            for j in range(k, end):
                if values[order[j], 1] == group_best:
                    keep[order[j]] = True
            best = group_best
        k = end
    return keep


def front(figures: list[CandidateFigures]) -> list[CandidateFigures]:
    """The feasible candidates on the Pareto front, by increasing tracking error."""
    feasible = [f for f in figures if f.feasible]
    if not feasible:
        return []
    values = np.array([[f.tracking_rms_m, f.mean_force_change_pct] for f in feasible], float)
    mask = non_dominated(values)
    kept = [f for f, m in zip(feasible, mask, strict=True) if m]
    return sorted(kept, key=lambda f: (f.tracking_rms_m, f.mean_force_change_pct, f.candidate))


def recommend(on_front: list[CandidateFigures]) -> CandidateFigures | None:
    """The knee of a front (module docstring), None for an empty front."""
    if not on_front:
        return None
    values = np.array([[f.tracking_rms_m, f.mean_force_change_pct] for f in on_front], float)
    low, high = values.min(axis=0), values.max(axis=0)
    span = np.where(high > low, high - low, 1.0)
    distance = np.hypot(*((values - low) / span).T)
    best = min(range(len(on_front)), key=lambda i: (distance[i], on_front[i].candidate))
    return on_front[best]
