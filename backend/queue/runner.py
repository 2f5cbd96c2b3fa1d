"""The queue's thread in the server: when the queue runs and no run is live, it checks the
next item again with the one resolver (a profile or calibration deleted since it was queued is
reported, not run) and starts it through the path POST /api/runs takes; when that run ends it
records the exit status and reason, and stops the queue on a failed item (mode `stop`), on a
pending stop, or when nothing is left.

It never touches the rig and never holds a lock a request or the e-stop needs: an e-stop only
writes a flag (`halt`), and the queue stops before it would start anything more (a start that
races it is refused by the worker, which checks the e-stop's sequence first).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from pydantic import ValidationError
from sqlalchemy import Engine
from sqlmodel import Session

from backend.db import crud
from backend.db.models import LIVE_STATUSES, utc_now
from backend.db.queue_models import FAILED_STATUSES, QueueItem
from backend.queue import store
from backend.runconfig.request import RunCreate
from backend.runconfig.resolve import readable
from backend.runs.admission import Limits
from backend.runs.manager import RunConflictError, RunManager
from backend.runs.start import start_request

log = logging.getLogger(__name__)


def said(item: QueueItem) -> str:
    """An item as a reason names it: “meal 1” (item 54d9…), or its uid alone when unnamed."""
    return f"“{item.name}” (item {item.uid})" if item.name else f"item {item.uid}"


#: How often the thread looks even when nothing woke it (s): a run's end is seen this late.
POLL_S = 0.25
RESTARTED = "the server restarted while this item ran"

Notify = Callable[[str, str], None]


class QueueRunner:
    def __init__(
        self,
        engine: Engine,
        manager: RunManager,
        limits: Limits,
        *,
        history_max: int = 1000,
        notify: Notify | None = None,
    ) -> None:
        self.engine, self.manager, self.limits = engine, manager, limits
        self.history_max = history_max
        self.notify = notify or (lambda kind, text: None)
        self._wake = threading.Event()
        self._halt: str | None = None
        self._closing = False
        self._thread: threading.Thread | None = None

    def start(self, *, resume: bool) -> list[str]:
        """Mark items a previous server left running `interrupted`; the queue then stays
        stopped (saying why) unless resume (the lab's opt-in, ANTRUM_QUEUE_RESUME). Returns the
        interrupted items' uids."""
        with Session(self.engine) as session:
            left = store.mark_interrupted(session, RESTARTED)
            row = store.state(session)
            if left and not resume:
                why = f"stopped: the server restarted while item {left[0]} ran"
                store.bump(session, state="idle", stop_pending=False, reason=why)
            elif row.state == "running" and not resume:
                store.bump(session, state="idle", reason="stopped: the server restarted")
            session.commit()
        self._thread = threading.Thread(target=self._loop, name="antrum-queue", daemon=True)
        self._thread.start()
        return left

    def close(self) -> None:
        self._closing = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def wake(self) -> None:
        self._wake.set()

    def halt(self, reason: str) -> None:
        """Stop the queue (an e-stop): one attribute written, no lock taken (not even the
        wake-up's: the next turn, at most POLL_S later, applies it before it records the
        aborted run's end or starts anything)."""
        self._halt = reason

    def _loop(self) -> None:
        while not self._closing:
            self._wake.wait(POLL_S)
            self._wake.clear()
            try:
                self.tick()
            except Exception:  # the queue must outlive one bad turn; the next one retries
                log.exception("queue turn failed")

    def tick(self) -> None:
        """One turn: apply a halt, record the current item's end, or start the next."""
        with Session(self.engine) as session:
            if self._halt is not None:
                why, self._halt = self._halt, None
                store.bump(session, state="idle", stop_pending=False, reason=why)
                session.commit()
            current = store.running(session)
            if current is not None:
                self._follow(session, current)
                return
            row = store.state(session)
            if row.state != "running" or self.manager.live is not None:
                return  # stopped, or a run started by hand is live: wait for it
            items = store.queued(session)
            if not items:
                store.bump(session, state="idle", stop_pending=False, reason="the queue ran out")
                session.commit()
                self.notify("queue_end", "the run queue has run every item")
                return
            self._start(session, items[0])

    def _start(self, session: Session, item: QueueItem) -> None:
        try:
            body = RunCreate.model_validate(item.request or {})
            run = start_request(
                session, body, self.limits, self.manager, queue_uid=item.uid, queue_name=item.name
            )
        except ValidationError as exc:
            self._refuse(session, item, readable(exc))
            return
        except RunConflictError:
            return  # a run was started by hand meanwhile: try again when it ends
        except ValueError as exc:
            self._refuse(session, item, str(exc))
            return
        item.status, item.run_id, item.started_at = "running", run.id, utc_now()
        store.bump(session)
        session.commit()

    def _refuse(self, session: Session, item: QueueItem, why: str) -> None:
        item.status, item.ended_at = "refused", utc_now()
        item.reason = f"refused when it was to start: {why}"[:2000]
        self._after_item(session, item)

    def _follow(self, session: Session, item: QueueItem) -> None:
        run = None if item.run_id is None else crud.get_run(session, run_id=item.run_id)
        if run is not None and run.status in LIVE_STATUSES:
            return
        item.status = "failed" if run is None else run.status
        item.reason = "its run was deleted" if run is None else run.reason
        item.ended_at = (run.ended_at if run is not None else None) or utc_now()
        self._after_item(session, item)

    def _after_item(self, session: Session, item: QueueItem) -> None:
        row = store.state(session)
        failed = item.status in FAILED_STATUSES
        if row.state == "running" and row.stop_pending:
            store.bump(session, state="idle", stop_pending=False,
                       reason=f"stopped after {said(item)}, as asked")  # fmt: skip
        elif row.state == "running" and failed and row.on_failure == "stop":
            why = f"stopped: {said(item)} ended {item.status}: {item.reason}"[:2000]
            store.bump(session, state="idle", reason=why)
            self.notify("queue_stopped", why)
        else:
            store.bump(session)
        session.commit()
        if store.count_history(session) > self.history_max:
            store.trim_history(session, self.history_max)
            session.commit()
        self._wake.set()  # the next item at once, not a poll later
