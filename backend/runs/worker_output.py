"""What the server does with each message from the worker (dispatched with `match`): samples
to the writer, the stream and the 3D view; events to the writer and the stream; a run's start
and end to the writer (through the manager, which owns the live slot); status to the stream."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from backend.db.models import utc_now
from backend.runs.live_output import decimate, push_view, samples_message
from backend.storage.write_ops import EventOp, RunUpdateOp
from backend.worker.messages import Ended, Message, Samples, Started, Status, WorkerEvent

if TYPE_CHECKING:
    from backend.runs.manager import RunManager


class WorkerOutput:
    def __init__(self, manager: RunManager, stream_dt_s: float) -> None:
        self.manager = manager
        self.stream_dt_s = stream_dt_s

    def on_message(self, message: Message) -> None:
        match message:
            case Samples(run_id=run_id, start_step=start, batch=batch, sent_wall_s=sent):
                self.on_samples(run_id, start, batch, sent)
            case WorkerEvent(t_s=t_s, kind=kind, message=text, run_id=run_id, data=data):
                self.on_event(t_s=t_s, kind=kind, message=text, run_id=run_id, data=data)
            case Started(run_id=run_id):
                values = {"status": "running", "started_at": utc_now()}
                self.manager.writer.put(RunUpdateOp(run_id, values))
            case Ended(run_id=run_id, status=status, reason=reason, steps=steps):
                self.manager.end_live(run_id, status, reason, steps)
            case Status(status=status):
                self.manager.loop_status = status
                self.manager.loop_status_s = time.monotonic()
                self.manager.hub.publish({"type": "status", **status})

    def on_samples(self, run_id: int, start: int, batch: Any, sent: float) -> None:
        manager = self.manager
        manager.writer.put_samples(run_id, start, batch)
        live = manager.live
        if live is not None and live.run_id == run_id:
            live.steps_received = start + batch.shape[0]
            live.last_t_s = float(batch[-1, 0])
            keep, live.next_stream_t_s = decimate(
                batch[:, 0], live.next_stream_t_s, self.stream_dt_s
            )
            if keep and manager.hub.n_clients:
                manager.hub.publish(samples_message(run_id, start, batch, keep, sent))
        if manager.view is not None:
            push_view(manager.view, batch)

    def on_event(
        self,
        *,
        t_s: float | None,
        kind: str,
        message: str,
        run_id: int | None,
        data: dict[str, Any] | None,
    ) -> None:
        self.manager.writer.put(
            EventOp(t_s=t_s, kind=kind, message=message, run_id=run_id, data=data)
        )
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
        self.manager.hub.publish(
            {
                "type": "event",
                "run_id": run_id,
                "t_s": t_s,
                "kind": kind,
                "message": message,
                "data": data,
            }
        )

    def publish_run(self, run_id: int, status: str, reason: str, steps: int | None) -> None:
        self.manager.hub.publish(
            {
                "type": "run",
                "run_id": run_id,
                "status": status,
                "reason": reason,
                "n_samples": steps,
            }
        )
