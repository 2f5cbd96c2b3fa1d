"""SerialRig on the emulator: handshake, calibration, pacing, heartbeat, clamping, reconnect."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np
import pytest

from hardware.errors import RigConnectionError, SafetyLimitError
from hardware.firmware.host.emulator import EmulatorProcess
from hardware.serial.calibration import CountsCalibration
from hardware.serial.rig import SerialRig

# Alone: the host's deadline pacing (30 x 10 ms in 295-360 ms), a reading's age within a stream
# period and the device clock within 50 ms of the host's are wall-time bounds.
pytestmark = pytest.mark.alone


StartEmulator = Callable[..., EmulatorProcess]


def cycles(
    rig: SerialRig, n: int, dt_s: float, pressure_pa: np.ndarray | None = None
) -> np.ndarray:
    """n read-command-advance cycles; the pressure readings (n x 5, Pa; NaN if not measured).

    Checks over a whole run (peak, never-above) rather than one last sample: a host stalled
    for over 250 ms by a loaded machine is vented by the firmware watchdog, as it should be.
    """
    seen = []
    for _ in range(n):
        r = rig.read()
        seen.append(np.full(5, np.nan) if r.pressure_pa is None else r.pressure_pa)
        rig.command(np.zeros(5) if pressure_pa is None else pressure_pa)
        rig.advance(dt_s)
    return np.array(seen)


def test_handshake_info_and_calibration(emulator: EmulatorProcess) -> None:
    with SerialRig(emulator.port) as rig:
        info = rig.info
        assert (info.kind, info.n_bellows, info.firmware_version, info.port) == (
            "serial", 5, "1.0.0", emulator.port,
        )  # fmt: skip
        assert rig.hello.stream_hz == 200 and rig.hello.watchdog_ms == 250
        assert rig.calibration.force_offset_counts == (50, 57, 64, 71, 78)
        # At rest every SI value is exactly zero: the distinct offsets were all removed.
        r = rig.read()
        assert r.disp_m.shape == r.force_n.shape == (5,)
        assert r.pressure_pa is not None
        assert np.all(r.disp_m == 0) and np.all(r.force_n == 0) and np.all(r.pressure_pa == 0)


def test_clean_line_counts_no_errors_and_time_runs_with_the_device(
    emulator: EmulatorProcess,
) -> None:
    with SerialRig(emulator.port) as rig:
        t0, h0 = rig.read().t_s, time.monotonic()
        cycles(rig, 25, 0.02)
        t1, h1 = rig.read().t_s, time.monotonic()
        s = rig.stats
    assert s.frames_ok > 0 and s.frames_corrupt == 0 and s.frames_dropped == 0
    assert s.reconnects == 0 and s.faults == 0
    # Rig time is the device's clock: it advances with the host's, up to the two readings'
    # ages (a stream period each, plus scheduling on a loaded machine).
    assert t1 - t0 == pytest.approx(h1 - h0, abs=0.05)


def test_reading_is_at_most_about_one_stream_period_old(emulator: EmulatorProcess) -> None:
    """Age from the device clock: host time at read() minus device sample time, relative to
    the freshest delivery seen. Allowed: one stream period plus one frame's transmission."""
    with SerialRig(emulator.port) as rig:
        offsets = []
        for _ in range(100):
            r = rig.read()
            offsets.append(time.monotonic() - r.t_s)
            rig.command(np.zeros(5))
            rig.advance(0.01)
    age_s = np.array(offsets) - min(offsets)
    period_s, frame_s = 1 / 200, 44 * 10 / 115200
    assert np.median(age_s) <= period_s + frame_s
    assert np.percentile(age_s, 90) <= 3 * period_s + frame_s  # room for a loaded host


def test_deadlines_do_not_drift_and_a_late_cycle_resyncs(emulator: EmulatorProcess) -> None:
    with SerialRig(emulator.port) as rig:
        rig.advance(0.0)
        start = time.monotonic()
        cycles(rig, 30, 0.01)
        elapsed_s = time.monotonic() - start
        time.sleep(0.05)  # a cycle five periods late
        before = rig.stats.deadline_overruns
        cycles(rig, 1, 0.01)  # late: returns at once, the schedule restarts from now
        t = time.monotonic()
        cycles(rig, 1, 0.01)  # a full period again, no sprint to catch up
        assert time.monotonic() - t >= 0.009
        assert rig.stats.deadline_overruns == before + 1
    assert 0.295 <= elapsed_s <= 0.36  # deadline-paced: 30 x 10 ms however long each cycle took


def test_heartbeat_holds_the_watchdog_through_a_long_advance(emulator: EmulatorProcess) -> None:
    with SerialRig(emulator.port) as rig:
        rig.command(np.full(5, 50e3))
        rig.advance(1.2)
        r = rig.read()
        s = rig.stats
    assert s.watchdog_trips == 0 and s.heartbeats_sent >= 20  # every 50 ms of the 1.2 s
    assert r.pressure_pa is not None and np.allclose(r.pressure_pa, 50e3, rtol=0.01)
    assert "vent_watchdog" not in emulator.events


def test_a_stalled_host_is_vented_by_the_firmware_and_resumes(
    emulator: EmulatorProcess, caplog: pytest.LogCaptureFixture
) -> None:
    with SerialRig(emulator.port) as rig, caplog.at_level(logging.WARNING):
        rig.command(np.full(5, 50e3))
        time.sleep(0.4)  # the host stalls: nothing services the line
        rig.read()
        assert rig.stats.watchdog_trips == 1
        assert rig.stats.stale_reads == 1
        assert "watchdog" in caplog.text
        p = cycles(rig, 40, 0.02, np.full(5, 50e3))
    assert emulator.events.count("vent_watchdog") >= 1
    assert np.all(p.max(axis=0) > 45e3)  # the next commands resumed it


def test_commands_are_clamped_by_the_host(emulator: EmulatorProcess) -> None:
    with SerialRig(emulator.port) as rig:
        p = cycles(rig, 70, 0.02, np.array([1e6, -1e6, 0, 0, 0]))
        s = rig.stats
    assert s.commands_clamped == 70
    assert p[:, 0].max() == pytest.approx(150e3, rel=0.01) and p[:, 0].max() <= 150e3
    assert p[:, 1].min() == pytest.approx(-80e3, rel=0.01) and p[:, 1].min() >= -80e3
    assert "clamped" not in emulator.events  # the firmware never had to


def test_narrower_host_limits_win(emulator: EmulatorProcess) -> None:
    with SerialRig(emulator.port, pressure_min_pa=-10e3, pressure_max_pa=20e3) as rig:
        assert rig.pressure_limits_pa == (-10e3, 20e3)
        p = cycles(rig, 60, 0.02, np.full(5, 100e3))
    assert np.all(p <= 20e3) and np.all(p.max(axis=0) > 19e3)


def test_bad_commands_vent(emulator: EmulatorProcess) -> None:
    with SerialRig(emulator.port) as rig:
        with pytest.raises(ValueError, match=r"expected shape \(5,\)"):
            rig.command(np.zeros(4))
        assert emulator.wait_for_event("vent_host", count=1)
        with pytest.raises(SafetyLimitError, match="bellow 3") as err:
            rig.command(np.array([0, 0, 0, np.nan, 0]))
        assert err.value.bellow == 3
        assert emulator.wait_for_event("vent_host", count=2)
        with pytest.raises(SafetyLimitError, match="faulted"):
            rig.read()
        rig.vent()  # still allowed, best effort
        assert emulator.wait_for_event("vent_host", count=3)


def test_read_next_waits_for_a_newer_reading(emulator: EmulatorProcess) -> None:
    with SerialRig(emulator.port) as rig:
        ts = [rig.read().t_s] + [rig.read_next().t_s for _ in range(20)]
    assert np.all(np.diff(ts) > 0)
    assert np.median(np.diff(ts)) == pytest.approx(1 / 200, rel=0.2)


def test_calibration_override_is_used(emulator: EmulatorProcess) -> None:
    cal = CountsCalibration.uniform(5, pressure_pa_per_count=20.0)  # twice what the device says
    with SerialRig(emulator.port, calibration=cal) as rig:
        p = cycles(rig, 60, 0.02, np.full(5, 40e3))
    assert np.allclose(p.max(axis=0), 80e3, rtol=0.02)
    with pytest.raises(ValueError, match="calibration: has 4 bellows"):
        SerialRig(emulator.port, calibration=CountsCalibration.uniform(4))


def test_reconnects_after_a_link_outage(start_emulator: StartEmulator) -> None:
    emu = start_emulator("--outage-after-s", "0.4", "--outage-for-s", "0.5")
    with SerialRig(emu.port, timeout_s=0.25) as rig:
        p = cycles(rig, 100, 0.02, np.full(5, 30e3))
        s = rig.stats
    assert emu.wait_for_event("outage_end", 0.1)
    assert s.reconnects == 1
    assert np.all(p[-10:] > 20e3)  # commanding again after the reconnect


def test_closed_rig_refuses_use_and_close_is_idempotent(emulator: EmulatorProcess) -> None:
    rig = SerialRig(emulator.port)
    rig.close()
    rig.close()
    with pytest.raises(RigConnectionError, match="closed"):
        rig.read()
    with pytest.raises(RigConnectionError, match="closed"):
        rig.command(np.zeros(5))
    assert emulator.wait_for_event("vent_host")


def test_no_device_on_loopback_is_a_connection_error() -> None:
    start = time.monotonic()
    with pytest.raises(RigConnectionError, match="no HELLO from loop://"):
        SerialRig("loop://", handshake_timeout_s=0.3)
    assert time.monotonic() - start < 1.0


def test_missing_port_is_a_connection_error() -> None:
    with pytest.raises(RigConnectionError, match="cannot open serial port"):
        SerialRig("/dev/does-not-exist-antrum")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"timeout_s": 0}, "timeout_s"),
        ({"force_limit_n": -1}, "force_limit_n"),
        ({"pressure_min_pa": 10.0}, "pressure_min_pa"),
        ({"max_reconnects": -1}, "max_reconnects"),
        ({"baudrate": 0}, "baudrate"),
    ],
)
def test_constructor_arguments_are_validated(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        SerialRig("loop://", **kwargs)  # type: ignore[arg-type]
