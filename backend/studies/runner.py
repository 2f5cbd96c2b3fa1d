"""Running a study to its end: plan its points, run them on Dask, store each as it finishes.

The runner is the only thing that executes a study, for the service and for `antrum study`
alike; the service starts it as a process of its own (`python -m backend.studies.runner`, at
nice STUDY_NICE, its LocalCluster inheriting that), never in the rig's worker or the server's
event loop. It is restartable at any moment: every point is a row planned before it runs, and
a runner started on a study with pending points runs exactly those.

1. Plan: the baselines (one per scenario) and, for a grid or random search, every candidate
   point, each a RunConfig resolved with the study's stored defaults and the stored
   calibrations and rig profiles.
2. Run the pending baselines, then the candidates, scored at their baseline's threshold; an
   adaptive search asks NSGA-II a generation at a time and tells it each generation's figures.
3. Mark the study completed (or failed, with the reason). Stopped (a signal, the parent gone,
   the study stopped), it leaves the study as it stands: pending points stay pending.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
from collections.abc import Callable
from typing import Any

from sqlalchemy import Engine
from sqlmodel import Session

from backend.db.engine import make_engine
from backend.db.models import utc_now
from backend.db.study_models import StudyPoint
from backend.runconfig.resolve import ServiceDefaults
from backend.runs.admission import DatabaseLookups
from backend.studies import plan, store
from backend.studies.adaptive import NsgaSearch
from backend.studies.cluster import ClusterInfo, chunks, open_cluster, run_tasks
from backend.studies.execute import PointOutcome, PointTask, lower_priority
from backend.studies.pareto import ALL_OBJECTS, candidate_figures
from backend.studies.spec import StudySpec

log = logging.getLogger(__name__)
Progress = Callable[[int, int], None]


class StudyRunner:
    """Runs one stored study (module docstring). on_progress(done, total) once it is planned
    (a resumed study's points already done count) and after every task; should_stop() is asked
    every second."""

    def __init__(
        self,
        engine: Engine,
        study_id: int,
        *,
        scheduler: str | None = None,
        workers: int = 2,
        on_progress: Progress | None = None,
        should_stop: Callable[[], bool] = lambda: False,
    ) -> None:
        self.engine = engine
        self.study_id = study_id
        self.scheduler = scheduler
        self.workers = workers
        self.on_progress = on_progress
        self.should_stop = should_stop
        self.stopped = False
        with Session(engine) as session:
            study = store.get_study(session, study_id=study_id)
            if study is None:
                raise ValueError(f"no study with id {study_id}")
            self.spec = StudySpec.model_validate(study.spec)
            self.defaults = ServiceDefaults(**(study.defaults or {}))
        self.scenarios = plan.scenarios(self.spec)
        self.objects = [s.object for s in self.scenarios]
        self.baselines: dict[int, store.Baseline] = {}
        self.n_workers = workers

    # -- the study ------------------------------------------------------------------------

    def run(self) -> str:
        """Run the study to its end; returns its status ("completed", "failed", or the one it
        had when stopped)."""
        now = utc_now()
        with Session(self.engine) as session:
            study = store.get_study(session, study_id=self.study_id)
            assert study is not None
            started = study.started_at or now
            store.update_study(
                session, study_id=self.study_id, status="running", started_at=started
            )
        try:
            self._plan()
            with self.engine.connect() as conn:
                self._report(store.count_done(conn, study_id=self.study_id))
            with open_cluster(self.scheduler, self.workers) as (client, info):
                self._ran_on(info)
                self._run_baselines(client)
                if self.spec.search.kind == "optuna":
                    self._adaptive(client)
                else:
                    self._run(client, self._pending(candidates=True))
        except Exception as exc:
            log.exception("study %s failed", self.study_id)
            self._end("failed", f"{type(exc).__name__}: {exc}")
            return "failed"
        if self.stopped:
            with Session(self.engine) as session:
                study = store.get_study(session, study_id=self.study_id)
                return study.status if study is not None else "stopped"
        self._end("completed", "")
        return "completed"

    def _ran_on(self, info: ClusterInfo) -> None:
        self.n_workers = info.n_workers
        with Session(self.engine) as session:
            store.update_study(session, study_id=self.study_id, cluster=info.label[:300])

    def _end(self, status: str, reason: str) -> None:
        with Session(self.engine) as session:
            store.update_study(
                session,
                study_id=self.study_id,
                status=status,
                reason=reason[:2000],
                ended_at=utc_now(),
            )

    # -- planning -------------------------------------------------------------------------

    def _rows(self, candidates: list[tuple[int, dict[str, float] | None, int | None]]) -> list[Any]:
        """Planned rows: (candidate, params, generation) in every scenario; candidate -1 is
        the scenarios' baselines."""
        rows = []
        with Session(self.engine) as session:
            lookups = plan.CachedLookups(DatabaseLookups(session))
            for c, params, generation in candidates:
                for s in self.scenarios:
                    config = plan.point_config(self.spec, s, params, self.defaults, lookups)
                    refusal = plan.admittance_refusal(config)
                    refused = {} if refusal is None else {"status": "refused", "reason": refusal}
                    baseline = c < 0
                    index = s.index if baseline else plan.candidate_index(self.spec, c, s.index)
                    rows.append(
                        {
                            "point_index": index,
                            "candidate": None if baseline else c,
                            "scenario": s.index,
                            "generation": generation,
                            "params": params,
                            "config": config.to_dict(),
                            **refused,
                        }
                    )
        return rows

    def _insert(self, rows: list[dict[str, Any]]) -> None:
        with self.engine.begin() as conn:
            store.insert_points(conn, study_id=self.study_id, rows=rows)

    def _plan(self) -> None:
        self._insert(self._rows([(-1, None, None)]))
        if self.spec.search.kind == "grid":
            grid = plan.grid_candidates(self.spec.space)
            self._insert(self._rows([(c, p, None) for c, p in enumerate(grid)]))
        elif self.spec.search.kind == "random":
            n, seed = self.spec.n_candidates, self.spec.search.seed
            drawn = plan.random_candidates(self.spec.space, n, seed)
            self._insert(self._rows([(c, p, None) for c, p in enumerate(drawn)]))

    # -- execution ------------------------------------------------------------------------

    def _points(self, **filters: Any) -> list[StudyPoint]:
        with Session(self.engine) as session:
            return store.points(session, study_id=self.study_id, **filters)

    def _pending(self, *, candidates: bool, only: set[int] | None = None) -> list[PointTask]:
        rows = self._points(status="pending")
        out = []
        for row in rows:
            if (row.candidate is not None) != candidates:
                continue
            if only is not None and row.candidate not in only:
                continue
            base = self.baselines.get(row.scenario)
            threshold = None if row.candidate is None or base is None else base[2]
            out.append(PointTask(row.point_index, row.config or {}, threshold))
        return out

    def _run(self, client: Any, tasks: list[PointTask]) -> None:
        if not tasks or self.stopped:
            return
        pieces = chunks(tasks, self.spec.search.batch_points, self.n_workers)
        finished = run_tasks(client, pieces, self._store, self._stop_now, f"study-{self.study_id}")
        self.stopped = self.stopped or not finished

    def _stop_now(self) -> bool:
        self.stopped = self.stopped or self.should_stop()
        return self.stopped

    def _store(self, outcomes: list[PointOutcome]) -> None:
        with self.engine.begin() as conn:
            pairs = [(o, self._baseline_of(o.index)) for o in outcomes]
            store.record_outcomes(conn, study_id=self.study_id, outcomes=pairs)
            done = store.count_done(conn, study_id=self.study_id)
        self._report(done)

    def _report(self, done: int) -> None:
        """on_progress(points finished, points in the study), if anyone listens (outside any
        transaction: a slow terminal holds no lock)."""
        if self.on_progress is not None:
            self.on_progress(done, self.spec.n_points)

    def _baseline_of(self, index: int) -> store.Baseline | None:
        """The baseline figures a point is compared with (None for a baseline itself)."""
        n = self.spec.n_scenarios
        return self.baselines.get(index % n) if index >= n else None

    def _run_baselines(self, client: Any) -> None:
        self._run(client, self._pending(candidates=False))
        for row in self._points():
            if row.candidate is None and row.status == "done":
                assert row.mean_force_n is not None and row.peak_force_n is not None
                threshold = row.force_threshold_n or 0.0
                self.baselines[row.scenario] = (row.mean_force_n, row.peak_force_n, threshold)

    # -- adaptive search ------------------------------------------------------------------

    def _objectives(self, candidates: set[int]) -> dict[int, tuple[float, float] | None]:
        rows = [r for r in self._points() if r.candidate in candidates]
        figures = candidate_figures(rows, self.objects)[ALL_OBJECTS]
        return {
            f.candidate: (f.mean_force_change_pct, f.tracking_rms_m)  # type: ignore[misc]
            if f.feasible
            else None
            for f in figures
        }

    def _adaptive(self, client: Any) -> None:
        spec = self.spec
        search = NsgaSearch(spec.space, spec.search.seed, spec.search.population)
        asked: dict[int, tuple[dict[str, Any], int | None]] = {}
        for row in self._points():
            if row.candidate is not None:
                asked[row.candidate] = (row.params or {}, row.generation)
        self._generation(client, search, asked)  # what an earlier runner asked and left
        while len(asked) < spec.n_candidates and not self.stopped:
            size = min(spec.search.population, spec.n_candidates - len(asked))
            new = search.ask(list(range(len(asked), len(asked) + size)))
            self._insert(self._rows([(c, p, g) for c, p, g in new]))
            fresh: dict[int, tuple[dict[str, Any], int | None]] = {c: (p, g) for c, p, g in new}
            asked |= fresh
            self._generation(client, search, fresh)

    def _generation(
        self,
        client: Any,
        search: NsgaSearch,
        candidates: dict[int, tuple[dict[str, Any], int | None]],
    ) -> None:
        """Run what is pending of these candidates, then tell the search their figures."""
        if not candidates:
            return
        self._run(client, self._pending(candidates=True, only=set(candidates)))
        if self.stopped:
            return
        objectives = self._objectives(set(candidates))
        for c in sorted(candidates):
            params, generation = candidates[c]
            search.tell(c, params, generation, objectives.get(c))


def _parent_gone(parent: int) -> Callable[[], bool]:
    return lambda: os.getppid() != parent


def main(argv: list[str] | None = None) -> int:
    """`python -m backend.studies.runner --database-url URL --study ID` (the service's)."""
    parser = argparse.ArgumentParser(description="run one stored study to its end")
    parser.add_argument("--database-url", required=True)
    parser.add_argument("--study", type=int, required=True)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--parent", type=int, default=None, help="stop when this pid is gone")
    args = parser.parse_args(argv)
    lower_priority()  # before any thread or process: they all inherit it
    logging.basicConfig(level=logging.WARNING, format="study runner: %(message)s")
    logging.getLogger("distributed").setLevel(logging.WARNING)
    stop = {"signal": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(signal=True))
    parent = _parent_gone(args.parent) if args.parent else (lambda: False)
    engine = make_engine(args.database_url)
    runner = StudyRunner(
        engine,
        args.study,
        scheduler=args.scheduler,
        workers=args.workers,
        should_stop=lambda: stop["signal"] or parent(),
    )
    status = runner.run()
    engine.dispose()
    return 0 if status in ("completed", "stopped", "running") else 1


if __name__ == "__main__":
    sys.exit(main())
