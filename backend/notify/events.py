"""Which happenings reach the lab, and in which words: an e-stop, a run that ended aborted or
failed, a protocol hold that waits for the operator, the queue's end or stop (and, as they
come, suspensions and resumes)."""

from __future__ import annotations

from typing import Any

from backend.notify.notifier import Notice

#: Run ends the lab hears of (a completed or stopped run is what was asked for).
NOTIFIED_ENDS = ("aborted", "failed", "interrupted")


def notice_for_event(
    kind: str, message: str, run_id: int | None, data: dict[str, Any] | None
) -> Notice | None:
    """The notice of a stored event, or None for events the lab is not told of."""
    where = "" if run_id is None else f"run {run_id}: "
    if kind == "estop":
        return Notice("estop", f"Antrum: emergency stop ({where.rstrip(': ') or 'no run'})",
                      message, run_id)  # fmt: skip
    if kind == "step" and data and data.get("waits"):
        title = f"Antrum: {where}waiting for the operator at {data.get('name')!r}"
        body = f"{message}. {data.get('note') or ''}".strip()
        return Notice("hold", title, body, run_id)
    if kind in ("suspend", "resume"):
        return Notice(kind, f"Antrum: {where}{kind}d", message, run_id)
    return None


def notice_for_end(run_id: int, status: str, reason: str) -> Notice | None:
    """The notice of a run's end, or None for an end that was asked for."""
    if status not in NOTIFIED_ENDS:
        return None
    return Notice(status, f"Antrum: run {run_id} {status}", reason or status, run_id)


def notice_for_queue(about: str, text: str) -> Notice:
    return Notice(about, f"Antrum: the run queue {'ended' if about == 'queue_end' else 'stopped'}",
                  text)  # fmt: skip
