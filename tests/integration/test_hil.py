"""The hardware-in-the-loop harness: the production .elf on simavr behind a pty, the board's
I2C parts, valve pins and bellow plant, the line's real baud rates, and simulated time in step
with wall time. `antrum hil` starts it as `antrum emulator` starts the emulator."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ctrl_c import default_sigint
from hil_support import StartHil

from hardware.errors import RigError
from hardware.serial.rig import SerialRig

# Alone: simavr runs the .elf in step with wall time (a real-time harness); its
# pacing and the host's deadlines need the cores to themselves.
pytestmark = pytest.mark.alone


# The bellow model (docs/model.md section 2) at rest under a chamber pressure p: A_b p = k(x) x.
AREA_M2, K0, K2 = 3.318e-5, 60.0, 5.0e4


def static_disp_m(pressure_pa: float) -> float:
    return float(np.roots([K2, 0.0, K0, -AREA_M2 * pressure_pa]).real.max())


def test_boots_the_production_elf_and_handshakes(start_hil: StartHil, production_elf: Path) -> None:
    hil = start_hil()
    with SerialRig(hil.port) as rig:
        hello = rig.hello
        r = rig.read()
    # What board.h configures, announced by the binary itself.
    assert hello.firmware_version == (1, 0, 0) and hello.protocol_version == 1
    assert hello.n_bellows == 5 and hello.stream_hz == 100 and hello.has_pressure is False
    assert r.pressure_pa is None
    assert np.allclose(r.disp_m, 0.0, atol=5e-6) and np.allclose(r.force_n, 0.0)  # at rest
    boot = hil.event_fields("boot")[0]
    assert boot["elf"] == str(production_elf) and boot["value"] == "16000000"
    # Serial.begin(115200) on 16 MHz: UBRR0 16 with U2X0 (HardwareSerial's choice).
    uart = hil.event_fields("uart0")[0]
    assert (uart["ubrr"], uart["u2x"], uart["frame"]) == ("16", "1", "8N1")
    assert float(uart["baud"]) == pytest.approx(16e6 / (8 * 17))
    assert float(uart["error_pct"]) == pytest.approx(100 * (16e6 / 136 / 115200 - 1), abs=1e-3)
    assert hil.event_fields("host_baud")[-1]["value"] == "115200"
    # Wire.setClock(400000): TWBR 12, so SCL = 16 MHz / (16 + 2 x 12) = 400 kHz.
    assert hil.event_fields("twi_clock")[-1]["value"] == "400000"
    assert hil.event_fields("valves_vented"), "boots vented"


def test_the_sensors_read_the_plant_through_the_boards_calibration(start_hil: StartHil) -> None:
    """50 kPa set-points reach the pins as PWM duty (1333 of the 4000 steps of valve_pins.h,
    in fast PWM on the 16-bit timers); the plant settles where the model says for the pressure
    that duty maps to, and the VCNL4040 reading says the same through HELLO's calibration
    (2 um a count)."""
    hil = start_hil("--log-pins")
    with SerialRig(hil.port) as rig:
        for _ in range(100):  # 2 s: 10 pressure time constants
            rig.read()
            rig.command(np.full(5, 50e3))
            rig.advance(0.02)
        r = rig.read_next()
    pins = {int(f["bellow"]): f for f in hil.event_fields("pin") if f["valve"] == "inflate"}
    for i in range(5):
        duty = float(pins[i]["duty"])
        assert (pins[i]["drive"], pins[i]["ocr"], pins[i]["top"]) == ("fast", "1332", "3999")
        assert duty == pytest.approx(1333 / 4000, abs=1e-6)  # OCR + 1 of TOP + 1
        assert r.disp_m[i] == pytest.approx(static_disp_m(duty * 150e3), abs=6e-6)


def test_simulated_time_keeps_step_with_wall_time(start_hil: StartHil) -> None:
    """Never ahead of the wall clock, and honest when behind: what the host sees of the device
    clock is what the harness reports (its ratio, the time it dropped). How fast simavr runs
    on this machine is bench/bench_hil.py's figure, not a test's."""
    hil = start_hil()
    with SerialRig(hil.port) as rig:
        r0, h0 = rig.read(), time.monotonic()
        while time.monotonic() - h0 < 3.0:
            rig.read()
            rig.advance(0.02)
        r1, h1 = rig.read_next(), time.monotonic()
    hil.stop()
    device_s, host_s = r1.t_s - r0.t_s, h1 - h0
    pace = hil.event_fields("pace")[-1]
    print(f"\ndevice clock {device_s:.3f} s over {host_s:.3f} s host time; harness {pace}")
    # The pacer sleeps whenever simulated time leads: one SENSORS period and its transmission
    # of slack (each reading is that old at most), and one lag it may still catch up.
    slack_s = 0.010 + 0.004
    assert device_s <= host_s + slack_s
    # Behind by no more than the harness says it dropped, plus the lag it was catching up.
    behind_s = host_s - device_s
    assert behind_s <= float(pace["dropped_ms"]) / 1e3 + float(pace["max_lag_ms"]) / 1e3 + slack_s
    assert float(pace["ratio"]) <= 1.0 + 1e-3


@pytest.mark.parametrize(
    ("host_baud", "survives"),
    [(113000, True), (110000, False)],
    ids=["4.1%-apart-survives", "6.9%-apart-garbles"],
)
def test_a_baud_mismatch_beyond_the_receivers_tolerance_garbles_frames(
    start_hil: StartHil, host_baud: int, survives: bool
) -> None:
    """The line model is bit-level: the AVR's 117 647 Bd against a host 4.1 % slower still
    reads (its 16x receiver tolerates about 4.5 %), 6.9 % slower it does not; the 2.1 % of a
    115 200 Bd host (every other test) has twice the margin."""
    hil = start_hil("--host-baud", str(host_baud))
    if survives:
        with SerialRig(hil.port, handshake_timeout_s=1.0) as rig:
            rig.read_next()
    else:
        with pytest.raises(RigError):
            SerialRig(hil.port, handshake_timeout_s=0.5, max_reconnects=0)
    hil.stop()
    link = hil.event_fields("host_baud")[-1]
    summary = hil.event_fields("summary")[-1]
    assert link["within_windows"] == ("1" if survives else "0")
    garbled = int(summary["garbled_to_host"]) + int(summary["garbled_to_avr"])
    assert (garbled == 0) == survives, summary


def test_bad_flag_is_refused(hil_binary: Path, production_elf: Path) -> None:
    out = subprocess.run(
        [str(hil_binary), "--elf", str(production_elf), "--bogus", "1"],
        capture_output=True,
        text=True,
        timeout=10,
    )
    assert out.returncode == 2 and "bad option or value: --bogus" in out.stderr
    out = subprocess.run([str(hil_binary)], capture_output=True, text=True, timeout=10)
    assert out.returncode == 2 and "--elf PATH is required" in out.stderr


def test_antrum_hil_prints_the_port_first_and_stops_on_ctrl_c(hil_binary: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "backend.cli.main", "hil"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/pts/")
        with SerialRig(port) as rig:
            assert rig.hello.stream_hz == 100  # the sketch's, not the emulator's 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
    finally:
        proc.kill()
        proc.wait()
