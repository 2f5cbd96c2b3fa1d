"""SerialRig: the Arduino rig (or its emulator) behind the `hardware.rig.Rig` interface.

The firmware streams SENSORS at its own rate (HELLO says which); the host keeps the newest,
checks every sample against the force limit, and paces its cycle with deadlines while it
services the line (hardware.pacing.DeadlinePacer), unless the caller is the clock
(`external_clock=True`, as in the service's worker): then `advance` only services the line and
the caller's pacer waits, calling `service(timeout_s)` while it does. The firmware vents by
itself 250 ms after the last COMMAND/HEARTBEAT, so the host heartbeats whenever it services the
line. Any fault leaves the rig vented (VENT, best effort) and raises a specific RigError; the
rig then refuses further use until closed.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import NoReturn, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from hardware.errors import FrameError, RigConnectionError, RigError, SafetyLimitError
from hardware.pacing import DeadlinePacer
from hardware.rig import Reading, RigInfo
from hardware.serial.calibration import CountsCalibration
from hardware.serial.codec import Command, Fault, FaultCode, Hello, Sensors, Vent, encode_message
from hardware.serial.connection import Connection
from hardware.serial.link import LinkStats

log = logging.getLogger(__name__)

_STALE_AFTER_S = 0.2  # unserviced this long, the newest buffered reading may be old
RETRY_LINK_S = 0.5  # after a lost link, how often a use of the rig tries to connect again
#: The firmware applies a COMMAND in the loop pass that parses it; a pass takes well under a
#: millisecond on the Mega 2560 (bench/bench_hil.py), so a millisecond bounds it.
FIRMWARE_APPLY_S = 1e-3
T = TypeVar("T")


def _check(ok: bool, field: str, why: str, value: object) -> None:
    if not ok:
        raise ValueError(f"SerialRig.{field}: {why}, got {value!r}")


class SerialRig:
    """A rig on a serial port (any pyserial URL). Opens and handshakes on construction.

    timeout_s: a line silent this long is lost (reconnect); force_limit_n: any force reading
    above it vents and raises SafetyLimitError; pressure_min_pa/max_pa: commands are clamped
    to these and to the firmware's limits; calibration: overrides the one in HELLO;
    external_clock: the caller paces the cycle (advance does not wait; see `service`).
    """

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = 115200,
        timeout_s: float = 0.5,
        force_limit_n: float = 5.0,
        pressure_min_pa: float = -80e3,
        pressure_max_pa: float = 150e3,
        calibration: CountsCalibration | None = None,
        max_reconnects: int = 3,
        handshake_timeout_s: float = 3.0,
        heartbeat_period_s: float = 0.05,
        external_clock: bool = False,
    ) -> None:
        _check(baudrate > 0, "baudrate", "must be > 0", baudrate)
        _check(0 < timeout_s < math.inf, "timeout_s", "must be > 0 and finite", timeout_s)
        _check(force_limit_n > 0, "force_limit_n", "must be > 0", force_limit_n)
        _check(
            pressure_min_pa <= 0 <= pressure_max_pa and pressure_min_pa < pressure_max_pa,
            "pressure_min_pa/pressure_max_pa",
            "need min <= 0 <= max and min < max",
            (pressure_min_pa, pressure_max_pa),
        )
        _check(max_reconnects >= 0, "max_reconnects", "must be >= 0", max_reconnects)
        _check(handshake_timeout_s > 0, "handshake_timeout_s", "must be > 0", handshake_timeout_s)
        _check(heartbeat_period_s > 0, "heartbeat_period_s", "must be > 0", heartbeat_period_s)
        self._port = port
        self._timeout_s = timeout_s
        self._force_limit_n = force_limit_n
        self._limits_pa = (pressure_min_pa, pressure_max_pa)
        self._cal_override = calibration
        self._stats = LinkStats()
        self._hello: Hello | None = None
        self._fault: RigError | None = None
        self._closed = False
        self._latest: Reading | None = None
        self._latest_rx_s = 0.0  # time.monotonic() when the newest SENSORS arrived
        self._age = _RunningMean()  # of the readings read() handed out (s)
        self._baudrate = baudrate
        self._n_readings = 0  # SENSORS accepted so far
        self._returned = 0  # _n_readings when read()/read_next() last returned
        self._pacer: DeadlinePacer | None = None
        self.external_clock = external_clock
        self._clock = _RigClock()
        self._link_tried_s = -math.inf  # the last attempt to get a lost link back (monotonic)
        self._need_fresh = False  # the link came back: read() waits for a reading sent since
        self._conn = Connection(
            port,
            baudrate=baudrate,
            timeout_s=timeout_s,
            handshake_timeout_s=handshake_timeout_s,
            max_reconnects=max_reconnects,
            heartbeat_period_s=heartbeat_period_s,
            stats=self._stats,
            on_hello=self._adopt,
        )

    # -- Rig interface ----------------------------------------------------------------------
    @property
    def info(self) -> RigInfo:
        return RigInfo("serial", self.hello.n_bellows, self.hello.firmware_version_str, self._port)

    def read(self) -> Reading:
        """Newest reading: within a cycle at most one stream period (+ its transmission) old."""
        self._check_usable()
        stale = time.monotonic() - self._conn.last_service_s > _STALE_AFTER_S
        self._service(0.0)
        if self._need_fresh:
            self._need_fresh = False
            return self._wait_for_reading(self._n_readings)
        if stale:  # what the OS buffered was handled (faults, force checks) but may be old
            self._stats.stale_reads += 1
            return self._wait_for_reading(self._n_readings)
        if self._latest is None:
            return self._wait_for_reading(0)
        self._returned = self._n_readings
        self._age.add(time.monotonic() - self._latest_rx_s)
        return self._latest

    def declared_delay_s(self, dt_s: float) -> float:
        """Sensing-to-actuation delay (s): the measured mean age of the readings read() hands
        out (half a stream period until some are measured), plus the SENSORS frame's time on
        the wire (the reading is taken before it is sent), the COMMAND frame's, and the
        firmware's apply time (it applies a command in the loop pass that parses it)."""
        stream_s = 1.0 / max(self.hello.stream_hz, 1)
        age = self._age.mean if self._age.n else 0.5 * stream_s
        return age + 10.0 * self._cycle_bytes() / self._baudrate + FIRMWARE_APPLY_S

    def _cycle_bytes(self) -> int:
        """Bytes on the wire of one SENSORS and one COMMAND of this device (with delimiters),
        the largest the counts can make them (COBS adds a byte per run of non-zero bytes)."""
        n = self.hello.n_bellows
        busy = (0x7FFF,) * n
        pressure = busy if self.hello.has_pressure else None
        sensors = Sensors(0xFFFFFFFF, 1 if pressure else 0, busy, busy, pressure)
        return len(encode_message(sensors, 0xFFFF)) + len(encode_message(Command(busy), 0xFFFF))

    def read_next(self) -> Reading:
        """The first reading newer than the last one read() or read_next() returned."""
        self._check_usable()
        return self._wait_for_reading(self._returned)

    def command(self, pressure_pa: ArrayLike) -> None:
        """Send set-points (Pa), clamped to the host's and the firmware's pressure limits."""
        self._check_usable()
        n = self.hello.n_bellows
        p = np.asarray(pressure_pa, dtype=np.float64)
        if p.shape != (n,):
            self._conn.vent_quietly()
            raise ValueError(f"pressure_pa: expected shape ({n},), found {p.shape}; rig vented")
        bad = np.flatnonzero(~np.isfinite(p))
        if bad.size:
            i = int(bad[0])
            self._fail(SafetyLimitError(f"command for bellow {i} is {p[i]}; rig vented", bellow=i))
        lo, hi = self.pressure_limits_pa
        if np.any(p < lo) or np.any(p > hi):
            self._stats.commands_clamped += 1
        counts = self.calibration.command_counts(p, lo, hi)
        msg = Command(tuple(int(c) for c in counts))
        self._guard(lambda: self._conn.send(msg))

    def advance(self, dt_s: float) -> None:
        """Let one cycle pass. With its own clock: return at this cycle's deadline (the previous
        deadline + dt_s), servicing the line; a cycle that starts more than dt_s late restarts
        the schedule rather than sprint. With an external clock: service the line once (faults,
        force checks, a heartbeat when due) and return; the caller's pacer does the waiting.
        """
        self._check_usable()
        _check(dt_s >= 0 and math.isfinite(dt_s), "advance.dt_s", "must be >= 0", dt_s)
        self._service(0.0)
        if self.external_clock:
            return
        if self._pacer is None:
            self._pacer = DeadlinePacer(dt_s if dt_s > 0 else 1.0, spin_s=0.0, max_behind=1)
            self._pacer.restart()
        missed = self._pacer.missed
        self._pacer.wait(self.service, dt_s)
        self._stats.deadline_overruns += self._pacer.missed - missed

    def service(self, timeout_s: float) -> None:
        """Service the line for up to timeout_s: handle what arrives (readings checked against
        the force limit, faults), heartbeat when due. Returns early when a frame arrives."""
        self._check_usable()
        self._service(min(max(timeout_s, 0.0), self._conn.heartbeat_s))

    def vent(self) -> None:
        if self._closed:
            raise RigConnectionError(f"SerialRig on {self._port} is closed")
        if self._fault is not None:
            self._conn.vent_quietly()
            return
        self._guard(lambda: self._conn.send(Vent()))

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._conn.close()

    def __enter__(self) -> SerialRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- more than the Rig interface ----------------------------------------------------------
    @property
    def stats(self) -> LinkStats:
        return replace(self._stats)

    @property
    def hello(self) -> Hello:
        assert self._hello is not None, "set by the handshake in __init__"
        return self._hello

    @property
    def calibration(self) -> CountsCalibration:
        return self.hello.calibration if self._cal_override is None else self._cal_override

    @property
    def pressure_limits_pa(self) -> tuple[float, float]:
        """Command clamp: the narrower of the host's limits and the firmware's (Pa)."""
        return (
            max(self._limits_pa[0], float(self.hello.pressure_min_pa)),
            min(self._limits_pa[1], float(self.hello.pressure_max_pa)),
        )

    # -- inside -------------------------------------------------------------------------------
    def _adopt(self, hello: Hello) -> None:
        cal = self._cal_override
        if cal is not None and cal.n_bellows != hello.n_bellows:
            raise ValueError(
                f"calibration: has {cal.n_bellows} bellows, the device reports {hello.n_bellows}"
            )
        self._hello = hello
        self._clock.reconnected()

    def _service(self, timeout_s: float) -> None:
        for msg in self._guard(lambda: self._conn.poll(timeout_s)):
            if isinstance(msg, Sensors):
                self._on_sensors(msg)
            elif isinstance(msg, Fault):
                self._on_fault(msg)

    def _wait_for_reading(self, after: int) -> Reading:
        deadline = time.monotonic() + self._timeout_s
        while self._n_readings <= after:
            left = deadline - time.monotonic()
            if left <= 0:
                self._guard(lambda: self._conn.lost("no SENSORS in time"))
                deadline = time.monotonic() + self._timeout_s
                continue
            self._service(min(left, self._conn.heartbeat_s))
        self._returned = self._n_readings
        assert self._latest is not None
        return self._latest

    def _on_sensors(self, msg: Sensors) -> None:
        cal = self.calibration
        force_n = cal.force_n(msg.force_counts)
        over = force_n > self._force_limit_n
        if over.any():
            i = int(np.argmax(np.where(over, force_n, -np.inf)))
            why = f"force {force_n[i]:.3f} N is above the limit {self._force_limit_n:.3f} N"
            self._fail(SafetyLimitError(f"bellow {i}: {why}; rig vented", bellow=i))
        counts = msg.pressure_counts
        pressure = None if counts is None else cal.pressure_pa(counts)
        t_s = self._clock.time_s(msg.t_us)
        # Reading.force_n is >= 0 by contract (as in SimulatedRig); the limit saw the raw value.
        contact_n = np.maximum(force_n, 0.0)
        self._latest = Reading(t_s, cal.disp_m(msg.disp_counts), contact_n, pressure)
        self._latest_rx_s = time.monotonic()
        self._n_readings += 1
        self._conn.got_data()

    def _on_fault(self, msg: Fault) -> None:
        self._stats.faults += 1
        b = msg.bellow
        if msg.code == FaultCode.FORCE_LIMIT:
            f = self.calibration.force_n_of(b, msg.value)
            why = f"firmware force limit on bellow {b}: {f:.3f} N"
            self._fail(SafetyLimitError(f"{why}; rig vented", bellow=b))
        if msg.code == FaultCode.SENSOR:
            why = f"sensor of bellow {b} stopped answering on I2C; check its wiring and the mux"
            self._fail(RigConnectionError(f"{why}; rig vented"))
        if msg.code == FaultCode.WATCHDOG:
            self._stats.watchdog_trips += 1
            log.warning(
                "%s: firmware watchdog vented the rig after %d ms without COMMAND/HEARTBEAT; "
                "the next command resumes",
                self._port,
                msg.value,
            )
        else:
            log.info(
                "%s: firmware fault %d, bellow %d, value %d", self._port, msg.code, b, msg.value
            )

    def _guard(self, fn: Callable[[], T]) -> T:
        try:
            return fn()
        except (RigConnectionError, FrameError) as exc:
            self._fail(exc)

    def _check_usable(self) -> None:
        if self._closed:
            raise RigConnectionError(f"SerialRig on {self._port} is closed; open a new one")
        f = self._fault
        if f is None:
            return
        if type(f) is RigConnectionError and self._link_back():
            return
        msg = f"rig is faulted and vented ({f}); close it and open a new SerialRig"
        if isinstance(f, SafetyLimitError):
            raise SafetyLimitError(msg, bellow=f.bellow) from f
        raise type(f)(msg) from f

    def _link_back(self) -> bool:
        """After the link was lost: one attempt to connect again, at most every RETRY_LINK_S
        (a held run probes each period; a dead port fails at once, a live one answers HELLO).
        The link back, the fault is cleared and the rig usable: the firmware came up vented,
        and rig time goes on from the last sample (the clock's reconnected). A safety fault
        or a bad frame stays final."""
        now = time.monotonic()
        if now - self._link_tried_s < RETRY_LINK_S:
            return False
        self._link_tried_s = now
        if not self._conn.retry():
            return False
        self._fault = None
        self._need_fresh = True  # what was read before the loss is not the rig now
        return True

    def _fail(self, exc: RigError) -> NoReturn:
        if self._fault is None:
            self._fault = exc
        self._conn.vent_quietly()
        raise exc


class _RunningMean:
    """Count and mean of the values added (Welford's update, no list kept)."""

    def __init__(self) -> None:
        self.n = 0
        self.mean = 0.0

    def add(self, value: float) -> None:
        self.n += 1
        self.mean += (value - self.mean) / self.n


class _RigClock:
    """Device time (u32 us, wraps every 71.6 min) unwrapped into seconds, continuous across
    reconnects: after one, rig time resumes from the last sample plus the host time since."""

    def __init__(self) -> None:
        self._last_us: int | None = None
        self._accum_us = 0
        self._offset_s = 0.0
        self._last_s = 0.0
        self._last_host_s: float | None = None

    def reconnected(self) -> None:
        if self._last_host_s is not None:
            self._offset_s = self._last_s + (time.monotonic() - self._last_host_s)
        self._last_us, self._accum_us = None, 0

    def time_s(self, t_us: int) -> float:
        if self._last_us is not None:
            self._accum_us += (t_us - self._last_us) & 0xFFFFFFFF
        self._last_us = t_us
        self._last_s = self._offset_s + 1e-6 * self._accum_us
        self._last_host_s = time.monotonic()
        return self._last_s
