"""The queue's rows: add (a batch, at a position or beside a uid, once per key), edit, move,
remove, clear, the history and its trimming, and the one state row whose version is the
queue's change token. Every change raises the version in the transaction that makes it."""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from typing import Any

from sqlalchemy import delete, func, update
from sqlmodel import Session, col, select

from backend.db.models import utc_now
from backend.db.queue_models import QueueItem, QueueState

STATE_ID = 1


class QueueError(ValueError):
    """A queue operation that cannot be done: 404 (no such item), 409 (not queued, a stale
    change token) or 422 (a request that would not run)."""

    def __init__(self, message: str, status_code: int = 409) -> None:
        super().__init__(message)
        self.status_code = status_code


@dataclass(frozen=True)
class Placement:
    """Where new or moved items go: at `position` (0 first), before or after a uid, or (none
    given) at the end."""

    position: int | None = None
    before: str | None = None
    after: str | None = None


def state(session: Session) -> QueueState:
    row = session.get(QueueState, STATE_ID)
    if row is None:
        row = QueueState(id=STATE_ID)
        session.add(row)
        session.flush()
    return row


def bump(session: Session, **values: Any) -> QueueState:
    """Change the state row (and raise its version) in the caller's transaction."""
    row = state(session)
    for name, value in values.items():
        setattr(row, name, value)
    row.version += 1
    row.updated_at = utc_now()
    session.add(row)
    return row


def check_token(session: Session, token: int | None) -> None:
    """409 unless `token` (None: not checked) is the queue's version: someone changed it."""
    if token is not None and token != state(session).version:
        raise QueueError(
            f"the queue changed (version {state(session).version}, not {token}): read it again"
        )


def queued(session: Session) -> list[QueueItem]:
    query = select(QueueItem).where(col(QueueItem.status) == "queued")
    return list(session.scalars(query.order_by(col(QueueItem.position), col(QueueItem.id))))


def running(session: Session) -> QueueItem | None:
    return session.scalars(select(QueueItem).where(col(QueueItem.status) == "running")).first()


def history(session: Session, *, limit: int, offset: int = 0) -> list[QueueItem]:
    """Ended items, the last ended first."""
    query = select(QueueItem).where(col(QueueItem.status).not_in(("queued", "running")))
    query = query.order_by(col(QueueItem.ended_at).desc(), col(QueueItem.id).desc())
    return list(session.scalars(query.offset(offset).limit(limit)))


def count_history(session: Session) -> int:
    query = select(func.count()).where(col(QueueItem.status).not_in(("queued", "running")))
    return int(session.scalar(query) or 0)


def get(session: Session, uid: str) -> QueueItem:
    item = session.scalars(select(QueueItem).where(col(QueueItem.uid) == uid)).first()
    if item is None:
        raise QueueError(f"no queue item {uid[:40]!r}", 404)
    return item


def _gap_positions(items: list[QueueItem], at: int, n: int) -> list[float]:
    """Positions for n items inserted at index `at` of the ordered `items`, renumbering the
    queue when the gap is too small to split (positions stay floats between neighbours)."""
    for i, item in enumerate(items):
        item.position = float(i * 1024)
    low = items[at - 1].position if at > 0 else -1024.0
    high = items[at].position if at < len(items) else low + 1024.0 * (n + 1)
    step = (high - low) / (n + 1)
    return [low + step * (k + 1) for k in range(n)]


def _index(items: list[QueueItem], placement: Placement) -> int:
    if placement.before is not None or placement.after is not None:
        anchor = placement.before if placement.before is not None else placement.after
        for i, item in enumerate(items):
            if item.uid == anchor:
                return i if placement.before is not None else i + 1
        raise QueueError(f"no queued item {str(anchor)[:40]!r} to place beside", 404)
    if placement.position is None:
        return len(items)
    return max(0, min(placement.position, len(items)))


def add(
    session: Session, entries: list[tuple[str, str | None, dict[str, Any]]], placement: Placement
) -> list[QueueItem]:
    """Insert (name, key, request) entries together at `placement`; an entry whose key is
    already in the queue or its history is not added again (its item is returned)."""
    items = queued(session)
    at = _index(items, placement)
    out: list[QueueItem] = []
    new: list[QueueItem] = []
    for name, key, request in entries:
        existing = None
        if key is not None:
            existing = session.scalars(select(QueueItem).where(col(QueueItem.key) == key)).first()
        if existing is not None:
            out.append(existing)
            continue
        item = QueueItem(uid=uuid.uuid4().hex, key=key, name=name, request=request)
        new.append(item)
        out.append(item)
    for item, position in zip(new, _gap_positions(items, at, len(new)), strict=True):
        item.position = position
        session.add(item)
    if new:
        bump(session)
    return out


def move(session: Session, uid: str, placement: Placement) -> QueueItem:
    item = _queued_item(session, uid)
    others = [i for i in queued(session) if i.uid != uid]
    at = _index(others, placement)
    (item.position,) = _gap_positions(others, at, 1)
    bump(session)
    return item


def edit(
    session: Session, uid: str, *, name: str | None, request: dict[str, Any] | None
) -> QueueItem:
    item = _queued_item(session, uid)
    if name is not None:
        item.name = name
    if request is not None:
        item.request = request
    bump(session)
    return item


def remove(session: Session, uid: str) -> None:
    session.delete(_queued_item(session, uid))
    bump(session)


def clear(session: Session) -> int:
    """Remove every queued item (not the running one, not the history); returns how many."""
    result = session.execute(delete(QueueItem).where(col(QueueItem.status) == "queued"))
    bump(session)
    return int(result.rowcount)  # type: ignore[attr-defined]


def trim_history(session: Session, keep: int) -> int:
    """Delete all but the `keep` most recently ended items; returns how many went."""
    kept = [i.id for i in history(session, limit=keep)]
    ended = col(QueueItem.status).not_in(("queued", "running"))
    result = session.execute(delete(QueueItem).where(ended, col(QueueItem.id).not_in(kept)))
    bump(session)
    return int(result.rowcount)  # type: ignore[attr-defined]


def _queued_item(session: Session, uid: str) -> QueueItem:
    item = get(session, uid)
    if item.status != "queued":
        raise QueueError(f"queue item {uid} is {item.status}: only a queued item can change")
    return item


def mark_interrupted(session: Session, reason: str) -> list[str]:
    """Items left `running` by a server that stopped: `interrupted`, with the reason."""
    left = [
        i.uid for i in session.scalars(select(QueueItem).where(col(QueueItem.status) == "running"))
    ]
    if left:
        session.execute(
            update(QueueItem)
            .where(col(QueueItem.status) == "running")
            .values(status="interrupted", reason=reason, ended_at=utc_now())
        )
        bump(session)
    return left
