"""A gain study's operations, once for both clients: start (or only estimate), wait with
progress, points, the front, apply gains to the live run, stop."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from antrum.client.calls import Call, Op, Sleep, get, send
from antrum.client.progress import Progress, ProgressArg
from backend.api.public import StudyPublic
from backend.studies.spec import StudySpec

POLL_S = 0.5
#: What a study's status is while it runs (backend.db.study_models.LIVE_STUDY_STATUSES).
_RUNNING = ("pending", "running")


def spec_body(spec: StudySpec | dict[str, Any] | None, fields: dict[str, Any]) -> Any:
    """A study spec as JSON: a StudySpec (the fields it was given), a dict, or keywords."""
    if isinstance(spec, StudySpec):
        body: dict[str, Any] = spec.model_dump(mode="json", exclude_unset=True)
    else:
        body = dict(spec or {})
    return {**body, **fields}


def create(body: Any) -> Call:
    return send("POST", "/api/studies", body)


def estimate(body: Any) -> Call:
    """A dry run: checked and estimated, nothing stored or started (so it may go twice)."""
    call = send("POST", "/api/studies", body)
    return replace(call, params={"dry_run": "true"}, idempotent=True)


def get_study(study_id: int) -> Call:
    return get("/api/studies/{study_id}", study_id=study_id)


def wait(study_id: int, timeout_s: float | None, progress: ProgressArg) -> Op[StudyPublic]:
    """Poll the study until it is neither pending nor running; progress in points."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    bar = Progress(progress, f"study {study_id}", "points")
    try:
        while True:
            study: StudyPublic = yield get_study(study_id)
            bar.update(study.n_done, study.n_points)
            if study.status not in _RUNNING:
                bar.close(study.status)
                return study
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(
                    f"study {study_id} is still {study.status} after {timeout_s} s "
                    f"({study.n_done} of {study.n_points} points): it goes on"
                )
            yield Sleep(POLL_S)
    finally:
        bar.close()


def points_parquet(study_id: int) -> Call:
    call = get("/api/studies/{study_id}/points.parquet", study_id=study_id)
    return replace(call, answer="bytes")


def apply(study_id: int, candidate: int | None, ramp_s: float | None) -> Call:
    body = {"candidate": candidate, "ramp_s": ramp_s}
    return send("POST", "/api/studies/{study_id}/apply", body, study_id=study_id)


def stop(study_id: int) -> Call:
    return send("POST", "/api/studies/{study_id}/stop", study_id=study_id)


def delete(study_id: int) -> Call:
    return send("DELETE", "/api/studies/{study_id}", study_id=study_id)


def point_run(study_id: int, point_index: int) -> Call:
    """The point as a full run (made once, then the same run): may be sent again."""
    call = send(
        "POST",
        "/api/studies/{study_id}/points/{point_index}/run",
        study_id=study_id,
        point_index=point_index,
    )
    return replace(call, idempotent=True, timeout_s=600.0)


def listing(offset: int, limit: int) -> Call:
    return get("/api/studies", {"offset": offset, "limit": limit})
