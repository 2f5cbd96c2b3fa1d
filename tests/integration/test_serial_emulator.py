"""The pty emulator itself: its C++ self-test, its process behaviour, and that its plant is
docs/model.md section 2 running in real time behind a 115200-baud line."""

from __future__ import annotations

import itertools
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from ctrl_c import default_sigint
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from hardware.firmware.host.emulator import EmulatorProcess
from hardware.rig import Reading
from hardware.serial.rig import SerialRig

StartEmulator = Callable[..., EmulatorProcess]

# docs/model.md section 2 defaults
M, K0, K2, C, A_B, TAU_P = 0.005, 60.0, 5e4, 0.77, 3.318e-5, 0.20
X_MIN, X_MAX = -2e-3, 31.2e-3


def test_firmware_core_self_test_passes(emulator_binary: Path) -> None:
    out = subprocess.run(
        [str(emulator_binary), "--self-test"], capture_output=True, text=True, timeout=10
    )
    assert out.returncode == 0, out.stderr
    assert "0 failed" in out.stdout


def test_bad_flag_is_refused(emulator_binary: Path) -> None:
    out = subprocess.run(
        [str(emulator_binary), "--stream-hz", "fast"], capture_output=True, text=True, timeout=10
    )
    assert out.returncode == 2
    assert "--stream-hz" in out.stderr


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_exits_cleanly_on_sigterm_and_hangup(start_emulator: StartEmulator, sig: int) -> None:
    emu = start_emulator()
    assert Path(emu.port).exists()
    emu._proc.send_signal(sig)  # type: ignore[union-attr]
    assert emu._proc.wait(3) == 0  # type: ignore[union-attr]
    assert emu.wait_for_event("exit", 1.0)


def _steady_x(u_pa: float, contact_at_m: float | None = None, k_c: float = 0.0) -> float:
    """Equilibrium of k0 x + k2 x^3 + K max(0, x - x_c) = A_b u, inside the travel stops."""

    def net(x: float) -> float:
        contact = k_c * max(0.0, x - contact_at_m) if contact_at_m is not None else 0.0
        return A_B * u_pa - K0 * x - K2 * x**3 - contact

    if net(X_MIN) < 0:
        return X_MIN
    if net(X_MAX) > 0:
        return X_MAX
    return float(brentq(net, X_MIN, X_MAX, xtol=1e-12))


def _record(
    rig: SerialRig, u_pa: np.ndarray, duration_s: float
) -> tuple[list[Reading], list[float]]:
    """Command u_pa, then collect every streamed reading for duration_s (host times too)."""
    rig.read()
    rig.command(u_pa)
    readings, host_s = [], []
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        readings.append(rig.read_next())
        host_s.append(time.monotonic())
    return readings, host_s


@pytest.mark.alone  # the device clock within 2 % of the host's: wall time
def test_plant_is_the_model_in_real_time(emulator: EmulatorProcess) -> None:
    u = np.array([-50e3, 20e3, 40e3, 60e3, 100e3])
    with SerialRig(emulator.port) as rig:
        readings, host_s = _record(rig, u, 1.6)
    t = np.array([r.t_s for r in readings])
    x = np.array([r.disp_m for r in readings])
    p = np.array([r.pressure_pa for r in readings])

    # Real time: device clock against the host's over the record.
    assert (t[-1] - t[0]) / (host_s[-1] - host_s[0]) == pytest.approx(1.0, abs=0.02)

    # Pressure is a first-order lag: ln(1 - p/u) = -(t - t0)/tau between 10 % and 90 %.
    t0s = []
    for i in range(5):
        frac = p[:, i] / u[i]
        band = (frac > 0.1) & (frac < 0.9)
        slope, intercept = np.polyfit(t[band], np.log(1 - frac[band]), 1)
        assert -1 / slope == pytest.approx(TAU_P, rel=0.03), f"bellow {i}"
        t0s.append(-intercept / slope)
    t0 = float(np.median(t0s))

    # Displacement: the emulator's trajectory against an independent stiff integration.
    for i in range(1, 5):

        def rhs(_t: float, s: np.ndarray, i: int = i) -> list[float]:
            xx, v, pp = s
            return [v, (A_B * pp - C * v - (K0 + K2 * xx * xx) * xx) / M, (u[i] - pp) / TAU_P]

        after = t > t0 + 0.01
        sol = solve_ivp(rhs, (t0, t[-1]), [0, 0, 0], t_eval=t[after], method="LSODA",
                        rtol=1e-9, atol=1e-12)  # fmt: skip
        err = np.abs(sol.y[0] - x[after, i])
        assert np.max(err) < 0.1e-3, f"bellow {i}: {np.max(err)} m off; {emulator.event_lines()}"
        assert x[-1, i] == pytest.approx(_steady_x(u[i]), abs=20e-6), f"bellow {i}"
    assert x[-1, 0] == pytest.approx(X_MIN, abs=2e-6)  # vacuum pulls it onto the outer stop


def test_contact_spring_gives_force_and_equilibrium(start_emulator: StartEmulator) -> None:
    emu = start_emulator("--contact-at-mm", "10", "--contact-stiffness-n-per-m", "500")
    u = np.full(5, 60e3)
    with SerialRig(emu.port) as rig:
        readings, _ = _record(rig, u, 1.6)
    last = readings[-1]
    assert np.allclose(last.force_n, 500 * (last.disp_m - 10e-3), atol=2e-3)
    assert np.allclose(last.disp_m, _steady_x(60e3, 10e-3, 500), atol=20e-6)
    assert np.all(last.force_n > 0.5)


@pytest.mark.alone  # over twice the line rate unlimited: needs the host's CPU
def test_line_is_limited_to_115200_baud(start_emulator: StartEmulator) -> None:
    """Asked for 1000 SENSORS/s, a 115200-baud line carries 11520/44 = 261.8 a second."""
    rates = {}
    for flags in [("--stream-hz", "1000"), ("--stream-hz", "1000", "--no-baud-limit")]:
        emu = start_emulator(*flags)
        with SerialRig(emu.port) as rig:
            readings, _ = _record(rig, np.zeros(5), 1.0)
            ok = rig.stats.frames_ok
        span = readings[-1].t_s - readings[0].t_s
        rates[flags[-1]] = (ok - 2) / span  # minus HELLO; N frames span N - 1 periods
    # Never above the line rate; the exact figure (close to it) is bench/bench_serial.py's job,
    # the lower bound only catches a grossly wrong limiter on a loaded machine.
    assert 0.5 * 261.8 < rates["1000"] <= 261.8 * 1.005
    assert rates["--no-baud-limit"] > 2 * 261.8  # the limiter, not the host, held it at 262


def test_no_pressure_sensor_means_no_pressure(start_emulator: StartEmulator) -> None:
    emu = start_emulator("--no-pressure-sensor")
    with SerialRig(emu.port) as rig:
        assert rig.hello.has_pressure is False
        assert rig.read().pressure_pa is None


@pytest.mark.alone  # a reading every 5 ms (+-0.5) at 1000 Hz: the emulator's wall time
def test_board_valves_and_proximity_sensor_as_the_board(start_emulator: StartEmulator) -> None:
    """--board-valves: the set-point in the board's PWM steps (4000 of 150 kPa: 37.5 Pa), so
    3770 Pa (100.53 steps) becomes 101 steps, 3787.5 Pa; 30 kPa is 800 steps exactly; 10 Pa is
    under half a step, every valve shut: the chamber holds its 0 Pa. --prox-period-ms 5: the
    displacement, streamed at 1000 Hz, changes only every 5 ms."""
    flags = ("--board-valves", "--prox-period-ms", "5", "--stream-hz", "1000", "--no-baud-limit")
    emu = start_emulator(*flags)
    u = np.array([3770.0, 30e3, 30e3, -50e3, 10.0])
    with SerialRig(emu.port) as rig:
        readings, _ = _record(rig, u, 2.4)  # 12 tau_p: settled to under 0.1 Pa
    expected_pa = [3787.5, 30e3, 30e3, -50e3, 0.0]
    assert np.allclose(readings[-1].pressure_pa, expected_pa, atol=8.0), readings[-1].pressure_pa
    moving = [r for r in readings if 0.1 < r.t_s - readings[0].t_s < 0.6]
    changed_s = [b.t_s for a, b in itertools.pairwise(moving) if b.disp_m[2] != a.disp_m[2]]
    assert len(changed_s) > 50
    assert np.median(np.diff(changed_s)) == pytest.approx(5e-3, abs=0.5e-3)


def test_emulator_main_prints_the_port_first_and_stops_on_ctrl_c(emulator_binary: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "hardware.firmware.host.emulator", "--stream-hz", "100"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().strip()
        with SerialRig(port) as rig:
            assert rig.hello.stream_hz == 100
        proc.send_signal(signal.SIGINT)
        assert proc.wait(5) == 0
    finally:
        proc.kill()
        proc.wait()
