"""Closed loop through SerialRig on the firmware emulator, and `antrum simulate --rig serial`."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest

from controller.motion.trajectory import custom
from hardware.serial.rig import SerialRig
from loop.closed_loop import LoopSettings
from loop.experiment import run_once

# Alone: the achieved loop rate within 15 % through the real-time emulator, and a dead rig
# reported within 2.5 s, are wall-time bounds.
pytestmark = pytest.mark.alone


@pytest.mark.parametrize("rate_hz", [18.0, 100.0])
def test_closed_loop_through_the_emulator(emulator, rate_hz):
    duration_s = 4.0
    settings = LoopSettings(
        rate_hz=rate_hz,
        duration_s=duration_s,
        trajectory=custom(amplitude_m=10e-3, frequency_hz=0.25),
    )
    with SerialRig(emulator.port) as rig:
        rec, _wall_s, achieved_hz, dropped = run_once(rig, settings, "on")
        stats = rig.stats
    assert len(rec) == round(duration_s * rate_hz)
    assert achieved_hz == pytest.approx(rate_hz, rel=0.15)
    assert dropped == stats.frames_dropped >= 0
    # The bellows follow the reference through the emulator's plant (model.md §2).
    keep = rec.t_s > 1.0
    error = rec["disp_m"][keep] - rec["ref_m"][keep]
    assert np.sqrt(np.mean(error**2)) < 2.5e-3
    assert rec["disp_m"].max() > 5e-3


def simulate_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "backend.cli.main", "simulate", *args]


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(simulate_command(*args), capture_output=True, text=True, timeout=timeout)


def test_cli_serial_reports_rate_and_dropped_frames(emulator):
    out = run_cli(
        "--rig",
        "serial",
        "--port",
        emulator.port,
        "--admittance",
        "on",
        "--duration-s",
        "4",  # two cycles of the 0.5 Hz wave: the metrics need two
        "--rate-hz",
        "18",
        "--mode",
        "custom",
        "--frequency-hz",
        "0.5",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["on"]["achieved_rate_hz"] == pytest.approx(18.0, rel=0.15)
    assert data["on"]["dropped_frames"] >= 0
    assert data["on"]["samples"] == 72
    assert data["config"]["rig"] == "serial"


def test_cli_ends_quickly_with_one_line_when_the_rig_dies(emulator):
    proc = subprocess.Popen(
        simulate_command(
            "--rig",
            "serial",
            "--port",
            emulator.port,
            "--admittance",
            "on",
            "--duration-s",
            "30",
            "--json",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(2.0)
    assert proc.poll() is None, proc.communicate()
    emulator.kill()
    killed_at = time.monotonic()
    _out, err = proc.communicate(timeout=10)
    elapsed = time.monotonic() - killed_at
    assert proc.returncode not in (0, None)
    assert elapsed < 2.5  # two seconds, plus process start-up slack on a loaded machine
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and "rig" in lines[0].lower(), err
    assert "Traceback" not in err


def test_cli_serial_without_a_port_is_refused():
    out = run_cli("--rig", "serial", "--duration-s", "1")
    assert out.returncode == 2 and "--port" in out.stderr
