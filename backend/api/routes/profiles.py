"""Rig profiles: identify one from a run (a job in the twin process), list, read, compare,
delete; and the jobs' progress."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Query, Response
from pydantic import Field

from backend.api.deps import EngineDep, ProfileId, SessionDep, TwinDep
from backend.api.public import JobPublic, RigProfilePublic
from backend.api.schemas import ProfileCreate
from backend.db import crud
from backend.db.models import RigProfile
from backend.runconfig.model import MAX_ID
from backend.twin.profiles import ProfileError, compare_profiles, start_identification

router = APIRouter(tags=["profiles"])
MAX_COMPARED = 12


@router.post("/profiles", status_code=202, response_model=JobPublic)
def create_profile(body: ProfileCreate, engine: EngineDep, twin: TwinDep) -> dict[str, Any]:
    """Identify run `run_id` as a rig profile. Answers at once with the job; follow it at
    GET /api/jobs/{id} (progress per bellow); its result names the new profile."""
    try:
        job = start_identification(
            engine, twin.pool, run_id=body.run_id, name=body.name, notes=body.notes
        )
    except ProfileError as exc:
        raise HTTPException(exc.status_code, detail=str(exc)) from exc
    return job.public()


@router.get("/profiles", response_model=list[RigProfilePublic])
def list_profiles(session: SessionDep, twin: TwinDep) -> list[RigProfile]:
    """Every profile, oldest first. Also starts the twin process if it is not running yet:
    the page lists profiles before it asks for a twin or an identification."""
    twin.pool.warm_up()
    return crud.list_profiles(session)


@router.get("/profiles/compare")
def compare(
    session: SessionDep,
    ids: Annotated[
        list[Annotated[int, Field(ge=1, le=MAX_ID)]],
        Query(min_length=1, max_length=MAX_COMPARED, description="rig profiles' ids"),
    ],
) -> dict[str, Any]:
    """The parameter table of the profiles `ids` (?ids=1&ids=2): per bellow and parameter each
    one's value (SI), source and 95 % half-width, and their spread."""
    found = []
    for profile_id in ids:
        profile = crud.get_profile(session, profile_id=profile_id)
        if profile is None:
            raise HTTPException(404, detail=f"rig profile {profile_id} not found")
        found.append(profile)
    return compare_profiles(found)


@router.get("/profiles/{profile_id}", response_model=RigProfilePublic)
def read_profile(profile_id: ProfileId, session: SessionDep) -> RigProfile:
    profile = crud.get_profile(session, profile_id=profile_id)
    if profile is None:
        raise HTTPException(404, detail=f"rig profile {profile_id} not found")
    return profile


@router.delete("/profiles/{profile_id}", status_code=204)
def delete_profile(profile_id: ProfileId, session: SessionDep, twin: TwinDep) -> Response:
    """Delete a profile. Runs that used it keep working: their RunConfig holds its models."""
    if not crud.delete_profile(session, profile_id=profile_id):
        raise HTTPException(404, detail=f"rig profile {profile_id} not found")
    twin.forget_profile(profile_id)
    return Response(status_code=204)


JobId = Annotated[str, Path(pattern="^[0-9a-f]{12}$", description="a job's id")]


@router.get("/jobs/{job_id}", response_model=JobPublic)
def read_job(job_id: JobId, twin: TwinDep) -> dict[str, Any]:
    """A twin-process job: state (queued, running, done, failed), progress 0..1, its message,
    its error, and its result once done."""
    job = twin.pool.jobs.get(job_id)
    if job is None:
        raise HTTPException(404, detail=f"job {job_id} not found (jobs are kept until restart)")
    return job.public()
