"""Faults on the line and at the rig: each ends vented, with a specific error (or none, when
the fault is only counted), and with the emulator (the firmware) still running."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import numpy as np
import pytest
import serial

from hardware.errors import FrameError, RigConnectionError, SafetyLimitError
from hardware.firmware.host.emulator import EmulatorProcess
from hardware.serial.codec import (
    FLAG_VENTED,
    Command,
    Deframer,
    Fault,
    FaultCode,
    HelloRequest,
    Message,
    Sensors,
    decode_message,
    encode_message,
)
from hardware.serial.rig import SerialRig

# Alone: the watchdog's 250 ms (+20 ms device, +105 ms host), a dead emulator seen within 2 s
# and the reconnect budget are wall-time bounds.
pytestmark = pytest.mark.alone


StartEmulator = Callable[..., EmulatorProcess]


def run_cycles(rig: SerialRig, seconds: float, dt_s: float, pressure_pa: np.ndarray) -> np.ndarray:
    """Cycles for `seconds`, checking every reading is sane; the pressures read (n x 5, Pa)."""
    seen = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        r = rig.read()
        assert np.all(np.isfinite(r.disp_m)) and np.all(r.force_n >= 0)
        assert np.all(r.disp_m >= -2e-3 - 1e-9) and np.all(r.disp_m <= 31.2e-3 + 1e-9)
        seen.append(np.full(5, np.nan) if r.pressure_pa is None else r.pressure_pa)
        rig.command(pressure_pa)
        rig.advance(dt_s)
    return np.array(seen)


@pytest.mark.parametrize(
    "flags",
    [
        ("--garbage-rate", "0.3", "--bitflip-rate", "0.3", "--seed", "7"),
        ("--truncate-rate", "0.3", "--seed", "8"),
    ],
    ids=["garbage-and-bitflips", "truncated-frames"],
)
def test_a_noisy_line_is_counted_not_fatal(
    start_emulator: StartEmulator, flags: tuple[str, ...]
) -> None:
    emu = start_emulator(*flags)
    with SerialRig(emu.port) as rig:
        p = run_cycles(rig, 1.5, 0.02, np.full(5, 40e3))
        s = rig.stats
    assert s.frames_corrupt > 20 and s.frames_dropped > 20 and s.frames_ok > 50
    assert s.reconnects == 0
    assert np.allclose(p.max(axis=0), 40e3, rtol=0.02), (s, emu.event_lines())  # tracked
    assert np.all(p <= 40e3 * 1.001)  # and no corrupt frame slipped through as a reading
    assert emu.wait_for_event("vent_host") and emu.alive


def test_wrong_protocol_version_names_both(start_emulator: StartEmulator) -> None:
    emu = start_emulator("--protocol-version", "2")
    start = time.monotonic()
    with pytest.raises(FrameError, match="device speaks protocol version 2, this host speaks 1"):
        SerialRig(emu.port)
    assert time.monotonic() - start < 1.0
    assert emu.alive
    assert emu.events == ["vent_boot", "vent_hello"]  # vented by our HELLO_REQUEST, never commanded


def test_a_killed_emulator_is_a_connection_error_within_2_s(start_emulator: StartEmulator) -> None:
    emu = start_emulator()
    rig = SerialRig(emu.port)
    run_cycles(rig, 0.3, 0.02, np.full(5, 20e3))
    emu.kill()
    killed = time.monotonic()
    with pytest.raises(RigConnectionError, match="reconnect attempts failed"):
        run_cycles(rig, 5.0, 0.02, np.full(5, 20e3))
    assert time.monotonic() - killed < 2.0
    with pytest.raises(RigConnectionError, match="faulted"):
        rig.read()
    rig.close()
    rig.close()


def test_a_dead_link_beyond_the_reconnect_budget_is_a_connection_error(
    start_emulator: StartEmulator,
) -> None:
    emu = start_emulator("--outage-after-s", "0.3", "--outage-for-s", "60")
    rig = SerialRig(emu.port, timeout_s=0.2, handshake_timeout_s=0.3, max_reconnects=2)
    start = time.monotonic()
    with pytest.raises(RigConnectionError, match="2 reconnect attempts failed"):
        run_cycles(rig, 10.0, 0.02, np.full(5, 20e3))
    assert time.monotonic() - start < 0.3 + 0.2 + 2 * 0.3 + 0.1 + 0.2 + 0.5
    assert emu.wait_for_event("vent_watchdog")  # the firmware vented by itself meanwhile
    assert emu.alive
    rig.close()


def _raw_frames(port: serial.Serial, seconds: float) -> list[tuple[float, Message]]:
    d, out = Deframer(), []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for chunk in d.feed(port.read(4096)):
            with contextlib.suppress(FrameError):  # the tail of a frame sent before we listened
                out.append((time.monotonic(), decode_message(chunk)[1]))
    return out


def test_a_silent_host_trips_the_firmware_watchdog(emulator: EmulatorProcess) -> None:
    with serial.serial_for_url(emulator.port, baudrate=115200, timeout=0.005) as port:
        port.write(encode_message(HelloRequest(), 0))
        _raw_frames(port, 0.1)
        port.write(encode_message(Command((5000,) * 5), 1))  # 50 kPa, then silence
        sent = time.monotonic()
        frames = _raw_frames(port, 0.6)
    faults = [(t, m) for t, m in frames if isinstance(m, Fault)]
    assert len(faults) == 1
    t_fault, fault = faults[0]
    assert fault.code == FaultCode.WATCHDOG
    # Device clock, ms: 250 + one 5 ms frame, + 15 ms for the emulator process waiting for a
    # CPU on a loaded host (the firmware core is exact to 1 ms on a fake clock: --self-test).
    assert 250 <= fault.value <= 250 + 5 + 15
    assert t_fault - sent < 0.25 + 0.005 + 0.1  # host clock, with slack for a loaded machine
    after = [m for t, m in frames if isinstance(m, Sensors) and t > t_fault]
    assert after and all(m.flags & FLAG_VENTED for m in after)
    p = np.array([m.pressure_counts for m in after], dtype=float)
    assert np.all(np.diff(p[:, 0]) <= 0)  # falling toward atmosphere
    assert emulator.events.count("vent_watchdog") == 1 and emulator.alive


def test_force_above_the_host_limit_vents_and_names_the_bellow(
    start_emulator: StartEmulator,
) -> None:
    emu = start_emulator("--contact-at-mm", "5", "--contact-stiffness-n-per-m", "1000")
    rig = SerialRig(emu.port, force_limit_n=1.0)
    u = np.array([0, 0, 100e3, 0, 0])
    with pytest.raises(SafetyLimitError, match=r"bellow 2: force 1\.\d+ N is above") as err:
        run_cycles(rig, 3.0, 0.02, u)
    assert err.value.bellow == 2
    assert emu.wait_for_event("vent_host")
    with pytest.raises(SafetyLimitError):
        rig.command(u)
    rig.close()
    assert emu.alive


def test_firmware_force_limit_is_a_safety_error(start_emulator: StartEmulator) -> None:
    emu = start_emulator("--force-bias-n", "6.5", "--force-bias-bellow", "3")
    rig = SerialRig(emu.port, force_limit_n=10.0)  # the host would let it pass; firmware won't
    with pytest.raises(SafetyLimitError, match=r"firmware force limit on bellow 3: 6\.5") as err:
        run_cycles(rig, 1.0, 0.02, np.zeros(5))
    assert err.value.bellow == 3
    assert emu.wait_for_event("vent_host")
    rig.close()
    assert emu.alive
