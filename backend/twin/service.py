"""A stored run's twin: its data read here, simulated and scored in the twin process.

GET /api/runs/{id}/twin?profile=… comes here: the run's RunConfig, live changes and samples
are read from the database (one heavy read), the profile's models looked up, and the twin's
simulation and scores run in the twin process (backend.twin.process.pool). Results are kept for the
last CACHE_SIZE (run, profile) pairs: a stored run and a stored profile never change, and a
deleted profile drops its entries.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

from sqlalchemy import Engine
from sqlmodel import Session

from backend.db import crud
from backend.runconfig.build import loop_bellow
from backend.runconfig.model import RunConfig
from backend.runs.replay import plan_replay
from backend.storage import run_samples
from backend.storage.read_slots import heavy_read
from backend.twin.process.pool import TwinPool
from backend.twin.process.tasks import twin_task

CACHE_SIZE = 16
#: Longest a request waits for a twin (a 6 h run at 18 Hz simulates in about a minute here).
TWIN_TIMEOUT_S = 300.0


class TwinError(ValueError):
    """A twin that cannot be made, with the HTTP status to answer."""

    def __init__(self, message: str, status_code: int = 422) -> None:
        super().__init__(message)
        self.status_code = status_code


def pressure_measured(session: Session, run_id: int, config: RunConfig) -> bool:
    """Whether the run's rig measured pressure: what its `start` event says (the worker writes
    it), else what its configuration implies (a simulated rig's option; a serial rig is not
    assumed to)."""
    for event in crud.list_events(session, run_id=run_id):
        if event.kind == "start" and event.data and "pressure_measured" in event.data:
            return bool(event.data["pressure_measured"])
    return config.rig == "sim" and config.simulation.options.measure_pressure


class TwinService:
    def __init__(self, engine: Engine, pool: TwinPool) -> None:
        self.engine = engine
        self.pool = pool
        self._cache: OrderedDict[tuple[int, int | None], dict[str, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def forget_profile(self, profile_id: int) -> None:
        with self._lock:
            for key in [k for k in self._cache if k[1] == profile_id]:
                del self._cache[key]

    def forget_run(self, run_id: int) -> None:
        with self._lock:
            for key in [k for k in self._cache if k[0] == run_id]:
                del self._cache[key]

    def overlay(self, run_id: int, profile_id: int | None) -> dict[str, Any]:
        """The run's twin on `profile_id` (None: what backend.twin.process.config says it plays)
        and its scores; TwinError (404/409/422) when it cannot be made."""
        key = (run_id, profile_id)
        with self._lock:
            if key in self._cache:
                self._cache.move_to_end(key)
                return self._cache[key]
        args = self._inputs(run_id, profile_id)
        job = self.pool.submit("twin", twin_task, *args)
        if not job.done.wait(TWIN_TIMEOUT_S):
            raise TwinError(f"the twin of run {run_id} took longer than {TWIN_TIMEOUT_S:g} s", 503)
        if job.state != "done":  # the process died: retry; else the run's own reason
            status = 503 if "died" in str(job.error) else 422
            raise TwinError(f"the twin of run {run_id} could not be simulated: {job.error}", status)
        result: dict[str, Any] = {"run_id": run_id, **job.result}
        with self._lock:
            self._cache[key] = result
            while len(self._cache) > CACHE_SIZE:
                self._cache.popitem(last=False)
        return result

    def _inputs(self, run_id: int, profile_id: int | None) -> tuple[Any, ...]:
        with heavy_read(), Session(self.engine) as session:
            try:
                plan = plan_replay(session, run_id)
            except LookupError as exc:
                raise TwinError(str(exc), 404) from None
            except ValueError as exc:
                raise TwinError(str(exc), getattr(exc, "status_code", 422)) from None
            models = None
            if profile_id is not None:
                models = crud.profile_models(
                    session, profile_id=profile_id, design=loop_bellow(plan.source)
                )
                if models is None:
                    raise TwinError(f"rig profile {profile_id} not found", 404)
            steps, t_s, fields = run_samples.read_samples(session.connection(), run_id=run_id)
            measured = {name: fields[name] for name in ("disp_m", "force_n", "pressure_pa")}
            measured_p = pressure_measured(session, run_id, plan.source)
        return (
            plan.source.to_dict(),
            plan.timeline,
            plan.steps,
            profile_id,
            models,
            steps,
            t_s,
            measured,
            measured_p,
        )
