"""The live stream (WebSocket /api/stream) as an iterator of one run's samples.

The stream carries every client's messages (backend.runs.live_output, worker_output):
`samples` (decimated to the stream's rate: its `step` says which control steps), `event`,
`run` (a run's status, its end) and `status`. `live(run)` keeps the run's samples, one
LiveSample a control step, and ends when the stream says the run has ended."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from backend.runconfig.model import LIVE_STATUSES
from loop.closed_loop import SAMPLE_FIELDS

Five = tuple[float, float, float, float, float]


@dataclass(frozen=True)
class LiveSample:
    """One streamed control step of a run: its step, run time (s) and each signal per
    bellow 0..4 (SI units), as the export's columns name them; sent_wall_s: when the server
    sent it (time.time() on its clock)."""

    run_id: int
    step: int
    t_s: float
    ref_m: Five
    admit_ref_m: Five
    disp_m: Five
    vel_m_s: Five
    force_n: Five
    pressure_cmd_pa: Five
    pressure_pa: Five
    sent_wall_s: float


@dataclass
class RunFollower:
    """What the stream's messages say of one run: its samples, and whether it has ended."""

    run_id: int
    ended: bool = False
    status: str | None = None

    def take(self, text: str) -> Iterator[LiveSample]:
        message: dict[str, Any] = json.loads(text)
        if message.get("run_id") != self.run_id:
            return
        kind = message.get("type")
        if kind == "run" and message.get("status") not in LIVE_STATUSES:
            self.ended, self.status = True, str(message.get("status"))
        if kind != "samples":
            return
        for i, step in enumerate(message["step"]):
            rows = {name: tuple(message[name][i]) for name in SAMPLE_FIELDS}
            yield LiveSample(
                run_id=self.run_id,
                step=int(step),
                t_s=float(message["t_s"][i]),
                sent_wall_s=float(message.get("sent_wall_s", 0.0)),
                **rows,
            )


def stream_url(url: str) -> str:
    """The stream's ws:// (or wss://) address of a service at http(s)://…"""
    base = "ws" + url[len("http") :] if url.startswith("http") else url
    return f"{base}/api/stream"
