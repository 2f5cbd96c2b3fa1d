"""A run's samples: JSON with a time range and decimation, or the whole run as streamed CSV.

CSV columns: `step,t_s`, then `<field>_<bellow>` for every SAMPLE_FIELDS name and bellow 0..4,
in SI units: the columns of `antrum simulate --csv` without its `run` column.
"""

from __future__ import annotations

from collections.abc import Iterator

from fastapi import APIRouter, HTTPException, Query, Response
from fastapi.responses import StreamingResponse
from sqlalchemy import Engine
from sqlmodel import Session

from backend.api.deps import EngineDep, RunId
from backend.api.limits import heavy_read
from backend.api.schemas import MAX_TIME_S, SamplesPublic
from backend.db import crud
from hardware.closed_loop import SAMPLE_FIELDS

router = APIRouter(prefix="/runs", tags=["samples"])

CSV_HEADER = ["step", "t_s"] + [f"{f}_{i}" for f in SAMPLE_FIELDS for i in range(5)]
_ROW_FORMAT = "%d,%.6f," + ",".join(["%.9g"] * (len(SAMPLE_FIELDS) * 5)) + "\n"


@router.get("/{run_id}/samples", response_model=SamplesPublic)
def read_samples(
    run_id: RunId,
    engine: EngineDep,
    t0: float | None = Query(None, ge=0, le=MAX_TIME_S, description="first time (s)"),
    t1: float | None = Query(None, ge=0, le=MAX_TIME_S, description="last time (s)"),
    every: int = Query(1, ge=1, le=100_000, description="keep steps with step % every == 0"),
) -> Response:
    """Read and serialise under the heavy-read limit (backend.api.limits), with a connection
    held only while reading."""
    if t0 is not None and t1 is not None and t1 < t0:
        raise HTTPException(422, detail=f"t1: must be >= t0 ({t0}), got {t1}")
    with heavy_read():
        with Session(engine) as session:
            if crud.get_run(session, run_id=run_id) is None:
                raise HTTPException(404, detail=f"run {run_id} not found")
            steps, t_s, fields = crud.read_samples(
                session.connection(), run_id=run_id, t0=t0, t1=t1, every=every
            )
        body = SamplesPublic(
            run_id=run_id,
            n=len(steps),
            every=every,
            step=steps.tolist(),
            t_s=t_s.tolist(),
            **{name: fields[name].tolist() for name in SAMPLE_FIELDS},
        ).model_dump_json()
    return Response(body, media_type="application/json")


def csv_lines(engine: Engine, run_id: int) -> Iterator[str]:
    """The CSV text in pieces of a few thousand rows, read from the database chunk by chunk."""
    yield ",".join(CSV_HEADER) + "\n"
    chunks = crud.iter_sample_chunks(engine, run_id=run_id)
    while True:
        with heavy_read():  # one chunk at a time; no connection is held between chunks
            chunk = next(chunks, None)
            if chunk is None:
                return
            text = "".join(_ROW_FORMAT % tuple(row) for row in chunk.tolist())
        yield text


class CsvResponse(StreamingResponse):
    media_type = "text/csv"


@router.get("/{run_id}/samples.csv", response_class=CsvResponse)
def read_samples_csv(run_id: RunId, engine: EngineDep) -> StreamingResponse:
    """The whole run as CSV, streamed; no pooled session is held while streaming."""
    with Session(engine) as session:
        if crud.get_run(session, run_id=run_id) is None:
            raise HTTPException(404, detail=f"run {run_id} not found")
    return StreamingResponse(
        csv_lines(engine, run_id),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}.csv"'},
    )
