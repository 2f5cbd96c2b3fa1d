"""How long a study will take on this service's cluster, and how much it stores: what a lab
user sees before it starts (POST /api/studies?dry_run=true, and `estimate` on every study), and
what refuses a study larger than the service runs in its stated time (ANTRUM_STUDY_MAX_S).

A point's computing time is that of the batched loop (loop.batch_loop) on this machine,
measured with bench/bench_studies.py's batches (200 points over both gels, CPU time of the
computing thread, the best of two, load average about 4):

    rate      point-steps / CPU-s    simulated s / CPU-s
    18 Hz      43,500 (60 s points)    2,420
    50 Hz      87,000 (30 s)           1,740
    100 Hz    123,300 (20 s)           1,230
    250 Hz    174,300 (20 s)             700

Neither figure alone is the cost: every control step solves the controller (STEP_CPU_S) and
every simulated second integrates the rig in 1 ms substeps (SIM_CPU_S); the two-term fit is
within 15 % of each row. Points that cannot be batched (actuator effects, a batch that fails)
run alone, about 20x slower: the estimate is of a study whose points batch. Planning is serial
in the runner before the first point runs: PLAN_S a point (resolving its RunConfig and storing
it, STORED_BYTES a point in the database).

The estimate is the time on an otherwise idle machine. Whole studies through StudyRunner on 2
workers, while other work shared this machine's 2 cores (load average 3 to 6): 2002 points of
60 s at 18 Hz took 38.7 and 72.6 s (estimate 35 s; their CPU time 50 and 62 s, the model's 56);
1002 points of 280 s took 107 and 143 s (estimate 72 s; CPU 134 and 137 s, the model's 131).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, computed_field

from backend.studies.spec import StudySpec

#: CPU seconds of the batched loop per point and control step (the controller's share).
STEP_CPU_S = 4.2e-6
#: CPU seconds per point and simulated second (the rig's 1000 substeps of 1 ms).
SIM_CPU_S = 3.9e-4
#: Seconds to plan and store one point (1.2 ms measured for 500 points of 25 s at 18 Hz).
PLAN_S = 1.2e-3
#: Database bytes of one planned point (205 MB for a study of 99,002 points: its RunConfig).
STORED_BYTES = 2100
#: A LocalCluster's start-up with TLS, and the first task's imports (s).
START_S = 5.0
#: Most a study the service takes adds to the database (bytes): 50 MB, about 24,000 points
#: (a study's every GET summarises its points; planning them takes PLAN_S each, ~30 s).
MAX_STORED_BYTES = 50_000_000


class StudyEstimate(BaseModel):
    """A study's size and expected run time (s) on `workers` workers of this machine's speed,
    what it will add to the database (bytes), and the most the service takes of each."""

    model_config = ConfigDict(frozen=True)
    n_points: int
    n_scenarios: int
    n_candidates: int
    steps_per_point: int
    total_steps: int
    simulated_s: float
    workers: int
    expected_s: float
    stored_bytes: int
    max_s: float
    max_stored_bytes: int = MAX_STORED_BYTES

    @computed_field  # type: ignore[prop-decorator]
    @property
    def fits(self) -> bool:
        """Whether the service takes it: expected_s <= max_s, stored_bytes <= max_stored_bytes."""
        return self.expected_s <= self.max_s and self.stored_bytes <= self.max_stored_bytes

    def words(self) -> str:
        """'99001 points x 5040 steps = 499 M control steps, about 1.8 h on 2 workers'."""
        return (
            f"{self.n_points} points x {self.steps_per_point} steps = "
            f"{_count(self.total_steps)} control steps, about {_duration(self.expected_s)} on "
            f"{self.workers} worker{'' if self.workers == 1 else 's'}"
        )


def estimate(spec: StudySpec, *, workers: int, max_s: float) -> StudyEstimate:
    """The estimate of `spec` (module docstring) on `workers` workers."""
    base = spec.base
    steps = round(base.duration_s * base.rate_hz)
    points = spec.n_points
    compute_s = points * (steps * STEP_CPU_S + base.duration_s * SIM_CPU_S)
    return StudyEstimate(
        n_points=points,
        n_scenarios=spec.n_scenarios,
        n_candidates=spec.n_candidates,
        steps_per_point=steps,
        total_steps=points * steps,
        simulated_s=points * base.duration_s,
        workers=workers,
        expected_s=START_S + points * PLAN_S + compute_s / workers,
        stored_bytes=points * STORED_BYTES,
        max_s=max_s,
    )


def check_size(spec: StudySpec, *, workers: int, max_s: float) -> StudyEstimate:
    """The estimate; ValueError naming the field that sets the study's size (its candidates:
    `space`, or `search.n_candidates` for a drawn search) when it is expected to take longer
    than max_s or would store more than MAX_STORED_BYTES, with the estimate and what to change."""
    found = estimate(spec, workers=workers, max_s=max_s)
    if found.fits:
        return found
    over, change = [], "fewer candidates, objects, modes, seeds or variations"
    if found.expected_s > max_s:
        over.append(f"longer than the {_duration(max_s)} this service runs a study in "
                    "(ANTRUM_STUDY_MAX_S)")  # fmt: skip
        change += ", or a shorter base.duration_s or lower base.rate_hz"
    if found.stored_bytes > MAX_STORED_BYTES:
        over.append(f"more than the {MAX_STORED_BYTES / 1e6:.0f} MB a study may store")
    field = "space" if spec.search.kind == "grid" else "search.n_candidates"
    raise ValueError(
        f"{field}: the study is {found.words()}, and its points take about "
        f"{found.stored_bytes / 1e6:.0f} MB in the database: {' and '.join(over)}; {change}"
    )


def _count(n: int) -> str:
    return f"{n / 1e6:.3g} M" if n >= 1_000_000 else str(n)


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
