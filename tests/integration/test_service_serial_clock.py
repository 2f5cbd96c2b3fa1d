"""One clock on the serial rig through the service (issue 8, item 6): the worker's pacer paces
the run and the SerialRig only services its line, so at 18, 50 and 100 Hz on the emulator the
achieved rate is within 1 % of the request, deadlines are met (before: every one was missed,
since the rig and the pacer both waited), and a stop acts within one period.

The bound on missed deadlines here is 5 %, wide of the "every one" it guards against, because CI
machines are shared: a handful of late steps at 100 Hz is the neighbours', not the pacer's. The
figure itself (well under 0.5 % on a quiet machine) comes from bench/bench_one_clock.py."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import pytest

# Alone: the achieved rate within 1 %, missed deadlines under 5 % and a stop within one period
# are wall-time bounds that other tests on the same cores would break.
pytestmark = pytest.mark.alone

if TYPE_CHECKING:
    from harness import ServiceFactory, StartEmulator


@pytest.mark.parametrize(("rate_hz", "duration_s"), [(18.0, 6.0), (50.0, 4.0), (100.0, 4.0)])
def test_one_clock_paces_the_serial_rig(
    service_factory: ServiceFactory, start_emulator: StartEmulator, rate_hz: float,
    duration_s: float,
) -> None:  # fmt: skip
    emulator = start_emulator()
    service = service_factory(env={"ANTRUM_RIG": "serial", "ANTRUM_SERIAL_PORT": emulator.port})
    run = service.start_run(object="none", duration_s=duration_s, rate_hz=rate_hz)
    ended = service.wait_run(run["id"], timeout_s=duration_s + 30)
    assert ended["status"] == "completed", ended["reason"]
    last = service.client.get("/api/status").json()["loop"]["last_run"]
    steps = last["paced_steps"]
    assert ended["n_samples"] == round(duration_s * rate_hz)
    assert last["achieved_rate_hz"] == pytest.approx(rate_hz, rel=0.01), last
    assert last["missed_deadlines"] < 0.05 * steps, last

    live = service.start_run(object="none", duration_s=60.0, rate_hz=rate_hz)
    service.wait_steps(live["id"], 10)
    t0 = time.monotonic()
    stopped = service.client.post(f"/api/runs/{live['id']}/stop").json()
    answered_s = time.monotonic() - t0
    assert stopped["status"] == "stopped"
    stop_ms = service.client.get("/api/status").json()["loop"]["last_run"]["stop_latency_ms"]
    assert stop_ms < 1e3 / rate_hz, (stop_ms, answered_s)  # within one period of the request
