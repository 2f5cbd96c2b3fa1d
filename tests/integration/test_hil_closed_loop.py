"""Closed loops through the real firmware binary: `antrum simulate --rig serial` on the harness's
pty runs the paper's trajectory (full 20.8 mm stroke at 0.1 Hz) at 18 and 50 Hz, and tracks
within 20 % of the same run on the host-built emulator configured as the board is (100 Hz
stream, no pressure sensor). The two runs go one after the other: each is real time, and two
controllers at once on a loaded two-core machine miss deadlines that neither misses alone."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import pytest
from hil_support import StartHil

from hardware.serial.emulator import EmulatorProcess

pytest_plugins = ["hil_fixtures"]

DURATION_S = 20.0  # two reference cycles; the metrics discard the first


def simulate(port: str, rate_hz: float) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "backend.cli", "simulate", "--rig", "serial", "--port", port,
           "--mode", "custom", "--admittance", "on", "--duration-s", str(DURATION_S),
           "--rate-hz", str(rate_hz), "--json"]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=DURATION_S + 60)
    assert out.returncode == 0, out.stderr
    run: dict[str, Any] = json.loads(out.stdout)["on"]
    return run


@pytest.mark.slow
@pytest.mark.parametrize("rate_hz", [18.0, 50.0])
def test_the_papers_trajectory_through_the_real_binary(
    start_hil: StartHil, start_emulator: Any, rate_hz: float
) -> None:
    hil = start_hil()
    on_hil = simulate(hil.port, rate_hz)
    hil.stop()
    emu: EmulatorProcess = start_emulator("--stream-hz", "100", "--no-pressure-sensor")
    on_emu = simulate(emu.port, rate_hz)
    figures = {k: (on_hil[k], on_emu[k]) for k in ("achieved_rate_hz", "tracking_rms_m")}
    print(f"\n{rate_hz:g} Hz (hil, emulator): {figures}; harness {hil.event_fields('pace')[-1]}")

    assert on_hil["samples"] == round(DURATION_S * rate_hz)
    assert on_hil["achieved_rate_hz"] == pytest.approx(rate_hz, rel=0.01)
    assert on_hil["dropped_frames"] == 0
    assert on_hil["tracking_rms_m"] == pytest.approx(on_emu["tracking_rms_m"], rel=0.20)
    assert on_hil["tracking_rms_m"] < 2e-3  # and it tracks: 20.8 mm strokes within 2 mm RMS
    # The harness read every frame on the line with the firmware core's parser: none were
    # corrupt either way, no character was garbled, the firmware sent no FAULT (no BAD_FRAME,
    # no watchdog vent) and never reset.
    s = hil.event_fields("summary")[-1]
    assert s["device_bad"] == s["host_bad"] == "0", s
    assert s["garbled_to_host"] == s["garbled_to_avr"] == "0", s
    assert s["faults"] == "0" and s["resets"] == "0", s
    # One handshake, and SENSORS at the sketch's 100 Hz of the AVR's own time throughout.
    assert s["hellos"] == "1"
    streamed_s = float(s["t_s"]) - float(hil.event_fields("device_hello")[0]["t_s"])
    assert int(s["sensors"]) / streamed_s == pytest.approx(100.0, rel=0.01)
