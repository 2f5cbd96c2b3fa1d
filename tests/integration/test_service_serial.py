"""The service on the serial rig: the firmware emulator on a pty stands in for the Arduino."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from harness import ServiceFactory, StartEmulator


def test_a_run_on_the_serial_rig_through_the_api(
    service_factory: ServiceFactory, start_emulator: StartEmulator
) -> None:
    emulator = start_emulator()
    service = service_factory(env={"ANTRUM_RIG": "serial", "ANTRUM_SERIAL_PORT": emulator.port})
    run = service.start_run(object="none", mode="custom", duration_s=2.0, rate_hz=50.0)
    ended = service.wait_run(run["id"], timeout_s=30)
    assert ended["status"] == "completed", ended["reason"]
    assert ended["n_samples"] == 100 and ended["config"]["rig"] == "serial"
    (start,) = [
        e
        for e in service.client.get(f"/api/runs/{run['id']}/events").json()
        if e["kind"] == "start"
    ]
    assert "serial" in start["message"]
    status = service.client.get("/api/status").json()
    assert status["rig"]["kind"] == "serial"  # the worker keeps the serial rig open between runs
    idle = service.client.post("/api/estop").json()  # idle: the open serial rig is vented
    assert (idle["vent_confirmed"], idle["worker_killed"], idle["outcome"]) == (
        True,
        False,
        "vented",
    )
    assert idle["aborted_run_id"] is None and idle["rig"] == "serial"
