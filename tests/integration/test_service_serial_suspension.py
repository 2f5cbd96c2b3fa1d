"""A real link loss on the serial rig, through the service: the board behind a stable port path
(a symlink, as /dev/serial/by-id/… names a board), the firmware emulator or the firmware binary
itself on simavr (the HIL harness), is killed mid-run; the run suspends (link_lost, the rig held
vented: the firmware's watchdog, and the new board boots vented), a new board is started behind
the same path, the rig reconnects and the run resumes at the start of its cycle and completes,
the held span in its metrics. Prints the time from the fault to the suspension and from the
link's return to the resume."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest
from stored import read_samples

from hardware.firmware.host.launcher import StablePort

if TYPE_CHECKING:
    from harness import Service, ServiceFactory

# Alone: the emulator runs in real time and the times printed are wall times.
pytestmark = pytest.mark.alone

RATE_HZ = 25.0
RESUME_AFTER_S = 1.0
DOWN_S = 1.5  # how long no board answers behind the path


def suspension(service: Service) -> dict[str, Any] | None:
    held: dict[str, Any] | None = service.get("/api/status")["loop"].get("suspension")
    return held


def wait_for(what: str, check: Any, timeout_s: float = 20.0) -> float:
    """Poll `check` every 20 ms until true; the wall time it took (s)."""
    start = time.monotonic()
    while not check():
        assert time.monotonic() - start < timeout_s, f"{what} did not happen in {timeout_s} s"
        time.sleep(0.02)
    return time.monotonic() - start


@pytest.mark.parametrize("board", ["emulator", "firmware on simavr"])
def test_a_lost_serial_link_suspends_and_resumes_on_the_board_started_again(
    service_factory: ServiceFactory, request: pytest.FixtureRequest, tmp_path: Path, board: str
) -> None:
    start_board = request.getfixturevalue("start_emulator" if board == "emulator" else "start_hil")
    port = StablePort(tmp_path / "ttyANTRUM")
    first = start_board()
    port.point_at(first.port)
    service = service_factory(env={"ANTRUM_RIG": "serial", "ANTRUM_SERIAL_PORT": str(port.path)})
    run = service.start_run(
        object="none", mode="custom", duration_s=12.0, rate_hz=RATE_HZ,
        trajectory={"frequency_hz": 0.2}, suspension={"resume_after_s": RESUME_AFTER_S},
    )  # fmt: skip
    wait_for("3 s of the run", lambda: service.get("/api/status")["loop"].get("t_s", 0) >= 3.0)

    first.kill()  # the board gone mid-run: nothing closed cleanly
    to_suspended = wait_for("the suspension", lambda: suspension(service) is not None)
    held = suspension(service)
    assert held is not None and held["condition"] == "link_lost" and held["vent"], held
    time.sleep(DOWN_S)
    assert suspension(service) is not None  # no board behind the path: still held

    second = start_board()
    port.point_at(second.port)
    to_resumed = wait_for("the resume", lambda: suspension(service) is None)
    print(
        f"\n{board}: serial link lost -> run suspended in {to_suspended * 1e3:.0f} ms; board "
        f"back -> run resumed in {to_resumed * 1e3:.0f} ms (resume_after_s = {RESUME_AFTER_S:g} s)"
    )
    assert to_resumed >= RESUME_AFTER_S  # clear for resume_after_s first
    if board == "emulator":
        assert second.events[:1] == ["vent_boot"]  # the new board came up vented

    ended = service.wait_run(run["id"], timeout_s=60)
    assert ended["status"] == "completed", ended["reason"]
    (suspend,) = service.events(run["id"], "suspend", at_least=1)
    (resume,) = service.events(run["id"], "resume", at_least=1)
    assert suspend["data"]["condition"] == "link_lost"
    assert resume["data"]["held_s"] >= DOWN_S + RESUME_AFTER_S
    metrics = ended["metrics"]
    assert metrics["held_s"] == pytest.approx(resume["data"]["held_s"])
    assert metrics["held_spans_steps"] == [[suspend["data"]["step"], resume["data"]["step"]]]
    # the held span stored no steps (no board to read); the run still ran its 12 s of wave,
    # lengthened by the part of the cycle played again
    steps, _t, _fields = read_samples(service.db_path, run["id"])
    held_steps = (steps >= suspend["data"]["step"]) & (steps < resume["data"]["step"])
    assert not held_steps.any()
    assert steps.size == round(12.0 * RATE_HZ) + resume["data"]["extended_steps"]
    cycle_s = 1 / 0.2
    at_s = suspend["data"]["step"] / RATE_HZ
    assert resume["data"]["extended_steps"] == round(
        (at_s - cycle_s * math.floor(at_s / cycle_s)) * RATE_HZ
    )
