"""Studies: start one (or see its estimate first), list them, progress and results, exports, a
point as a run, apply gains.

A study runs in a runner process of its own (backend.studies.service); these handlers only
read and write its rows and start or stop that process. A study is taken only if this service
runs it in ANTRUM_STUDY_MAX_S and it stores at most MAX_STORED_BYTES (backend.studies.estimate).
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy import Engine
from sqlmodel import Session

from backend.api.deps import EngineDep, LimitsDep, ManagerDep, SessionDep, SettingsDep
from backend.api.encoded_json import encoded_json
from backend.api.public import GainsSentPublic, PointRunPublic, StudiesPublic, StudyPublic
from backend.db.study_models import LIVE_STUDY_STATUSES, Study
from backend.runconfig.model import MAX_ID
from backend.runconfig.request import REQUEST, WHOLE
from backend.runs.admission import DatabaseLookups, check_gains, software_version
from backend.settings import Settings
from backend.storage.read_slots import run_heavy
from backend.storage.write_ops import EventOp
from backend.studies import export, plan, point_run, store
from backend.studies.estimate import StudyEstimate, check_size, estimate
from backend.studies.service import StudyBusyError, StudyService
from backend.studies.spec import MAX_POINTS, StudySpec
from backend.studies.summary import cached_summary, gains_of, summary_json
from backend.worker.messages import SetGains
from controller.laws.admittance import AdmittanceGains

router = APIRouter(prefix="/studies", tags=["studies"])
StudyId = Annotated[int, Path(ge=1, le=MAX_ID, description="a study's id")]
PointIndex = Annotated[int, Path(ge=0, le=MAX_ID, description="a point's index in its study")]


class ApplyGains(BaseModel):
    """Which candidate's gains go to the live run (None: the recommended one), ramped over
    ramp_s (None: the run's default)."""

    model_config = REQUEST
    candidate: Annotated[int, Field(ge=0, lt=MAX_POINTS), WHOLE] | None = Field(
        None, description="a candidate's index"
    )
    ramp_s: float | None = Field(None, ge=0, le=60)


def _studies(request: Request) -> StudyService:
    service: StudyService = request.app.state.studies
    return service


def _get(session: Session, study_id: int) -> Study:
    study = store.get_study(session, study_id=study_id)
    if study is None:
        raise HTTPException(404, detail=f"study {study_id} not found")
    return study


def _check_resolvable(session: Session, spec: StudySpec, limits: Any) -> None:
    """plan.check_plannable: a 422 now rather than a failed or empty study later."""
    try:
        plan.check_plannable(spec, limits.defaults, DatabaseLookups(session))
    except ValueError as exc:
        raise HTTPException(422, detail=str(exc)[:2000]) from exc


_DRY_RUN = (
    "true: check the study and answer its estimate (200), storing and starting nothing (a "
    "study already running does not matter)"
)
_ESTIMATE_DOC: dict[int | str, dict[str, Any]] = {
    200: {"model": StudyEstimate, "description": "the estimate of a dry run"}
}


def _estimate(spec: StudySpec, settings: Settings) -> StudyEstimate:
    """The study's estimate on this service's cluster; 422 when it is too large to take."""
    try:
        return check_size(spec, workers=settings.study_workers, max_s=settings.study_max_s)
    except ValueError as exc:
        raise HTTPException(422, detail=str(exc)) from exc


@router.post("", status_code=201, response_model=StudyPublic, responses=_ESTIMATE_DOC)
def create_study(
    body: StudySpec,
    request: Request,
    session: SessionDep,
    limits: LimitsDep,
    settings: SettingsDep,
    dry_run: Annotated[bool, Query(description=_DRY_RUN)] = False,
) -> Any:
    """Start a study; its `estimate` says how many points and steps it runs and how long it
    is expected to take. A study this service would not finish in ANTRUM_STUDY_MAX_S is a 422
    that gives the estimate; dry_run=true answers the estimate and starts nothing."""
    service = _studies(request)
    if not dry_run:
        try:
            service.check_free()
        except StudyBusyError as exc:
            raise HTTPException(409, detail=str(exc)) from exc
    found = _estimate(body, settings)
    _check_resolvable(session, body, limits)
    if dry_run:
        return JSONResponse(found.model_dump(mode="json"), status_code=200)
    row = Study(
        name=body.name,
        spec=body.to_dict(),
        defaults=dataclasses.asdict(limits.defaults),
        n_points=body.n_points,
        owner="service",
        software_version=software_version(),
    )
    study = store.create_study(session, study=row)
    assert study.id is not None
    service.launch(study.id)
    return StudyPublic.model_validate(study).model_copy(update={"estimate": found})


@router.get("", response_model=StudiesPublic)
async def list_studies(
    engine: EngineDep,
    offset: int = Query(0, ge=0, le=2**31),
    limit: int = Query(100, ge=1, le=1000),
) -> Response:
    """Newest first, with the total count."""
    # read and encoded in a heavy-read turn, off the event loop (backend.api.encoded_json)
    return await run_heavy(_studies_answer, engine, offset, limit)


def _studies_answer(engine: Engine, offset: int, limit: int) -> Response:
    with Session(engine) as session:
        studies, count = store.list_studies(session, offset=offset, limit=limit)
        data = [StudyPublic.model_validate(s) for s in studies]
        return encoded_json({"data": data, "count": count})


@router.get("/{study_id}", response_model=StudyPublic)
async def read_study(study_id: StudyId, engine: EngineDep, settings: SettingsDep) -> Response:
    """The study with its estimate and summary: its progress counted afresh, its report (the
    fronts) at most a few seconds old while it runs (backend.studies.summary)."""
    return await run_heavy(_study_answer, engine, study_id, settings)


def _study_answer(engine: Engine, study_id: int, settings: Settings) -> Response:
    with Session(engine) as session:
        study = _get(session, study_id)
        public = StudyPublic.model_validate(study)
        spec = StudySpec.model_validate(study.spec)
        workers, max_s = settings.study_workers, settings.study_max_s
        public.estimate = estimate(spec, workers=workers, max_s=max_s)
        head = public.model_dump_json(exclude={"summary"}).encode()
        body = head[:-1] + b',"summary":' + summary_json(session, study) + b"}"
    return Response(body, media_type="application/json")


@router.get("/{study_id}/points", response_model=list[dict[str, Any]])
async def read_points(study_id: StudyId, engine: EngineDep) -> Response:
    """Every point, a row each (the columns of the CSV and Parquet exports)."""
    # up to 100,000 rows: read and encoded in a heavy-read turn, off the event loop
    return await run_heavy(_points_answer, engine, study_id, "json")


@router.get("/{study_id}/points.csv", response_class=Response)
async def points_csv(study_id: StudyId, engine: EngineDep) -> Response:
    return await run_heavy(_points_answer, engine, study_id, "csv")


@router.get("/{study_id}/points.parquet", response_class=Response)
async def points_parquet(study_id: StudyId, engine: EngineDep) -> Response:
    return await run_heavy(_points_answer, engine, study_id, "parquet")


def _points_answer(engine: Engine, study_id: int, form: str) -> Response:
    """The study's points as JSON rows, a CSV or a Parquet file."""
    with Session(engine) as session:
        spec = StudySpec.model_validate(_get(session, study_id).spec)
        points = store.points(session, study_id=study_id, configs=False)
        if form == "json":
            return encoded_json(export.rows(spec, points))
        name = {"Content-Disposition": f'attachment; filename="study-{study_id}-points.{form}"'}
        if form == "csv":
            return Response(export.to_csv(spec, points), media_type="text/csv", headers=name)
        data = export.to_parquet(spec, points)
        return Response(data, media_type="application/vnd.apache.parquet", headers=name)


@router.post("/{study_id}/stop", response_model=StudyPublic)
def stop_study(study_id: StudyId, request: Request, session: SessionDep) -> StudyPublic:
    """Stop a running study: its runner ends, its pending points stay pending."""
    study = _get(session, study_id)
    if study.status not in LIVE_STUDY_STATUSES:
        raise HTTPException(409, detail=f"study {study_id} is {study.status}, not running")
    _studies(request).stop(study_id)
    session.expire_all()
    if _get(session, study_id).status in LIVE_STUDY_STATUSES:
        store.update_study(
            session, study_id=study_id, status="stopped", reason="stopped by a request"
        )
    session.expire_all()
    return StudyPublic.model_validate(_get(session, study_id))


@router.delete("/{study_id}", status_code=204)
def delete_study(study_id: StudyId, request: Request, session: SessionDep) -> Response:
    """Delete a study and its points (runs made from its points are kept)."""
    study = _get(session, study_id)
    if study.status in LIVE_STUDY_STATUSES and study_id in _studies(request).running():
        raise HTTPException(409, detail=f"study {study_id} is running: stop it first")
    store.delete_study(session, study_id=study_id)
    return Response(status_code=204)


@router.post("/{study_id}/points/{point_index}/run", response_model=PointRunPublic)
async def point_as_run(
    study_id: StudyId, point_index: PointIndex, request: Request
) -> PointRunPublic:
    """The point as a full run (simulated again and stored the first time): {"run_id"}."""
    engine = request.app.state.engine
    try:
        run_id = await run_in_threadpool(point_run.point_run, engine, study_id, point_index)
    except LookupError as exc:
        raise HTTPException(404, detail=str(exc)) from exc
    except ValueError as exc:
        raise HTTPException(409, detail=str(exc)) from exc
    return PointRunPublic(study_id=study_id, point_index=point_index, run_id=run_id)


@router.post("/{study_id}/apply", response_model=GainsSentPublic)
def apply_gains(
    study_id: StudyId, body: ApplyGains, session: SessionDep, manager: ManagerDep
) -> GainsSentPublic:
    """A candidate's gains (default: the recommended one) to the live run, ramped in and
    recorded as events; 409 when no run is live (the page then keeps them for the next run)."""
    study = _get(session, study_id)
    spec = StudySpec.model_validate(study.spec)
    summary = cached_summary(session, study)
    candidate = body.candidate
    if candidate is None:
        if summary["recommended"] is None:
            raise HTTPException(409, detail=f"study {study_id} has no recommended gains yet")
        candidate = int(summary["recommended"]["candidate"])
    params = _params_of(session, study_id, candidate)
    gains: dict[str, Any] = gains_of(spec, params)
    live = manager.live
    if live is None or live.ended:
        raise HTTPException(
            409, detail=f"no run is live: start one with these gains ({gains}) or apply them then"
        )
    try:
        check_gains(AdmittanceGains(**gains), live.rate_hz)
    except ValueError as exc:
        raise HTTPException(422, detail=f"admittance: {exc}") from exc
    manager.set_gains(SetGains(live.run_id, **gains, ramp_s=body.ramp_s))
    message = f"gains of study {study_id} candidate {candidate} applied"
    data = {"study_id": study_id, "candidate": candidate, **gains}
    op = EventOp(t_s=live.run_time_s, kind="study", message=message, run_id=live.run_id, data=data)
    manager.writer.put(op)
    return GainsSentPublic(run_id=live.run_id, study_id=study_id, candidate=candidate, gains=gains)


def _params_of(session: Session, study_id: int, candidate: int) -> dict[str, Any]:
    spec = StudySpec.model_validate(_get(session, study_id).spec)
    point = None
    if candidate < spec.n_candidates:
        index = plan.candidate_index(spec, candidate, 0)
        point = store.get_point(session, study_id=study_id, point_index=index)
    if point is None:
        raise HTTPException(404, detail=f"study {study_id} has no candidate {candidate}")
    return dict(point.params or {})
