"""Tracking through the real firmware binary against the host emulator, repeated (issue 14).

The paper's trajectory (20.8 mm at 0.1 Hz, 20 s, the second cycle scored) by `antrum simulate
--rig serial`, at 18 and 50 Hz: on the simavr harness running the sketch's production .elf, then
on the emulator configured as the board (100 Hz stream, no pressure sensor), one after the other
(each run is real time). Printed side by side: both RMS figures against x_d, their ratio, and the
harness's pace figures (time it was not scheduled for and dropped, the longest lag), which show
when the machine's load spoiled a run. The median ratio over the repeats is the figure to read;
tests/integration/test_hil_closed_loop.py asserts one pair per rate.

Run: .venv/bin/python bench/bench_hil_tracking.py [REPEATS]   (about 150 s a repeat)
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from hardware.firmware.host.emulator import EmulatorProcess, build_emulator
from hardware.firmware.host.hil import BOARD_EMULATOR_FLAGS, HilProcess, build_hil, firmware_elf

ROOT = Path(__file__).resolve().parent.parent
DURATION_S = 20.0  # two reference cycles; the metrics discard the first
RATES_HZ = (18.0, 50.0)
IDEAL_SENSING = ("--stream-hz", "100", "--no-pressure-sensor")  # set-points as sent, disp now


def tracking_rms_m(port: str, rate_hz: float) -> float:
    """The run's tracking RMS against x_d (m), `antrum simulate` with admittance on."""
    cmd = [sys.executable, "-m", "backend.cli.main", "simulate", "--rig", "serial", "--port", port,
           "--mode", "custom", "--admittance", "on", "--duration-s", str(DURATION_S),
           "--rate-hz", str(rate_hz), "--json"]  # fmt: skip
    out = subprocess.run(
        cmd, capture_output=True, text=True, timeout=DURATION_S + 60, cwd=ROOT, check=True
    )
    return float(json.loads(out.stdout)["on"]["tracking_rms_m"])


@dataclass
class Pair:
    rate_hz: float
    hil_m: float
    emu_m: float
    ideal_m: float
    dropped_ms: float
    max_lag_ms: float
    emu_late_ms: int  # the board-configured emulator's late wake-ups, summed
    load: float

    @property
    def clean(self) -> bool:
        """Neither the harness nor the emulator went unscheduled for over 50 ms."""
        return self.dropped_ms == 0.0 and self.emu_late_ms == 0

    @property
    def ratio(self) -> float:
        return self.hil_m / self.emu_m


def pair(rate_hz: float) -> Pair:
    load = os.getloadavg()[0]
    with HilProcess(build_hil(), firmware_elf()).start() as hil:
        hil_m = tracking_rms_m(hil.port, rate_hz)
    pace = hil.event_fields("pace")[-1]
    with EmulatorProcess(build_emulator()).start(*BOARD_EMULATOR_FLAGS) as emu:
        emu_m = tracking_rms_m(emu.port, rate_hz)
    late_ms = sum(int(f["value"]) for f in emu.event_fields("late_wakeup"))
    with EmulatorProcess(build_emulator()).start(*IDEAL_SENSING) as emu:
        ideal_m = tracking_rms_m(emu.port, rate_hz)
    dropped, lag = float(pace["dropped_ms"]), float(pace["max_lag_ms"])
    return Pair(rate_hz, hil_m, emu_m, ideal_m, dropped, lag, late_ms, load)


def show(p: Pair) -> None:
    print(f"  {p.rate_hz:3.0f} Hz  binary {1e3 * p.hil_m:6.4f}  emulator as the board "
          f"{1e3 * p.emu_m:6.4f}  ratio {p.ratio:4.2f}  (ideal sensing {1e3 * p.ideal_m:6.4f}) mm;"
          f"  harness dropped {p.dropped_ms:6.1f} ms, longest lag {p.max_lag_ms:5.1f} ms,"
          f" emulator late {p.emu_late_ms} ms"
          f"  (load {p.load:.1f})", flush=True)  # fmt: skip


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    print(f"machine: {os.cpu_count()} cores; {repeats} repeats, {DURATION_S:g} s runs")
    pairs: list[Pair] = []
    for _ in range(repeats):
        for rate_hz in RATES_HZ:
            pairs.append(pair(rate_hz))
            show(pairs[-1])
    print("\nmedian over the repeats (binary / emulator; the issue asks for within 20 %)")
    for rate_hz in RATES_HZ:
        mine = [p for p in pairs if p.rate_hz == rate_hz]
        clean = [p.ratio for p in mine if p.clean]
        hil = statistics.median(p.hil_m for p in mine)
        emu = statistics.median(p.emu_m for p in mine)
        ideal = statistics.median(p.ideal_m for p in mine)
        clean_s = f"{statistics.median(clean):.2f} ({len(clean)} runs)" if clean else "none"
        print(f"  {rate_hz:3.0f} Hz  binary {1e3 * hil:.4f}  emulator as the board {1e3 * emu:.4f}"
              f"  (ideal sensing {1e3 * ideal:.4f}) mm  "
              f"median ratio {statistics.median(p.ratio for p in mine):.2f}; "
              f"over the pairs neither process lost time in {clean_s}")  # fmt: skip


if __name__ == "__main__":
    main()
