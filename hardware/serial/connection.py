"""A link that survives: reconnect with backoff, heartbeats, and a silent line noticed.

SerialRig asks for messages and sends commands; this layer keeps a Link to the firmware open
underneath. A lost link (pyserial error, or no frame for `timeout_s`) is re-opened with
exponential backoff, at most `max_reconnects` times without a SENSORS frame in between; then
RigConnectionError. A device of another protocol version raises FrameError at once.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable

from hardware.errors import FrameError, RigConnectionError, RigError
from hardware.serial.codec import Heartbeat, Hello, Message, Vent
from hardware.serial.link import Link, LinkStats
from hardware.serial.transport import Transport

log = logging.getLogger(__name__)

BACKOFF_S = 0.1  # first reconnect delay, doubled on each further attempt


class Connection:
    """The firmware at `port`, reconnected as needed. `on_hello` runs after every handshake."""

    def __init__(
        self,
        port: str,
        *,
        baudrate: int,
        timeout_s: float,
        handshake_timeout_s: float,
        max_reconnects: int,
        heartbeat_period_s: float,
        stats: LinkStats,
        on_hello: Callable[[Hello], None],
    ) -> None:
        self.port = port
        self._baudrate = baudrate
        self._timeout_s = timeout_s
        self._handshake_timeout_s = handshake_timeout_s
        self._max_reconnects = max_reconnects
        self._heartbeat_wanted_s = heartbeat_period_s
        self._stats = stats
        self._on_hello = on_hello
        self._link: Link | None = None
        self._attempts = 0  # reconnect attempts since the last good SENSORS (see got_data)
        self.heartbeat_s = heartbeat_period_s
        self.last_service_s = self._last_frame_s = time.monotonic()
        self._connect()

    def _connect(self) -> None:
        transport = Transport(self.port, baudrate=self._baudrate, write_timeout_s=self._timeout_s)
        link = Link(transport, self._stats)
        try:
            hello = link.handshake(self._handshake_timeout_s)
            self._on_hello(hello)
        except BaseException:
            transport.close()
            raise
        # Five heartbeats a watchdog period: a host stalled for up to 4/5 of it stays alive.
        self.heartbeat_s = min(self._heartbeat_wanted_s, hello.watchdog_ms / 5000.0)
        self._link = link
        self.last_service_s = self._last_frame_s = time.monotonic()

    def _reconnect(self, cause: RigConnectionError) -> None:
        self._drop()
        last: Exception = cause
        while self._attempts < self._max_reconnects:
            time.sleep(BACKOFF_S * 2**self._attempts)
            self._attempts += 1
            try:
                self._connect()
            except FrameError:
                raise  # another protocol version will not go away by retrying
            except RigConnectionError as exc:
                last = exc
                continue
            self._stats.reconnects += 1
            log.warning("%s: link re-established after: %s", self.port, cause)
            return
        raise RigConnectionError(
            f"lost the link to {self.port} ({cause}); {self._max_reconnects} reconnect "
            f"attempts failed, last: {last}"
        ) from cause

    def retry(self) -> bool:
        """One attempt to connect again after the reconnects ran out (a board replugged, an
        emulator restarted behind the same path): True with the link up and the reconnect
        budget full, False when the port does not answer yet. A device of another protocol
        version raises FrameError, as at the first connect."""
        self._drop()
        try:
            self._connect()
        except RigConnectionError:
            return False
        self._attempts = 0
        self._stats.reconnects += 1
        log.warning("%s: link re-established", self.port)
        return True

    def _require(self) -> Link:
        if self._link is None:
            raise RigConnectionError(f"no link to {self.port}")
        return self._link

    def got_data(self) -> None:
        """A good SENSORS arrived: the reconnect budget is full again."""
        self._attempts = 0

    def send(self, msg: Message) -> None:
        """Send msg; after a lost link, reconnect and send it again (the firmware vented)."""
        try:
            self._require().send(msg)
        except RigConnectionError as exc:
            self._reconnect(exc)
            self._require().send(msg)

    def poll(self, timeout_s: float) -> list[Message]:
        """Messages that have arrived (waiting up to timeout_s); heartbeat if due."""
        try:
            return self._exchange(self._require(), timeout_s)
        except RigConnectionError as exc:
            self._reconnect(exc)
            return []

    def _exchange(self, link: Link, timeout_s: float) -> list[Message]:
        frames = [msg for _, msg in link.receive(timeout_s)]
        now = time.monotonic()
        self.last_service_s = now
        if frames:
            self._last_frame_s = now
        elif now - self._last_frame_s > self._timeout_s:
            raise RigConnectionError(f"no frame from {self.port} for {self._timeout_s:.2f} s")
        if now - link.last_tx_s >= self.heartbeat_s:
            link.send(Heartbeat())
            self._stats.heartbeats_sent += 1
        return frames

    def lost(self, why: str) -> None:
        """The caller saw no data in time: treat the link as lost."""
        self._reconnect(RigConnectionError(f"{self.port}: {why}"))

    def vent_quietly(self) -> None:
        """VENT, best effort: a dead line cannot be helped (the firmware watchdog vents)."""
        if self._link is not None:
            with contextlib.suppress(RigError):
                self._link.send(Vent())

    def _drop(self) -> None:
        if self._link is not None:
            self._link.transport.close()
            self._link = None

    def close(self) -> None:
        self.vent_quietly()
        self._drop()
