"""What the server does with each message from the worker (dispatched with `match`): samples
to the writer, the stream and the 3D view; events to the writer and the stream; a run's start
to the writer; status and a run's end to the live slot (the run manager's) and the stream.

WorkerOutput is given the sinks it writes to and the slot it reports to, and knows nothing of
the manager beyond that slot's three members (LiveSlot), so the two modules import one way."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from backend.db.models import utc_now
from backend.notify.events import notice_for_end, notice_for_event
from backend.notify.notifier import Notice
from backend.runs.live_output import View, decimate, push_view, samples_message
from backend.runs.live_run import LiveRun
from backend.runs.stream_hub import StreamHub
from backend.storage.write_ops import EventOp, RunUpdateOp
from backend.storage.writer import SampleWriter
from backend.worker.messages import Ended, Message, Samples, Started, Status, WorkerEvent


class LiveSlot(Protocol):
    """What the owner of the live slot (the run manager) shares with the worker's output: the
    live run's record, which samples update; where the worker's status goes; and the run's end,
    which the owner stores and then frees the slot."""

    @property
    def live(self) -> LiveRun | None: ...

    def status_received(self, status: dict[str, Any]) -> None: ...

    def end_live(self, run_id: int, status: str, reason: str, steps: int | None) -> None: ...


class WorkerOutput:
    def __init__(
        self,
        *,
        writer: SampleWriter,
        hub: StreamHub,
        view: View | None,
        slot: LiveSlot,
        stream_dt_s: float,
    ) -> None:
        self.writer = writer
        self.hub = hub
        self.view = view
        self.slot = slot
        self.stream_dt_s = stream_dt_s
        #: Where notices go (backend.notify.notifier.Notifier.offer: never blocks).
        self.notify: Callable[[Notice], None] | None = None

    def on_message(self, message: Message) -> None:
        match message:
            case Samples(run_id=run_id, start_step=start, batch=batch, sent_wall_s=sent):
                self.on_samples(run_id, start, batch, sent)
            case WorkerEvent(t_s=t_s, kind=kind, message=text, run_id=run_id, data=data):
                self.on_event(t_s=t_s, kind=kind, message=text, run_id=run_id, data=data)
            case Started(run_id=run_id):
                values = {"status": "running", "started_at": utc_now()}
                self.writer.put(RunUpdateOp(run_id, values))
            case Ended(run_id=run_id, status=status, reason=reason, steps=steps):
                self.slot.end_live(run_id, status, reason, steps)
            case Status(status=status):
                self.slot.status_received(status)
                self.hub.publish({"type": "status", **status})

    def on_samples(self, run_id: int, start: int, batch: Any, sent: float) -> None:
        self.writer.put_samples(run_id, start, batch)
        live = self.slot.live
        if live is not None and live.run_id == run_id:
            live.steps_received = start + batch.shape[0]
            live.last_t_s = float(batch[-1, 0])
            keep, live.next_stream_t_s = decimate(
                batch[:, 0], live.next_stream_t_s, self.stream_dt_s
            )
            if keep and self.hub.n_clients:
                self.hub.publish(samples_message(run_id, start, batch, keep, sent))
        if self.view is not None:
            push_view(self.view, batch)

    def on_event(
        self,
        *,
        t_s: float | None,
        kind: str,
        message: str,
        run_id: int | None,
        data: dict[str, Any] | None,
    ) -> None:
        self.writer.put(EventOp(t_s=t_s, kind=kind, message=message, run_id=run_id, data=data))
        self.publish_event(t_s=t_s, kind=kind, message=message, run_id=run_id, data=data)

    def publish_event(
        self,
        *,
        t_s: float | None,
        kind: str,
        message: str,
        run_id: int | None,
        data: dict[str, Any] | None,
    ) -> None:
        self.hub.publish(
            {
                "type": "event",
                "run_id": run_id,
                "t_s": t_s,
                "kind": kind,
                "message": message,
                "data": data,
            }
        )
        if self.notify is not None and (notice := notice_for_event(kind, message, run_id, data)):
            self.notify(notice)

    def publish_run(self, run_id: int, status: str, reason: str, steps: int | None) -> None:
        self.hub.publish(
            {
                "type": "run",
                "run_id": run_id,
                "status": status,
                "reason": reason,
                "n_samples": steps,
            }
        )
        if self.notify is not None and (notice := notice_for_end(run_id, status, reason)):
            self.notify(notice)
