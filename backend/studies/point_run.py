"""A study point as a full run, on demand: simulated again from its RunConfig, stored as a run.

A study keeps figures, not recordings (2,000 points of 60 s would be about 60 MB of samples that
nobody looks at). The simulated rig is deterministic (a seed, no wall clock), so the point run
again alone is the point itself (a batched point equals its single run to 1e-9,
tests/unit/loop/test_batch_loop.py); storing it once, when someone opens it, costs a second
of one core and gives the run page everything: samples, metrics, configuration. The point keeps
the run's id, so it is simulated only once.

The simulation runs in a process of its own at the study's niceness (never in the server's
process, never in the rig's worker); the run is then stored like any other run (samples in
blocks, metrics from the stored samples, status completed or aborted with the reason).
"""

from __future__ import annotations

import multiprocessing
import threading
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Engine
from sqlmodel import Session

from backend.db import crud
from backend.db.models import Run, utc_now
from backend.process_pool import stop_pool
from backend.runconfig.build import loop_settings, simulated_rig
from backend.runconfig.model import RunConfig
from backend.runs.admission import software_version
from backend.runs.run_end import store_end
from backend.storage import run_samples
from backend.storage.write_ops import EndOp
from backend.studies import plan, store
from backend.studies.execute import lower_priority
from backend.studies.spec import StudySpec
from hardware.errors import SafetyLimitError
from loop.closed_loop import SAMPLE_FIELDS, ClosedLoop, Recording, Sample

_EXECUTOR: ProcessPoolExecutor | None = None
#: One point made into a run at a time (two clicks on one point make one run).
_LOCK = threading.Lock()


def simulate(config: dict[str, Any]) -> tuple[NDArray[np.float64], str]:
    """The point's packed samples (steps, t_s then each field per bellow) and, if its force
    passed the limit, why it stopped (its single run, step by step)."""
    lower_priority()
    run_config = RunConfig.from_dict(config)
    rig = simulated_rig(run_config)
    loop = ClosedLoop(rig, loop_settings(run_config))
    samples: list[Sample] = []
    aborted = ""
    try:
        while not loop.done:
            samples.append(loop.step())
    except SafetyLimitError as exc:
        aborted = str(exc)
    finally:
        rig.vent()
    recording = Recording.from_samples(samples)
    if not samples:
        return np.empty((0, 1 + 5 * len(SAMPLE_FIELDS))), aborted
    batch = np.column_stack([recording.t_s, *(recording[name] for name in SAMPLE_FIELDS)])
    return batch, aborted


def _executor() -> ProcessPoolExecutor:
    global _EXECUTOR
    if _EXECUTOR is None:
        context = multiprocessing.get_context("spawn")
        _EXECUTOR = ProcessPoolExecutor(max_workers=1, mp_context=context)
    return _EXECUTOR


def shutdown() -> None:
    """End the point runs' process and free its pool's semaphores (backend.process_pool)."""
    global _EXECUTOR
    if _EXECUTOR is not None:
        stop_pool(_EXECUTOR)
        _EXECUTOR = None


def point_name(session: Session, study_id: int, candidate: int | None, scenario: int) -> str:
    """A point's run named as the Studies tab numbers it: by its candidate (or the baseline)
    and its scenario, "study 1 candidate 3 · gelatin-round, custom, base, seed 1"."""
    study = store.get_study(session, study_id=study_id)
    kind = "baseline" if candidate is None else f"candidate {candidate}"
    where = ""
    if study is not None and study.spec is not None:
        s = plan.scenarios(StudySpec.model_validate(study.spec))[scenario]
        where = f" · {s.object}, {s.mode}, {s.variation_label}, seed {s.seed}"
    return f"study {study_id} {kind}{where}"[:200]


def point_run(engine: Engine, study_id: int, point_index: int) -> int:
    """The id of the point's run, simulating and storing it the first time (LookupError for an
    unknown point, ValueError for one that has not run: unstable, refused, failed, pending)."""
    with _LOCK:
        return _point_run(engine, study_id, point_index)


def _point_run(engine: Engine, study_id: int, point_index: int) -> int:
    with Session(engine) as session:
        point = store.get_point(session, study_id=study_id, point_index=point_index)
        if point is None:
            raise LookupError(f"study {study_id} has no point {point_index}")
        if point.run_id is not None and crud.get_run(session, run_id=point.run_id) is not None:
            return point.run_id
        if point.status not in ("done", "aborted"):
            raise ValueError(f"point {point_index} is {point.status}: it has no run to show")
        config = dict(point.config or {})
        name = point_name(session, study_id, point.candidate, point.scenario)
    batch, aborted = _executor().submit(simulate, config).result()
    run_config = RunConfig.from_dict(config)
    with Session(engine) as session:
        row = Run(
            name=name,
            notes=f"{name} (point {point_index} of GET /api/studies/{study_id}/points), simulated "
            "again from the point's configuration",
            object=run_config.object_name,
            mode=run_config.mode,
            status="running",
            config=config,
            software_version=software_version(),
            started_at=utc_now(),
        )
        run = crud.create_run(session, run=row)
        assert run.id is not None
        run_id = run.id
        if len(batch):
            run_samples.insert_samples(
                session.connection(), run_id=run_id, start_step=0, batch=batch
            )
            session.commit()
        status = "aborted" if aborted else "completed"
        store_end(session, EndOp(run_id, status, aborted, len(batch)))
        point_row = store.get_point(session, study_id=study_id, point_index=point_index)
        if point_row is not None:
            point_row.run_id = run_id
            session.add(point_row)
            session.commit()
    return run_id
