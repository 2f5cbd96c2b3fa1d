"""A run's samples: a bounded window as JSON (raw samples or min/max buckets), and the whole run
streamed as CSV or Parquet.

CSV and Parquet columns: `step,t_s`, then `<field>_<bellow>` for every SAMPLE_FIELDS name and
bellow 0..4, in SI units: the columns of `antrum simulate --csv` without its `run` column.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Iterator
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query
from fastapi.responses import Response, StreamingResponse
from sqlalchemy import Engine
from sqlmodel import Session

from backend.api.deps import EngineDep, RunId
from backend.api.encoded_json import encoded_json
from backend.api.schemas import MAX_TIME_S, SamplesPublic
from backend.db import crud
from backend.db.models import LIVE_STATUSES, RUN_STATUSES, Run
from backend.storage import exports
from backend.storage.read_slots import run_heavy
from backend.storage.window import DEFAULT_POINTS, MAX_POINTS, read_window
from loop.closed_loop import SAMPLE_FIELDS

router = APIRouter(prefix="/runs", tags=["samples"])

_POINTS_DOC = (
    f"the most entries the answer holds (default {DEFAULT_POINTS}, at most {MAX_POINTS}): the "
    "window's samples if it has at most this many steps, else at most this many min/max buckets"
)
_FIELDS_DOC = f"fields to return (repeat the parameter); default all of {', '.join(SAMPLE_FIELDS)}"
#: The schema lists the fields `fields` may name (the window checks them itself, after the run:
#: an unknown run is a 404 first, whatever its query asks).
_FIELDS_SCHEMA = {"items": {"enum": list(SAMPLE_FIELDS)}}


def _check_run(session: Session, run_id: int) -> Run:
    """The run; 404 unless it exists."""
    run = crud.get_run(session, run_id=run_id)
    if run is None:
        raise HTTPException(404, detail=f"run {run_id} not found")
    return run


def _export_status(engine: Engine, run_id: int) -> str:
    """The run's status as its export begins (404 unless it exists), in a short session of its
    own: none is held while an export streams."""
    with Session(engine) as session:
        return _check_run(session, run_id).status


async def _one_at_a_time(chunks: Iterator[bytes]) -> AsyncIterator[bytes]:
    """Each chunk of an export made in its turn under the heavy-read limit, waiting for it on the
    event loop (backend.storage.read_slots): no connection is held between chunks, reads of
    several clients do not pile up, and a waiting export holds no request thread."""
    while True:
        chunk = await run_heavy(next, chunks, None)
        if chunk is None:
            return
        yield chunk


@router.get("/{run_id}/samples", response_model=SamplesPublic, response_model_exclude_none=True)
async def read_samples(
    run_id: RunId,
    engine: EngineDep,
    t0: Annotated[float | None, Query(ge=0, le=MAX_TIME_S, description="first time (s)")] = None,
    t1: Annotated[float | None, Query(ge=0, le=MAX_TIME_S, description="last time (s)")] = None,
    points: Annotated[int, Query(ge=1, le=MAX_POINTS, description=_POINTS_DOC)] = DEFAULT_POINTS,
    fields: Annotated[
        list[str] | None, Query(description=_FIELDS_DOC, json_schema_extra=_FIELDS_SCHEMA)
    ] = None,
    raw: Annotated[
        bool, Query(description="samples, never buckets: a page of `points` steps at most")
    ] = False,
    cursor: Annotated[
        int | None, Query(ge=0, description="continue from this step (a `next_cursor`)")
    ] = None,
) -> Response:
    """A window of the run's samples, never more than `points` entries: zooming into a small
    enough window gives its samples at full resolution; a longer one gives buckets whose min and
    max are the extremes of the samples in them. Read under the heavy-read limit, with a
    connection held only while reading."""
    query = {"t0": t0, "t1": t1, "points": points, "raw": raw, "cursor": cursor}
    return await run_heavy(_window_answer, engine, run_id, fields, **query)


def _window_answer(engine: Engine, run_id: int, fields: list[str] | None, **query: Any) -> Response:
    """The window (window.read_window's `query`) of `fields` (None: all), read and
    encoded in one turn: both hold the GIL. 404 for an unknown run before a 422 for its query."""
    with Session(engine) as session:
        _check_run(session, run_id)
        t0, t1 = query["t0"], query["t1"]
        if t0 is not None and t1 is not None and t1 < t0:
            raise HTTPException(422, detail=f"t1: must be >= t0 ({t0}), got {t1}")
        unknown = sorted(set(fields or ()) - set(SAMPLE_FIELDS))
        if unknown:
            choose = ", ".join(SAMPLE_FIELDS)
            raise HTTPException(422, detail=f"fields: unknown {unknown}; choose from {choose}")
        chosen = [name for name in SAMPLE_FIELDS if fields is None or name in fields]
        window = read_window(session.connection(), run_id=run_id, fields=chosen, **query)
    body: dict[str, object] = {
        "run_id": run_id,
        "kind": window.kind,
        "n": int(window.step.size),
        "bucket_steps": window.bucket_steps,
        "step": window.step,
        "t_s": window.t_s,
    }
    if window.next_cursor is not None:
        body["next_cursor"] = window.next_cursor
    if window.kind == "raw":
        body.update({name: window.values[name] for name in chosen})
    else:
        assert window.t_end_s is not None and window.count is not None
        body["t_end_s"] = window.t_end_s
        body["count"] = window.count
        body["min"] = {name: window.lo[name] for name in chosen}
        body["max"] = {name: window.hi[name] for name in chosen}
    # The body is arrays in SamplesPublic's shape (the OpenAPI schema), a non-finite raw value
    # null; encoding it here skips validating ~10^5 floats twice and keeps the encoding off the
    # event loop (backend.api.encoded_json).
    return encoded_json(body)


def _download(
    run_id: int, status: str, chunks: object, media_type: str, suffix: str
) -> StreamingResponse:
    """A file named for its run; one taken while the run is live holds the steps stored so far,
    and says so in its name (run-7-partial.csv) and in X-Antrum-Run-Status (the run's status as
    the export began), so that a file saved mid-run is not mistaken for the whole run."""
    name = f"run-{run_id}-partial" if status in LIVE_STATUSES else f"run-{run_id}"
    headers = {
        "Content-Disposition": f'attachment; filename="{name}.{suffix}"',
        "X-Antrum-Run-Status": status,
    }
    return StreamingResponse(chunks, media_type=media_type, headers=headers)  # type: ignore[arg-type]


_EXPORT_HEADERS: dict[int | str, dict[str, Any]] = {
    200: {
        "headers": {
            "X-Antrum-Run-Status": {
                "description": "the run's status as the export began; while it is live (pending, "
                "running) the file holds the steps stored so far and is named run-<id>-partial",
                "schema": {"type": "string", "enum": list(RUN_STATUSES)},
            }
        }
    }
}


class CsvResponse(StreamingResponse):
    media_type = "text/csv"


class ParquetResponse(StreamingResponse):
    media_type = "application/vnd.apache.parquet"


@router.get("/{run_id}/samples.csv", response_class=CsvResponse, responses=_EXPORT_HEADERS)
async def read_samples_csv(run_id: RunId, engine: EngineDep) -> StreamingResponse:
    """Every stored sample as CSV text, streamed (a value prints so that parsing it gives the
    stored float64 back); no session is held while streaming."""
    status = await run_heavy(_export_status, engine, run_id)
    chunks = _one_at_a_time(exports.csv_chunks(engine, run_id))
    return _download(run_id, status, chunks, CsvResponse.media_type, "csv")


@router.get("/{run_id}/samples.parquet", response_class=ParquetResponse, responses=_EXPORT_HEADERS)
async def read_samples_parquet(
    run_id: RunId,
    engine: EngineDep,
    t0: Annotated[float | None, Query(ge=0, le=MAX_TIME_S, description="first time (s)")] = None,
    t1: Annotated[float | None, Query(ge=0, le=MAX_TIME_S, description="last time (s)")] = None,
) -> StreamingResponse:
    """Every stored sample as a Parquet file (step int64, the rest float64 with their units,
    zstd), streamed a row group at a time; the same values as the CSV. With t0 and/or t1, only
    the steps with t0 <= t_s <= t1 (none when t1 < t0): a window at full resolution, as
    antrum.client's `run.samples(t0=, t1=)` reads it."""
    status = await run_heavy(_export_status, engine, run_id)
    chunks = _one_at_a_time(exports.parquet_chunks(engine, run_id, t0_s=t0, t1_s=t1))
    return _download(run_id, status, chunks, ParquetResponse.media_type, "parquet")
