"""A run's operations, once for both clients (calls.py): start, wait with progress, stop, live
changes, a protocol's continue, samples (Parquet on the wire, or the JSON pages), exports
streamed to disk, events, metrics."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from antrum.client import frames
from antrum.client.calls import Call, Op, Sleep, get, send
from antrum.client.errors import ServiceUnreachable
from antrum.client.progress import Progress, ProgressArg
from backend.api.public import RunPublic
from backend.runconfig.model import LIVE_STATUSES
from backend.runconfig.request import RunCreate
from loop.closed_loop import SAMPLE_FIELDS

#: How often a wait asks for the run (s): often enough to see a short run end promptly.
POLL_S = 0.2
#: The most steps a JSON page of samples holds (backend.storage.window.MAX_POINTS).
JSON_PAGE_STEPS = 10_000
#: Said of a run whose end the database has not taken yet (backend.api.routes.runs.UNSTORED).
_NOT_STORED = "not stored yet"


def request_body(request: RunCreate | dict[str, Any] | None, fields: dict[str, Any]) -> Any:
    """A run request as JSON: a RunCreate (the fields it was given), a dict, or keywords."""
    if isinstance(request, RunCreate):
        body: dict[str, Any] = request.model_dump(mode="json", exclude_unset=True)
    else:
        body = dict(request or {})
    return {**body, **fields}


def start(body: Any) -> Call:
    """POST /api/runs: never sent twice (the first may have started the run)."""
    return send("POST", "/api/runs", body)


def ended(run: RunPublic) -> bool:
    """The run has ended and its end is stored (the API tells an end before it is stored)."""
    return run.status not in LIVE_STATUSES and _NOT_STORED not in run.reason


def total_steps(run: RunPublic) -> int:
    config = run.config or {}
    return round(float(config.get("duration_s", 0)) * float(config.get("rate_hz", 0)))


def wait(run_id: int, timeout_s: float | None, progress: ProgressArg) -> Op[RunPublic]:
    """Poll the run until it has ended (its end stored); progress in control steps done (the
    loop's count in /api/status while it runs) of those asked for. TimeoutError after
    timeout_s (the run goes on)."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    bar = Progress(progress, f"run {run_id}", "steps")
    run: RunPublic | None = None
    try:
        while True:
            try:
                run = yield get("/api/runs/{run_id}", run_id=run_id)
            except ServiceUnreachable as exc:
                seen = (
                    "" if run is None else f" (last seen {run.status}, {run.n_samples // 5} steps)"
                )
                raise ServiceUnreachable(
                    f"lost the service while waiting for run {run_id}{seen}: {exc}",
                    method=exc.method,
                    path=exc.path,
                ) from exc
            assert run is not None
            done = run.n_samples  # the stored steps, once the run has ended
            if run.status == "running":
                status = yield get("/api/status")
                if status.loop.get("run_id") == run_id:
                    done = int(status.loop.get("steps", 0))
            bar.update(done, total_steps(run))
            if ended(run):
                bar.close(run.status)
                return run
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(
                    f"run {run_id} is still {run.status} after {timeout_s} s "
                    f"({total_steps(run):.0f} steps asked for): it goes on; wait again, or stop it"
                )
            yield Sleep(POLL_S)
    finally:
        bar.close()


def stop(run_id: int, operator: str) -> Call:
    return send("POST", "/api/runs/{run_id}/stop", {"operator": operator}, run_id=run_id)


def set_gains(run_id: int, gains: dict[str, Any]) -> Call:
    return send("PUT", "/api/runs/{run_id}/admittance", gains, run_id=run_id)


def set_mode(run_id: int, body: dict[str, Any]) -> Call:
    return send("PUT", "/api/runs/{run_id}/mode", body, run_id=run_id)


def continue_hold(run_id: int, operator: str) -> Call:
    return send("POST", "/api/runs/{run_id}/continue", {"operator": operator}, run_id=run_id)


def pause(run_id: int, operator: str, resume: bool) -> Call:
    """Pause the live run (a suspension, relaxed under control), or resume a paused one."""
    route = "/api/runs/{run_id}/resume" if resume else "/api/runs/{run_id}/pause"
    return send("POST", route, {"operator": operator}, run_id=run_id)


def parquet(run_id: int, t0: float | None, t1: float | None) -> Op[pa.Table]:
    """Every stored sample with t0 <= t_s <= t1 (None: open), from the Parquet export."""
    window = {"t0": t0, "t1": t1}
    call = get("/api/runs/{run_id}/samples.parquet", window, run_id=run_id)
    data = yield replace(call, answer="bytes")
    return frames.parquet_table(data)


def json_pages(run_id: int, t0: float | None, t1: float | None) -> Op[pa.Table]:
    """The same table read from the bounded JSON answers (GET .../samples?raw=true, a page of
    JSON_PAGE_STEPS steps at a time, following next_cursor): slower, for comparison."""
    steps: list[Any] = []
    times: list[Any] = []
    values: dict[str, list[Any]] = {name: [] for name in SAMPLE_FIELDS}
    cursor = None
    while True:
        query = {"t0": t0, "t1": t1, "raw": "true", "points": JSON_PAGE_STEPS, "cursor": cursor}
        page = yield get("/api/runs/{run_id}/samples", query, run_id=run_id)
        steps.append(page.step)
        times.append(page.t_s)
        for name in SAMPLE_FIELDS:
            values[name].append(getattr(page, name) or [])
        cursor = page.next_cursor
        if cursor is None:
            break
    columns: dict[str, Any] = {
        "step": np.concatenate([np.asarray(s, np.int64) for s in steps]),
        "t_s": np.concatenate([np.asarray(t, np.float64) for t in times]),
    }
    for name in SAMPLE_FIELDS:
        rows = np.concatenate([np.asarray(v, np.float64).reshape(-1, 5) for v in values[name]])
        for i in range(5):
            columns[f"{name}_{i}"] = rows[:, i]
    return pa.table(columns)


@dataclass(frozen=True)
class ExportedFile:
    """A run's export on disk: where, the run's status as the export began, and whether the
    file holds only the steps stored so far (the run was live)."""

    path: Path
    run_status: str
    partial: bool


def export(run_id: int, path: Path) -> Op[ExportedFile]:
    """The run's whole export streamed to `path`: Parquet or CSV by its suffix."""
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in ("parquet", "csv"):
        raise ValueError(f"export: {path.name} must end in .parquet or .csv")
    call = get(f"/api/runs/{{run_id}}/samples.{suffix}", run_id=run_id)
    headers = yield replace(call, answer="file", dest=path)
    status = str(headers.get("x-antrum-run-status", ""))
    return ExportedFile(path=path, run_status=status, partial=status in LIVE_STATUSES)


def events(run_id: int) -> Call:
    return get("/api/runs/{run_id}/events", run_id=run_id)


def metrics(run_id: int, by_step: bool) -> Call:
    return get("/api/runs/{run_id}/metrics", {"by": "step" if by_step else None}, run_id=run_id)


def replay(run_id: int, body: dict[str, Any]) -> Call:
    return send("POST", "/api/runs/{run_id}/replay", body, run_id=run_id)


def difference(run_id: int, against: int | None) -> Call:
    return get("/api/runs/{run_id}/difference", {"against": against}, run_id=run_id)


def twin(run_id: int, profile: int | None) -> Call:
    call = get("/api/runs/{run_id}/twin", {"profile": profile}, run_id=run_id)
    return replace(call, timeout_s=600.0)  # a re-simulation: seconds, up to minutes cold


def delete(run_id: int) -> Call:
    return send("DELETE", "/api/runs/{run_id}", run_id=run_id)


def listing(filters: dict[str, Any]) -> Op[list[RunPublic]]:
    """Every run matching `filters` (status, object, mode, operator, created_after,
    created_before; offset/limit for one page), paged 1000 at a time."""
    page = {"offset": 0, "limit": 1000, **filters}
    found: list[RunPublic] = []
    for name in ("created_after", "created_before"):
        if hasattr(page.get(name), "isoformat"):
            page[name] = page[name].isoformat()
    while True:
        answer = yield get("/api/runs", page)
        found.extend(answer.data)
        if "limit" in filters or not answer.data or len(found) >= answer.count:
            return found
        page["offset"] = len(found)


def get_run(run_id: int) -> Call:
    return get("/api/runs/{run_id}", run_id=run_id)
