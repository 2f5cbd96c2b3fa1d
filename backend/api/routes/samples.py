"""A run's samples: JSON with a time range and decimation, or the whole run as streamed CSV.

CSV columns: `step,t_s`, then `<field>_<bellow>` for every SAMPLE_FIELDS name and bellow 0..4,
in SI units: the columns of `antrum simulate --csv` without its `run` column.
"""

from __future__ import annotations

from collections.abc import Iterator

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import StreamingResponse
from sqlalchemy import Engine

from backend.api.deps import EngineDep, SessionDep
from backend.api.schemas import SamplesPublic
from backend.db import crud
from hardware.closed_loop import SAMPLE_FIELDS

router = APIRouter(prefix="/runs", tags=["samples"])

CSV_HEADER = ["step", "t_s"] + [f"{f}_{i}" for f in SAMPLE_FIELDS for i in range(5)]
_ROW_FORMAT = "%d,%.6f," + ",".join(["%.9g"] * (len(SAMPLE_FIELDS) * 5)) + "\n"


@router.get("/{run_id}/samples", response_model=SamplesPublic)
def read_samples(
    run_id: int,
    session: SessionDep,
    t0: float | None = Query(None, ge=0, description="first time (s)"),
    t1: float | None = Query(None, ge=0, description="last time (s)"),
    every: int = Query(1, ge=1, le=100_000, description="keep steps with step % every == 0"),
) -> SamplesPublic:
    if crud.get_run(session, run_id=run_id) is None:
        raise HTTPException(404, detail=f"run {run_id} not found")
    if t0 is not None and t1 is not None and t1 < t0:
        raise HTTPException(422, detail=f"t1: must be >= t0 ({t0}), got {t1}")
    steps, t_s, fields = crud.read_samples(
        session.connection(), run_id=run_id, t0=t0, t1=t1, every=every
    )
    return SamplesPublic(
        run_id=run_id,
        n=len(steps),
        every=every,
        step=steps.tolist(),
        t_s=t_s.tolist(),
        **{name: fields[name].tolist() for name in SAMPLE_FIELDS},
    )


def csv_lines(engine: Engine, run_id: int) -> Iterator[str]:
    """The CSV text in pieces of a few thousand rows, read from the database chunk by chunk."""
    yield ",".join(CSV_HEADER) + "\n"
    for chunk in crud.iter_sample_chunks(engine, run_id=run_id):
        yield "".join(_ROW_FORMAT % tuple(row) for row in chunk.tolist())


@router.get("/{run_id}/samples.csv")
def read_samples_csv(run_id: int, session: SessionDep, engine: EngineDep) -> StreamingResponse:
    if crud.get_run(session, run_id=run_id) is None:
        raise HTTPException(404, detail=f"run {run_id} not found")
    return StreamingResponse(
        csv_lines(engine, run_id),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}.csv"'},
    )
