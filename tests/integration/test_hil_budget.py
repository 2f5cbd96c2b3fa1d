"""The board's budget, measured in CPU cycles on the binary (bench/bench_hil.py prints the
figures): the debug build's marks (GPIOR0 writes, antrum/hil_probes.h) stamped by the harness,
and the production build's stack high-water mark. The bounds are the board's real limits: the
frame period at stream_hz, the hardware watchdog's period, the 8 KiB of SRAM; and, from below,
the time the I2C bus itself needs, which a harness ignoring the bit rate would undercut."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hil_support import StartHil

from hardware.firmware.host.hil import HilProcess, firmware_elf
from hardware.serial.rig import SerialRig

# Alone: simavr runs the .elf in step with wall time (a real-time harness); its
# pacing and the host's deadlines need the cores to themselves.
pytestmark = pytest.mark.alone


F_CPU_HZ = 16e6
FRAME_CYCLES = F_CPU_HZ / 100  # stream_hz 100
WATCHDOG_CYCLES = F_CPU_HZ * 0.120  # WDTO_120MS
SCL_HZ = 400e3
# A sweep puts 60 bytes on the bus (five channels: the mux's address and control byte, and for
# each sensor its address, register, address again and two data bytes), 9 SCL periods each.
SWEEP_BUS_CYCLES = 60 * 9 / SCL_HZ * F_CPU_HZ


def drive(hil: HilProcess, seconds: float, rate_hz: float = 50.0) -> None:
    with SerialRig(hil.port) as rig:
        for k in range(round(seconds * rate_hz)):
            rig.read()
            rig.command(np.full(5, 40e3 if k % 2 else -20e3))
            rig.advance(1 / rate_hz)


@pytest.fixture(scope="module")
def probes_elf() -> Path:
    return firmware_elf(probes=True)


def test_the_boards_budget_in_cpu_cycles(start_hil: StartHil, probes_elf: Path) -> None:
    hil = start_hil(elf=probes_elf)
    drive(hil, 2.0)
    hil.stop()
    b = {f["name"]: f for f in hil.event_fields("budget")}
    print("\n" + "\n".join(f"{n}: {f}" for n, f in b.items()))
    sweep, loop = b["sensor_sweep"], b["loop_pass"]
    assert int(sweep["count"]) >= 190  # every SENSORS frame of 2 s at 100 Hz was timed
    assert int(sweep["min_cycles"]) > SWEEP_BUS_CYCLES  # the bus at 400 kHz, plus the CPU's part
    assert int(sweep["max_cycles"]) < 0.5 * FRAME_CYCLES
    for name in ("decode_command", "encode_sensors"):
        assert int(b[name]["count"]) >= 90 and int(b[name]["max_cycles"]) < 0.2 * FRAME_CYCLES
    # Every pass, the handshake's (HELLO waits for room in Serial's 64-byte buffer) included.
    assert int(loop["max_cycles"]) < 0.25 * WATCHDOG_CYCLES


def test_the_stack_stays_far_from_the_static_data(start_hil: StartHil) -> None:
    """On the production .elf: SRAM painted before the reset vector, read after a closed loop;
    the production build carries no timing marks."""
    hil = start_hil()
    drive(hil, 1.0)
    hil.stop()
    st = hil.event_fields("stack")[-1]
    static, stack, free = (int(st[k]) for k in ("static_bytes", "stack_bytes", "free_bytes"))
    print(f"\nstatic {static} B, stack {stack} B, never touched {free} B of 8192 B")
    assert static + stack + free == 8192
    assert stack > 100 and free >= 4096  # it ran (calls, ISRs), and half the SRAM is margin
    assert not hil.event_fields("budget")
