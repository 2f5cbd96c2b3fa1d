"""WorkerOutput routes each worker message to the sinks it was given and to the live slot,
with no run manager behind it."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import numpy as np

from backend.runs.live_run import LiveRun
from backend.runs.worker_output import WorkerOutput
from backend.storage.write_ops import EventOp, RunUpdateOp
from backend.worker.messages import BATCH_COLUMNS, Ended, Samples, Started, Status, WorkerEvent

ROOT = Path(__file__).resolve().parents[4]


class Writer:
    def __init__(self) -> None:
        self.ops: list[Any] = []
        self.samples: list[tuple[int, int, int]] = []

    def put(self, op: Any) -> None:
        self.ops.append(op)

    def put_samples(self, run_id: int, start: int, batch: Any) -> None:
        self.samples.append((run_id, start, batch.shape[0]))


class Hub:
    n_clients = 1

    def __init__(self) -> None:
        self.messages: list[dict[str, Any]] = []

    def publish(self, message: dict[str, Any]) -> None:
        self.messages.append(message)


class Slot:
    def __init__(self, live: LiveRun | None) -> None:
        self.live = live
        self.statuses: list[dict[str, Any]] = []
        self.ends: list[tuple[int, str, str, int | None]] = []

    def status_received(self, status: dict[str, Any]) -> None:
        self.statuses.append(status)

    def end_live(self, run_id: int, status: str, reason: str, steps: int | None) -> None:
        self.ends.append((run_id, status, reason, steps))


def make(live: LiveRun | None = None) -> tuple[WorkerOutput, Writer, Hub, Slot]:
    writer, hub, slot = Writer(), Hub(), Slot(live)
    output = WorkerOutput(writer=writer, hub=hub, view=None, slot=slot, stream_dt_s=0.05)
    return output, writer, hub, slot


def test_samples_go_to_the_writer_update_the_live_record_and_stream():
    live = LiveRun(7, 100.0)
    output, writer, hub, _ = make(live)
    batch = np.zeros((10, BATCH_COLUMNS))
    batch[:, 0] = np.arange(10) * 0.01
    output.on_message(Samples(7, 20, batch, 0.0))
    assert writer.samples == [(7, 20, 10)]
    assert live.steps_received == 30 and live.last_t_s == 0.09
    assert [m["type"] for m in hub.messages] == ["samples"]


def test_events_status_start_and_end_reach_their_sinks():
    output, writer, hub, slot = make()
    output.on_message(WorkerEvent(t_s=1.5, kind="mode", message="m", run_id=3, data={"a": 1}))
    (op,) = writer.ops
    assert isinstance(op, EventOp)
    assert (op.t_s, op.kind, op.message, op.run_id, op.data) == (1.5, "mode", "m", 3, {"a": 1})
    assert hub.messages[-1] == {
        "type": "event",
        "run_id": 3,
        "t_s": 1.5,
        "kind": "mode",
        "message": "m",
        "data": {"a": 1},
    }
    output.on_message(Started(3, {}))
    assert isinstance(writer.ops[-1], RunUpdateOp) and writer.ops[-1].values["status"] == "running"
    output.on_message(Status({"state": "idle"}))
    assert slot.statuses == [{"state": "idle"}]
    assert hub.messages[-1] == {"type": "status", "state": "idle"}
    output.on_message(Ended(3, "completed", "", 40))
    assert slot.ends == [(3, "completed", "", 40)]


def test_worker_output_does_not_import_the_manager():
    """The manager builds WorkerOutput with its sinks; the import goes one way."""
    tree = ast.parse((ROOT / "backend/runs/worker_output.py").read_text())
    imported = {
        node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
    } | {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    }
    assert "backend.runs.manager" not in imported
