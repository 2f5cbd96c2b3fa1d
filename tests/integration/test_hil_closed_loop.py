"""Closed loops through the real firmware binary: `antrum simulate --rig serial` on the harness's
pty runs the paper's trajectory (full 20.8 mm stroke at 0.1 Hz) at 18 and 50 Hz, beside the same
run on the host-built emulator configured as the board is (BOARD_EMULATOR_FLAGS: 100 Hz stream,
no pressure sensor, the valves' PWM steps, the proximity sensor's 5 ms readings).
The two runs go one after the other: each is real time, and two controllers at once on a loaded
two-core machine miss deadlines that neither misses alone.

The issue asks for tracking within 20 % of the emulator's; asserted for a run in which the
harness was scheduled throughout (its `pace` events report no dropped time) and so was the
emulator (no `late_wakeup` event, its loop at the rate asked for). When either was not, the
plant lived through that time but the firmware did not, so the pair does not compare the
firmware: that test is skipped with both figures. bench/bench_hil_tracking.py repeats the
pairs; hardware/firmware/README.md has the measurements."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

from hardware.firmware.host.emulator import EmulatorProcess, build_emulator
from hardware.firmware.host.hil import BOARD_EMULATOR_FLAGS, HilProcess, build_hil, firmware_elf

# Alone: simavr runs the .elf in step with wall time (a real-time harness), and the loops'
# rate within 1 % and the tracking comparison need the cores to themselves.
pytestmark = pytest.mark.alone

DURATION_S = 20.0  # two reference cycles; the metrics discard the first


def simulate(port: str, rate_hz: float) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "backend.cli.main", "simulate", "--rig", "serial", "--port", port,
           "--mode", "custom", "--admittance", "on", "--duration-s", str(DURATION_S),
           "--rate-hz", str(rate_hz), "--json"]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=DURATION_S + 60)
    assert out.returncode == 0, out.stderr
    run: dict[str, Any] = json.loads(out.stdout)["on"]
    return run


@dataclass
class Runs:
    rate_hz: float
    hil: dict[str, Any]
    emulator: dict[str, Any]
    harness: HilProcess
    emulator_late_ms: list[int]  # its late wake-ups: the process was not scheduled


@pytest.fixture(scope="module", params=[18.0, 50.0], ids=["18Hz", "50Hz"])
def runs(request: pytest.FixtureRequest) -> Iterator[Runs]:
    rate_hz = float(request.param)
    with HilProcess(build_hil(), firmware_elf()).start() as hil:
        on_hil = simulate(hil.port, rate_hz)
    with EmulatorProcess(build_emulator()).start(*BOARD_EMULATOR_FLAGS) as emu:
        on_emu = simulate(emu.port, rate_hz)
    late_ms = [int(f["value"]) for f in emu.event_fields("late_wakeup")]
    figures = {k: (on_hil[k], on_emu[k]) for k in ("achieved_rate_hz", "tracking_rms_m")}
    print(
        f"\n{rate_hz:g} Hz (hil, emulator): {figures}; harness {hil.event_fields('pace')[-1]}; "
        f"emulator's late wake-ups {late_ms} ms"
    )
    yield Runs(rate_hz, on_hil, on_emu, hil, late_ms)


@pytest.mark.slow
def test_the_papers_trajectory_through_the_real_binary(runs: Runs) -> None:
    on_hil, rate_hz = runs.hil, runs.rate_hz
    assert on_hil["samples"] == round(DURATION_S * rate_hz)
    assert on_hil["achieved_rate_hz"] == pytest.approx(rate_hz, rel=0.01)
    assert on_hil["dropped_frames"] == 0
    # It tracks the 20.8 mm strokes, within 5 % RMS (a sign or scale wrong anywhere between the
    # host's set-point and the plant is millimetres off).
    assert on_hil["tracking_rms_m"] < 1e-3
    # The harness read every frame on the line with the firmware core's parser: none were
    # corrupt either way, no character was garbled, the firmware sent no FAULT (no BAD_FRAME,
    # no watchdog vent) and never reset.
    s = runs.harness.event_fields("summary")[-1]
    assert s["device_bad"] == s["host_bad"] == "0", s
    assert s["garbled_to_host"] == s["garbled_to_avr"] == "0", s
    assert s["faults"] == "0" and s["resets"] == "0", s
    # One handshake, and SENSORS at the sketch's 100 Hz of the AVR's own time throughout.
    assert s["hellos"] == "1"
    streamed_s = float(s["t_s"]) - float(runs.harness.event_fields("device_hello")[0]["t_s"])
    assert int(s["sensors"]) / streamed_s == pytest.approx(100.0, rel=0.01)


@pytest.mark.slow
def test_tracking_within_20_percent_of_the_emulator(runs: Runs) -> None:
    hil_m, emu_m = runs.hil["tracking_rms_m"], runs.emulator["tracking_rms_m"]
    pace = runs.harness.event_fields("pace")[-1]
    figures = f"binary {hil_m * 1e3:.4f} mm, emulator {emu_m * 1e3:.4f} mm RMS"
    if float(pace["dropped_ms"]) > 0.0:
        pytest.skip(f"the harness fell behind wall time and dropped {pace['dropped_ms']} ms "
                    f"(load): {figures}")  # fmt: skip
    if runs.emulator_late_ms:
        pytest.skip(f"the emulator was not scheduled for {runs.emulator_late_ms} ms (load): "
                    f"{figures}")  # fmt: skip
    emu_rate_hz = runs.emulator["achieved_rate_hz"]
    if emu_rate_hz != pytest.approx(runs.rate_hz, rel=0.01):
        pytest.skip(f"the host ran the emulator's loop at {emu_rate_hz:.2f} Hz (load): {figures}")
    assert hil_m == pytest.approx(emu_m, rel=0.2), (hil_m, emu_m)
