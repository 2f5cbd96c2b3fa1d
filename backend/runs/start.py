"""Start a run from a request: the one path the API's POST /api/runs and the queue share
(resolve with the stored calibrations, profiles and protocols; the pre-run check; the run row;
the worker)."""

from __future__ import annotations

from sqlmodel import Session

from backend.db.models import Run
from backend.runconfig.request import RunCreate
from backend.runs.admission import Limits, pre_run_check, resolve_run
from backend.runs.manager import RunManager


def start_request(
    session: Session,
    body: RunCreate,
    limits: Limits,
    manager: RunManager,
    *,
    queue_uid: str = "",
    queue_name: str = "",
) -> Run:
    """Resolve and start `body`; ValueError (the field named) when it cannot run,
    RunConflictError when a run is live. queue_uid, queue_name: the queue item it runs, if any
    (a request without a name of its own takes the item's)."""
    config = resolve_run(session, body, limits)
    meta = {
        "name": body.name or queue_name,
        "operator": body.operator,
        "notes": body.notes,
        "object": config.object_name,
        "mode": config.mode,
    }
    if queue_uid:
        meta["notes"] = (body.notes + f"\n[queue item {queue_uid}]").strip()
    return manager.start_run(meta=meta, config=config, check=pre_run_check(config))
