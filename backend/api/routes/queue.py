"""The run queue: its state with a change token, its items (add a batch at a position or
beside a uid, edit, move, remove, clear), start and stop (after the current item, pending
until it ends, cancellable), the history (re-queue an item in one call, trim)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path, Query, Response
from pydantic import BaseModel, Field, ValidationError
from sqlmodel import Session

from backend.api.deps import LimitsDep, QueueDep, SessionDep
from backend.api.public import (
    HistoryTrimmed,
    QueueAdded,
    QueueCleared,
    QueueHistory,
    QueueItemPublic,
    QueuePublic,
)
from backend.db.queue_models import ON_FAILURE, QueueItem
from backend.queue import store
from backend.queue.store import Placement, QueueError
from backend.runconfig.request import REQUEST, WHOLE, RunCreate, Text
from backend.runconfig.resolve import readable
from backend.runs.admission import Limits, resolve_run

router = APIRouter(prefix="/queue", tags=["queue"])
Uid = Annotated[str, Path(pattern="^[0-9a-f]{32}$", description="a queue item's uid")]
#: The most items one request may add, and the longest history a read returns.
MAX_BATCH = 200
MAX_PAGE = 1000


Position = Annotated[int, Field(ge=0, le=1_000_000), WHOLE]
Token = Annotated[int, Field(ge=0), WHOLE]


class QueueEntry(BaseModel):
    """One run request to queue: the body POST /api/runs takes, a name shown in the queue, and
    a client's key (an entry whose key is already queued or ran is not added again)."""

    model_config = REQUEST
    request: RunCreate
    name: Text = Field("", max_length=200)
    key: Text | None = Field(None, min_length=1, max_length=200)


class QueueAdd(BaseModel):
    """Entries to add together (all are checked before any is added), at `position` (0: first),
    before or after a queued uid, or at the end; token: the queue's version you last read
    (a 409 if it changed meanwhile)."""

    model_config = REQUEST
    items: list[QueueEntry] = Field(min_length=1, max_length=MAX_BATCH)
    position: Position | None = None
    before: str | None = Field(None, pattern="^[0-9a-f]{32}$")
    after: str | None = Field(None, pattern="^[0-9a-f]{32}$")
    token: Token | None = None


class QueueMove(BaseModel):
    model_config = REQUEST
    position: Position | None = None
    before: str | None = Field(None, pattern="^[0-9a-f]{32}$")
    after: str | None = Field(None, pattern="^[0-9a-f]{32}$")
    token: Token | None = None


class QueueEdit(BaseModel):
    model_config = REQUEST
    request: RunCreate | None = None
    name: Text | None = Field(None, max_length=200)
    token: Token | None = None


class QueueStart(BaseModel):
    """on_failure: `stop` (the default) stops the queue when an item fails; `continue` goes on."""

    model_config = REQUEST
    on_failure: Literal[ON_FAILURE] | None = None  # type: ignore[valid-type]


def item_public(item: QueueItem) -> dict[str, Any]:
    return {
        "uid": item.uid,
        "name": item.name,
        "key": item.key,
        "status": item.status,
        "reason": item.reason,
        "run_id": item.run_id,
        "request": item.request,
        "created_at": item.created_at,
        "started_at": item.started_at,
        "ended_at": item.ended_at,
    }


def queue_public(session: Session) -> dict[str, Any]:
    row = store.state(session)
    current = store.running(session)
    return {
        "state": row.state,
        "stop_pending": row.stop_pending,
        "on_failure": row.on_failure,
        "reason": row.reason,
        "token": row.version,
        "current": None if current is None else item_public(current),
        "items": [item_public(i) for i in store.queued(session)],
        "history_count": store.count_history(session),
    }


def _checked(session: Session, body: RunCreate, limits: Limits, where: str) -> dict[str, Any]:
    """The request as stored, once the one resolver takes it (422 naming the field)."""
    try:
        resolve_run(session, body, limits)
    except ValueError as exc:
        raise HTTPException(422, detail=f"{where}.{exc}") from None
    return body.model_dump(mode="json", exclude_unset=True)


def _answer(session: Session, change: Any) -> Any:
    try:
        result = change()
        session.commit()
        return result
    except QueueError as exc:
        session.rollback()
        raise HTTPException(exc.status_code, detail=str(exc)) from None


@router.get("", response_model=QueuePublic)
def read_queue(session: SessionDep) -> dict[str, Any]:
    """The queue: its state (running or idle, a pending stop, the failure mode, why it last
    stopped), the change token, the running item and the queued ones in order."""
    return queue_public(session)


@router.post("/items", status_code=201, response_model=QueueAdded)
def add_items(
    body: QueueAdd, session: SessionDep, limits: LimitsDep, queue: QueueDep
) -> dict[str, Any]:
    """Add a batch: every entry is checked by the resolver before any is added."""
    entries = []
    for i, entry in enumerate(body.items):
        request = _checked(session, entry.request, limits, f"items.{i}.request")
        entries.append((entry.name, entry.key, request))
    placement = Placement(body.position, body.before, body.after)

    def change() -> list[QueueItem]:
        store.check_token(session, body.token)
        return store.add(session, entries, placement)

    items = _answer(session, change)
    queue.wake()
    return {"added": [item_public(i) for i in items], **queue_public(session)}


@router.patch("/items/{uid}", response_model=QueueItemPublic)
def edit_item(uid: Uid, body: QueueEdit, session: SessionDep, limits: LimitsDep) -> dict[str, Any]:
    request = None if body.request is None else _checked(session, body.request, limits, "request")

    def change() -> QueueItem:
        store.check_token(session, body.token)
        return store.edit(session, uid, name=body.name, request=request)

    return item_public(_answer(session, change))


@router.post("/items/{uid}/move", response_model=QueuePublic)
def move_item(uid: Uid, body: QueueMove, session: SessionDep) -> dict[str, Any]:
    def change() -> QueueItem:
        store.check_token(session, body.token)
        return store.move(session, uid, Placement(body.position, body.before, body.after))

    _answer(session, change)
    return queue_public(session)


@router.delete("/items/{uid}", status_code=204)
def remove_item(uid: Uid, session: SessionDep) -> Response:
    _answer(session, lambda: store.remove(session, uid))
    return Response(status_code=204)


@router.delete("/items", response_model=QueueCleared)
def clear_items(session: SessionDep) -> dict[str, Any]:
    """Remove every queued item (the running one and the history stay)."""
    removed = _answer(session, lambda: store.clear(session))
    return {"removed": removed, **queue_public(session)}


@router.post("/start", response_model=QueuePublic)
def start_queue(
    session: SessionDep, queue: QueueDep, body: QueueStart | None = None
) -> dict[str, Any]:
    """Run the queue from its first item (after the live run, if one was started by hand)."""
    values: dict[str, Any] = {"state": "running", "stop_pending": False, "reason": ""}
    if body is not None and body.on_failure is not None:
        values["on_failure"] = body.on_failure
    _answer(session, lambda: store.bump(session, **values))
    queue.wake()
    return queue_public(session)


@router.post("/stop", response_model=QueuePublic)
def stop_queue(session: SessionDep, queue: QueueDep) -> dict[str, Any]:
    """Stop after the current item (pending until it ends; DELETE /api/queue/stop cancels);
    with none running, at once. The current run goes on: stop it at /api/runs/{id}/stop."""
    if store.running(session) is None:
        _answer(session, lambda: store.bump(session, state="idle", stop_pending=False,
                                            reason="stopped by the operator"))  # fmt: skip
    else:
        _answer(session, lambda: store.bump(session, stop_pending=True))
    queue.wake()
    return queue_public(session)


@router.delete("/stop", response_model=QueuePublic)
def cancel_stop(session: SessionDep) -> dict[str, Any]:
    """Cancel a pending stop: the queue goes on after the current item."""
    _answer(session, lambda: store.bump(session, stop_pending=False))
    return queue_public(session)


@router.get("/history", response_model=QueueHistory)
def read_history(
    session: SessionDep,
    limit: Annotated[int, Query(ge=1, le=MAX_PAGE)] = 100,
    offset: Annotated[int, Query(ge=0, le=10_000_000)] = 0,
) -> dict[str, Any]:
    """Ended items, the last first: each with its run, start, end, exit status and reason."""
    items = store.history(session, limit=limit, offset=offset)
    return {"count": store.count_history(session), "items": [item_public(i) for i in items]}


@router.post("/history/{uid}/requeue", status_code=201, response_model=QueueItemPublic)
def requeue(uid: Uid, session: SessionDep, limits: LimitsDep, queue: QueueDep) -> dict[str, Any]:
    """Queue an ended item's request again, at the end (checked again by the resolver)."""
    item = _answer(session, lambda: store.get(session, uid))
    if item.status in ("queued", "running"):
        raise HTTPException(409, detail=f"queue item {uid} is {item.status}, not in the history")
    try:
        body = RunCreate.model_validate(item.request or {})
    except ValidationError as exc:
        raise HTTPException(422, detail=f"request: {readable(exc)}") from None
    request = _checked(session, body, limits, "request")
    name = item.name

    def change() -> list[QueueItem]:
        return store.add(session, [(name, None, request)], Placement())

    (added,) = _answer(session, change)
    queue.wake()
    return item_public(added)


@router.delete("/history", response_model=HistoryTrimmed)
def trim(
    session: SessionDep, keep: Annotated[int, Query(ge=0, le=1_000_000)] = 0
) -> dict[str, Any]:
    """Keep only the `keep` most recently ended items."""
    removed = _answer(session, lambda: store.trim_history(session, keep))
    return {"removed": removed, "count": store.count_history(session)}
