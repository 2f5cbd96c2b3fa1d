"""The server's record of the live run: what the run manager holds in its live slot and the
worker's output updates as samples arrive (the worker's own is backend.worker.loop_state)."""

from __future__ import annotations

import threading
from dataclasses import dataclass


@dataclass
class LiveRun:
    run_id: int
    rate_hz: float
    #: whether the run plays a protocol (its steps switch the wave: no live mode switch)
    protocol: bool = False
    steps_received: int = 0
    #: the run time (the loop's clock, s) of the last step received, None before the first
    last_t_s: float | None = None
    next_stream_t_s: float = 0.0
    #: (status, reason) the server decided, used if the worker dies before saying (e-stop kill,
    #: storage abort)
    override: tuple[str, str] | None = None
    ended: bool = False
    done: threading.Event | None = None

    @property
    def run_time_s(self) -> float:
        """The run time (s) an event made now carries: that of the last step received, 0 before
        the first."""
        return self.last_t_s or 0.0
