"""Serial link figures: host cost per cycle, and cycle rates achieved over the emulator's pty.

Run: .venv/bin/python bench/bench_serial.py   (about 20 s; builds the emulator if needed)
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from hardware.firmware.host.emulator import EmulatorProcess, build_emulator
from hardware.rig import Reading
from hardware.serial.calibration import CountsCalibration
from hardware.serial.codec import (
    FLAG_PRESSURE,
    Command,
    Deframer,
    Sensors,
    decode_message,
    encode_message,
)
from hardware.serial.rig import SerialRig

BYTES_PER_S = 115200 / 10  # 8N1


def median_us(fn: Callable[[], object], n: int = 2000, repeats: int = 15) -> float:
    """Median over `repeats` batches of the mean time of one call, in microseconds."""
    fn()
    batches = []
    for _ in range(repeats):
        t = time.perf_counter_ns()
        for _ in range(n):
            fn()
        batches.append((time.perf_counter_ns() - t) / n / 1e3)
    return statistics.median(batches)


def host_cost() -> None:
    cal = CountsCalibration.uniform(5)
    p = np.array([12e3, 50e3, -20e3, 0.0, 149e3])
    wire = encode_message(Sensors(123456, FLAG_PRESSURE, (1000,) * 5, (20,) * 5, (5000,) * 5), 9)
    deframer = Deframer()

    def encode_command() -> bytes:
        counts = cal.command_counts(p, -80e3, 150e3)
        return encode_message(Command(tuple(int(c) for c in counts)), 1)

    def decode_sensors() -> Reading:
        (chunk,) = deframer.feed(wire)
        _, msg = decode_message(chunk)
        assert isinstance(msg, Sensors) and msg.pressure_counts is not None
        force = cal.force_n(msg.force_counts)
        return Reading(msg.t_us * 1e-6, cal.disp_m(msg.disp_counts), force,
                       cal.pressure_pa(msg.pressure_counts))  # fmt: skip

    enc, dec = median_us(encode_command), median_us(decode_sensors)
    print("host cost per cycle (median, us)")
    print(f"  encode COMMAND (clamp + counts + frame)      {enc:7.1f}")
    print(f"  decode SENSORS (deframe + COBS + CRC + SI)   {dec:7.1f}")
    print(f"  one sense-and-command cycle                  {enc + dec:7.1f}")


def line_limit_hz() -> tuple[int, int, float, float]:
    up = len(encode_message(Sensors(0, FLAG_PRESSURE, (0,) * 5, (0,) * 5, (0,) * 5), 0))
    down = len(encode_message(Command((0,) * 5), 0))
    return up, down, BYTES_PER_S / up, BYTES_PER_S / (up + down)


def run_loop(rig: SerialRig, seconds: float, dt_s: float, *, fresh: bool) -> dict[str, float]:
    """read (or read_next) -> command -> advance(dt_s) for `seconds`; figures of the loop."""
    p = np.full(5, 20e3)
    rig.read()
    rig.advance(0.0)
    starts, offsets, stamps = [], [], []
    before = rig.stats
    end = time.monotonic() + seconds
    while (now := time.monotonic()) < end:
        starts.append(now)
        r = rig.read_next() if fresh else rig.read()
        offsets.append(time.monotonic() - r.t_s)
        stamps.append(r.t_s)
        rig.command(p)
        rig.advance(dt_s)
    periods_ms = np.diff(starts) * 1e3
    age_ms = (np.array(offsets) - min(offsets)) * 1e3
    return {
        "rate_hz": (len(starts) - 1) / (starts[-1] - starts[0]),
        "fresh_hz": (len(set(stamps)) - 1) / (starts[-1] - starts[0]),
        "p50_ms": float(np.percentile(periods_ms, 50)),
        "p99_ms": float(np.percentile(periods_ms, 99)),
        "age50_ms": float(np.percentile(age_ms, 50)),
        "age99_ms": float(np.percentile(age_ms, 99)),
        "overruns": rig.stats.deadline_overruns - before.deadline_overruns,
        "corrupt": rig.stats.frames_corrupt + rig.stats.frames_dropped,
    }


def show(name: str, f: dict[str, float]) -> None:
    print(
        f"  {name:38s} {f['rate_hz']:7.1f} Hz  fresh {f['fresh_hz']:6.1f}/s  "
        f"period p50 {f['p50_ms']:5.2f} p99 {f['p99_ms']:5.2f} ms  "
        f"age p50 {f['age50_ms']:4.1f} p99 {f['age99_ms']:4.1f} ms  "
        f"overruns {f['overruns']:.0f}  lost {f['corrupt']:.0f}"
    )


def emulator_rates() -> None:
    up, down, full_hz, serial_hz = line_limit_hz()
    print(f"\n115200-baud limit from frame sizes: SENSORS {up} B up, COMMAND {down} B down")
    print(f"  full duplex (uplink bound) {full_hz:.1f} Hz; no overlap at all {serial_hz:.1f} Hz")
    print("\nachieved over the emulator pty (age: reading age at read(), vs the freshest seen)")
    binary = build_emulator()
    runs = [
        ("as fast as possible (read_next), 1 kHz", ("--stream-hz", "1000"), 0.0, True, 3.0),
        ("  same, no baud limit", ("--stream-hz", "1000", "--no-baud-limit"), 0.0, True, 2.0),
        ("100 Hz deadline, 200 Hz stream", (), 0.01, False, 4.0),
        ("18 Hz deadline (the paper's rate)", (), 1 / 18, False, 3.0),
    ]
    for name, flags, dt_s, fresh, seconds in runs:
        with EmulatorProcess(binary).start(*flags) as emu, SerialRig(emu.port) as rig:
            show(name, run_loop(rig, seconds, dt_s, fresh=fresh))


def main() -> None:
    load = os.getloadavg()[0]
    print(f"machine: {os.cpu_count()} cores, load average {load:.1f} (timings suffer above ~1)")
    host_cost()
    emulator_rates()


if __name__ == "__main__":
    main()
