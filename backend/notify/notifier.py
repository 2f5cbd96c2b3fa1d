"""Notifications through Apprise (one URL per target: mailto://, ntfy://, slack://, matrix://,
json:// for a plain webhook, …), sent by a thread of their own from a bounded queue.

Nothing on the rig path waits for one: `offer` puts a message on the queue without blocking
(a full queue drops it and counts the drop), and only this thread talks to the targets, so a
target that hangs or fails delays other notifications, never a vent, a sample or a request.
Each notification's outcome is recorded as an event of kind `notification` (what it was about,
whether every target took it, how long it took, the targets named without their secrets).
Apprise was chosen over our own per-service clients: one URL setting reaches some hundred
services, with their authentication, retries and time-outs already written and maintained.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

log = logging.getLogger(__name__)

#: Most notifications waiting to be sent; beyond it they are dropped (and counted).
MAX_PENDING = 100
#: The event kind every outcome is recorded as.
KIND = "notification"

Record = Callable[[str, int | None, dict[str, Any]], None]


@dataclass(frozen=True)
class Notice:
    """What happened (`about`: estop, aborted, failed, hold, queue_end, …), the title and
    body sent, and the run it is about (None: the queue's or none)."""

    about: str
    title: str
    body: str
    run_id: int | None = None


def target_name(url: str) -> str:
    """A target without its secrets: the scheme and the host ("slack://", "json://lab:8080")."""
    parts = urlsplit(url)
    host = parts.hostname or ""
    port = f":{parts.port}" if parts.port else ""
    return f"{parts.scheme}://{host}{port}"


class Notifier:
    """Sends Notices to every Apprise URL given (none: offer does nothing) and records each
    outcome with `record(message, run_id, data)`."""

    def __init__(self, urls: list[str], record: Record) -> None:
        self.urls = list(urls)
        self.record = record
        self.dropped = 0
        self.sent = 0
        self._pending: queue.Queue[Notice | None] = queue.Queue(maxsize=MAX_PENDING)
        self._thread: threading.Thread | None = None
        if self.urls:
            self._thread = threading.Thread(target=self._run, name="antrum-notify", daemon=True)
            self._thread.start()

    def offer(self, notice: Notice) -> None:
        """Queue a notice; never blocks (a full queue drops it, counted in `dropped`)."""
        if self._thread is None:
            return
        try:
            self._pending.put_nowait(notice)
        except queue.Full:
            self.dropped += 1

    def close(self, timeout_s: float = 2.0) -> None:
        if self._thread is None:
            return
        with contextlib.suppress(queue.Full):  # full: a daemon thread ends with the process
            self._pending.put_nowait(None)
        self._thread.join(timeout_s)

    def _run(self) -> None:
        import apprise  # here: its import (plugins) costs the server's start nothing

        targets = apprise.Apprise()
        names = []
        for url in self.urls:
            if targets.add(url):
                names.append(target_name(url))
            else:
                log.error("notification target %s is not a URL Apprise takes", target_name(url))
        while True:
            notice = self._pending.get()
            if notice is None:
                return
            start = time.perf_counter()
            try:
                ok, error = bool(targets.notify(title=notice.title, body=notice.body)), ""
            except Exception as exc:  # a plugin's own failure is an outcome, not a crash
                ok, error = False, f"{type(exc).__name__}: {exc}"
            elapsed_ms = (time.perf_counter() - start) * 1e3
            self.sent += 1
            data = {
                "about": notice.about,
                "ok": ok,
                "targets": names,
                "elapsed_ms": round(elapsed_ms, 1),
                "error": error or (None if ok else "a target did not take it (see the log)"),
                "dropped_before": self.dropped,
            }
            said = "sent" if ok else "not delivered"
            self.record(f"notification {said}: {notice.title}", notice.run_id, data)
