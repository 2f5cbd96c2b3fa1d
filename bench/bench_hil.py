"""The board's budget on the real binary, in CPU cycles of the simulated ATmega2560 at 16 MHz.

The harness (hardware/firmware/hil) runs the sketch's debug build (build_avr.sh with
ANTRUM_DEFINES=-DANTRUM_HIL_PROBES: the production code plus one GPIOR0 write at each mark) and
stamps each mark with simavr's cycle counter; the production .elf (make firmware-avr) gives the
stack high-water mark (SRAM painted before the reset vector, read at exit), the UART's registers
and the simulation speed. Figures are printed, never asserted (tests/integration/test_hil_budget.py
checks bounds).

Run: .venv/bin/python bench/bench_hil.py   (about 25 s; builds the harness and both .elf files)
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import serial

from hardware.firmware.host.hil import HilProcess, build_hil, firmware_elf
from hardware.serial.codec import Heartbeat, HelloRequest, encode_message
from hardware.serial.rig import SerialRig

F_CPU_HZ = 16e6
FRAME_S = 1 / 100  # the sketch's stream_hz
WATCHDOG_S = 0.120  # the sketch's WDTO_120MS
SRAM_BYTES = 8192
BUDGET = ("sensor_sweep", "decode_command", "encode_sensors", "serial_write", "loop_pass")


def closed_loop(port: str, seconds: float, rate_hz: float) -> None:
    """SerialRig at rate_hz with a changing set-point, as a controller would drive it."""
    with SerialRig(port) as rig:
        end = time.monotonic() + seconds
        k = 0
        while time.monotonic() < end:
            rig.read()
            rig.command(np.full(5, 20e3 + 30e3 * np.sin(0.5 * k / rate_hz)) * [1, 0.5, 1, -1, 2])
            rig.advance(1 / rate_hz)
            k += 1


def heartbeats(port: str, seconds: float) -> None:
    """HELLO_REQUEST, then HEARTBEAT every 20 ms: a host that keeps the link up through a fault
    (SerialRig would stop at the first FAULT)."""
    with serial.serial_for_url(port, baudrate=115200, timeout=0.01) as line:
        line.write(encode_message(HelloRequest(), 0))
        end, seq = time.monotonic() + seconds, 1
        while time.monotonic() < end:
            line.write(encode_message(Heartbeat(), seq))
            seq += 1
            line.read(4096)
            time.sleep(0.02)


def cpu_s(pid: int | None) -> float:
    """User + system CPU seconds of a live process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def session(
    elf: Path, flags: tuple[str, ...], drive: str, seconds: float
) -> tuple[HilProcess, float]:
    """A harness on `elf` driven for `seconds`, stopped; with the CPU seconds it used."""
    hil = HilProcess(build_hil(), elf).start(*flags)
    if drive == "loop":
        closed_loop(hil.port, seconds, 50.0)
    else:
        heartbeats(hil.port, seconds)
    used = cpu_s(hil.pid)
    hil.stop()
    return hil, used


def budget_rows(hil: HilProcess) -> dict[str, dict[str, str]]:
    return {f["name"]: f for f in hil.event_fields("budget")}


def show_budget(title: str, hil: HilProcess) -> None:
    rows = budget_rows(hil)
    print(f"\n{title}")
    print(f"  {'':16s}{'count':>7s}{'mean us':>10s}{'max us':>10s}{'max cycles':>12s}"
          f"{'of a frame':>12s}")  # fmt: skip
    for name in BUDGET:
        r = rows.get(name)
        if r is None:
            continue
        max_s = int(r["max_cycles"]) / F_CPU_HZ
        print(f"  {name:16s}{r['count']:>7s}{float(r['mean_us']):10.1f}{float(r['max_us']):10.1f}"
              f"{r['max_cycles']:>12s}{100 * max_s / FRAME_S:11.1f}%")  # fmt: skip
    loop = rows.get("loop_pass")
    if loop is not None:
        worst_s = int(loop["max_cycles"]) / F_CPU_HZ
        print(f"  worst loop() pass {1e3 * worst_s:.2f} ms: {100 * worst_s / FRAME_S:.0f} % of "
              f"the {1e3 * FRAME_S:.0f} ms frame, {100 * worst_s / WATCHDOG_S:.0f} % of the "
              f"{1e3 * WATCHDOG_S:.0f} ms hardware watchdog")  # fmt: skip


def datasheet_window(samples: int, data_bits: int = 8) -> tuple[float, float]:
    """ATmega2560 datasheet, 'Asynchronous Operational Range': R_slow and R_fast, the slowest
    and fastest incoming rate a receiver takes, relative to its own (D = data + parity bits)."""
    s, d = samples, data_bits
    s_f, s_m = s // 2, s // 2 + 1  # first and middle of the three samples voted on
    return (d + 1) * s / (s - 1 + d * s + s_f), (d + 2) * s / ((d + 1) * s + s_m)


def show_uart(hil: HilProcess) -> None:
    u = hil.event_fields("uart0")[0]
    host = float(hil.event_fields("host_baud")[-1]["value"])
    avr = float(u["baud"])
    print("\nUART0 as the firmware set it (Serial.begin(115200), F_CPU 16 MHz)")
    print(f"  UBRR0 {u['ubrr']}, U2X0 {u['u2x']}, {u['frame']}: {avr:.1f} Bd, "
          f"{float(u['error_pct']):+.2f} % from {u['nominal']}")  # fmt: skip
    up, down = avr / host, host / avr
    for side, ratio, model, samples in (
        ("host receives (16x sampling)", up, u["host_rx_window"], 16),
        ("AVR receives (U2X: 8x)", down, u["avr_rx_window"], 8),
    ):
        lo, hi = (float(x) for x in model.split(".."))
        ds_lo, ds_hi = datasheet_window(samples)
        margin = min(ratio - lo, hi - ratio) * 100
        print(f"  {side:30s} incoming/own {ratio:.4f}; bit-level model takes {lo:.4f}..{hi:.4f}"
              f" (margin {margin:.1f} points), datasheet formula "
              f"{ds_lo:.4f}..{ds_hi:.4f}")  # fmt: skip
    s = hil.event_fields("summary")[-1]
    print(f"  characters garbled: {s['garbled_to_host']} of {s['bytes_to_host']} to the host, "
          f"{s['garbled_to_avr']} of {s['bytes_to_avr']} to the AVR")  # fmt: skip


def show_stack(hil: HilProcess) -> None:
    st = hil.event_fields("stack")[-1]
    static, stack, free = (int(st[k]) for k in ("static_bytes", "stack_bytes", "free_bytes"))
    print(f"\nSRAM (production .elf, painted at load, after a {st['t_s']} s closed loop)")
    print(f"  static (.data + .bss) {static} B, stack high-water {stack} B, never touched {free} B"
          f" of {SRAM_BYTES} B ({100 * free / SRAM_BYTES:.0f} % margin)")  # fmt: skip


def show_speed(hil: HilProcess, cpu: float, label: str) -> None:
    pace = hil.event_fields("pace")[-1]
    sim_s = float(pace["t_s"])
    print(f"  {label}: {sim_s:.1f} s simulated, {cpu:.2f} s CPU: simavr {sim_s / cpu:.1f}x real "
          f"time; ratio to wall {pace['ratio']}, longest lag {pace['max_lag_ms']} ms, "
          f"dropped {pace['dropped_ms']} ms")  # fmt: skip


def main() -> None:
    load = os.getloadavg()[0]
    print(f"machine: {os.cpu_count()} cores, load average {load:.1f}")
    probes, production = firmware_elf(probes=True), firmware_elf()
    whole, whole_cpu = session(probes, (), "loop", 4.0)
    steady, _ = session(probes, ("--budget-after-s", "0.5"), "loop", 4.0)
    fault, _ = session(
        probes, ("--budget-after-s", "0.5", "--sensor-fault", "prox:4:sda-low:0.5"), "raw", 2.0
    )
    prod, prod_cpu = session(production, (), "loop", 4.0)
    show_budget("whole session at 50 Hz, handshake included (debug build's marks)", whole)
    show_budget("steady state at 50 Hz (from 0.5 s after HELLO)", steady)
    show_budget("bellow 4's VCNL4040 holding SDA low (Wire's 3 ms timeout each sweep)", fault)
    scl = steady.event_fields("twi_clock")[-1]["value"]
    bus_s = 60 * 9 / float(scl)  # 5 x (mux 2 + VCNL 5 + ADS 5 bytes), 9 SCL a byte with ACK
    print(f"\nI2C at {scl} Hz: the sweep's 60 bytes take {1e3 * bus_s:.2f} ms on the bus alone")
    show_uart(prod)
    show_stack(prod)
    print("\nsimulation")
    show_speed(prod, prod_cpu, "production .elf, closed loop")
    show_speed(whole, whole_cpu, "debug .elf, closed loop")


if __name__ == "__main__":
    main()
