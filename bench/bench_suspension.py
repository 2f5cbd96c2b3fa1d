"""Suspensions and the queue, the figures issue 24 asks for, on the real server and worker:

- a real-time 100 Hz run on the simulated rig with a scheduled link loss (2 s at t = 6 s),
  beside the same run without it, in one session: the time from the fault to the rig vented
  (the suspend event's rig time less the fault's; the vent is applied in that step), from the
  condition clearing to the run resumed (the suspension's time plus what it held, less the
  fault's end; resume_after_s = 1 s), and
  the deadlines the 100 Hz pacer missed over each whole run;
- a queue of three short protocol runs with the server SIGKILLed during the second and started
  again: the queue's state, the history and what is still queued.

Prints figures; asserts nothing. Usage: python bench/bench_suspension.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from harness import Service  # noqa: E402

RATE_HZ = 100.0
AT_S, DOWN_S, RESUME_AFTER_S = 6.0, 2.0, 1.0
RUN = {"object": "gelatin-round", "mode": "custom", "rate_hz": RATE_HZ, "duration_s": 16.0,
       "realtime": True, "trajectory": {"frequency_hz": 0.2}}  # fmt: skip
STEPS = [
    {"kind": "wave", "name": "wave", "duration_s": 3.0, "amplitude_m": 0.01, "frequency_hz": 0.5}
]


def missed_deadlines(service: Service, run_id: int) -> int:
    last = service.get("/api/status")["loop"].get("last_run") or {}
    assert last.get("run_id") == run_id, last
    return int(last["missed_deadlines"])


def suspended_run(service: Service, faulty: bool) -> dict[str, Any]:
    faults = [{"kind": "link_lost", "at_s": AT_S, "duration_s": DOWN_S}] if faulty else []
    run = service.start_run(**RUN, simulation={"faults": faults},
                            suspension={"resume_after_s": RESUME_AFTER_S})  # fmt: skip
    ended = service.wait_run(run["id"], timeout_s=120)
    figures: dict[str, Any] = {"status": ended["status"]}
    figures["missed"] = missed_deadlines(service, run["id"])
    figures["steps"] = ended["n_samples"]
    if faulty:
        (suspend,) = service.events(run["id"], "suspend", at_least=1)
        (resume,) = service.events(run["id"], "resume", at_least=1)
        figures["to_vented_ms"] = (suspend["t_s"] - AT_S) * 1e3
        # a lost link holds at its step (no step while it lasts: run time stands still), so
        # the resume came held_s after the suspension, on the rig's clock
        figures["to_resumed_s"] = suspend["t_s"] + resume["data"]["held_s"] - (AT_S + DOWN_S)
        figures["held_s"] = resume["data"]["held_s"]
    return figures


def queue_after_a_kill(folder: Path) -> None:
    db = folder / "queue.db"
    service = Service(db).start()
    items = [{"name": f"protocol run {i + 1}", "request": {
        "protocol": {"name": f"short {i + 1}", "steps": STEPS}, "object": "none",
        "rate_hz": 25.0, "realtime": True}} for i in range(3)]  # fmt: skip
    added = service.client.post("/api/queue/items", json={"items": items})
    assert added.status_code == 201, added.text
    service.client.post("/api/queue/start", json={})
    deadline = time.monotonic() + 60
    while True:
        current = service.get("/api/queue")["current"]
        if current and current["name"] == "protocol run 2" and current["run_id"]:
            break
        assert time.monotonic() < deadline, "the second item did not start"
        time.sleep(0.05)
    time.sleep(1.0)
    service.kill()
    again = Service(db).start()
    try:
        queue = again.get("/api/queue")
        history = again.get("/api/queue/history")["items"]
        print(f"after a SIGKILL during item 2 and a restart: state {queue['state']} "
              f"({queue['reason']}); history (last first): "
              + ", ".join(f"{h['name']} {h['status']}" for h in history)
              + f"; still queued: {[i['name'] for i in queue['items']]}")  # fmt: skip
        run = again.get(f"/api/runs/{history[0]['run_id']}")
        print(f"  item 2's run #{run['id']}: {run['status']}, {run['n_samples']} steps kept")
    finally:
        again.close()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        service = Service(folder / "antrum.db").start()
        try:
            rows: dict[bool, list[dict[str, Any]]] = {False: [], True: []}
            for _ in range(args.repeats):
                for faulty in (False, True):
                    rows[faulty].append(suspended_run(service, faulty))
        finally:
            service.close()
        med = statistics.median
        plain, held = rows[False], rows[True]
        print(f"100 Hz real-time runs of 16 s, median of {args.repeats}:")
        print(f"  without a fault: missed deadlines {med(r['missed'] for r in plain):g}, "
              f"{[r['status'] for r in plain]}")  # fmt: skip
        print(f"  with a {DOWN_S:g} s link loss at {AT_S:g} s: missed deadlines "
              f"{med(r['missed'] for r in held):g}, fault -> vented "
              f"{med(r['to_vented_ms'] for r in held):.1f} ms (a period: {1e3 / RATE_HZ:g} ms), "
              f"clear -> resumed {med(r['to_resumed_s'] for r in held):.3f} s (resume_after_s "
              f"{RESUME_AFTER_S:g} s), held {med(r['held_s'] for r in held):.2f} s, "
              f"{[r['status'] for r in held]}")  # fmt: skip
        queue_after_a_kill(folder)


if __name__ == "__main__":
    main()
