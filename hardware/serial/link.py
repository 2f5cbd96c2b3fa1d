"""One open connection to the firmware: frames out and in, sequence numbers, counters, HELLO.

The link counts, it does not judge: a corrupt or out-of-sequence frame is tallied in `LinkStats`
and skipped. What to do about lost links and faults is SerialRig's business.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from hardware.errors import FrameError, RigConnectionError
from hardware.serial.codec import (
    PROTOCOL_VERSION,
    Deframer,
    Header,
    Hello,
    HelloRequest,
    Message,
    MsgType,
    decode_frame,
    decode_hello,
    decode_message,
    encode_message,
)
from hardware.serial.transport import Transport

HELLO_RETRY_S = 0.25  # HELLO_REQUEST is repeated this often until HELLO arrives


@dataclass(slots=True)
class LinkStats:
    """Counters of a SerialRig since it was opened (`SerialRig.stats` hands out copies).

    frames_ok: frames that decoded; frames_dropped: device sequence numbers never received
    intact (lost on the line or corrupted); frames_corrupt: chunks that failed COBS, CRC,
    length or version checks (garbage included); reconnects: links re-established; faults:
    FAULT frames from the firmware, of which watchdog_trips were its watchdog;
    commands_clamped: commands the host clamped to the pressure limits; heartbeats_sent;
    deadline_overruns: advance() calls that started after their deadline; stale_reads: reads
    that waited for a fresh frame because the line had gone unserviced for 200 ms.
    """

    frames_ok: int = 0
    frames_dropped: int = 0
    frames_corrupt: int = 0
    reconnects: int = 0
    faults: int = 0
    watchdog_trips: int = 0
    commands_clamped: int = 0
    heartbeats_sent: int = 0
    deadline_overruns: int = 0
    stale_reads: int = 0


class Link:
    """Framing, sequence numbers and the HELLO handshake over one Transport."""

    def __init__(
        self, transport: Transport, counters: LinkStats, version: int = PROTOCOL_VERSION
    ) -> None:
        self.transport = transport
        self.version = version
        self.last_tx_s = -float("inf")
        self._counters = counters
        self._deframer = Deframer()
        self._pending: list[bytes] = []  # chunks that arrived with HELLO
        self._tx_seq = 0
        self._rx_expected: int | None = None

    def send(self, msg: Message) -> None:
        self.transport.write(encode_message(msg, self._tx_seq, self.version))
        self._tx_seq = (self._tx_seq + 1) & 0xFFFF
        self.last_tx_s = time.monotonic()

    def receive(self, timeout_s: float) -> list[tuple[Header, Message]]:
        """Every message that has arrived, waiting up to timeout_s for the first byte."""
        chunks = self._pending + self._chunks(timeout_s)
        self._pending = []
        out: list[tuple[Header, Message]] = []
        for chunk in chunks:
            try:
                header, msg = decode_message(chunk, self.version)
            except FrameError:
                self._counters.frames_corrupt += 1
                continue
            self._track_seq(header.seq)
            self._counters.frames_ok += 1
            out.append((header, msg))
        return out

    def _chunks(self, timeout_s: float) -> list[bytes]:
        data = self.transport.read(timeout_s)
        if not data:
            return []
        before = self._deframer.overflows
        chunks = self._deframer.feed(data)
        self._counters.frames_corrupt += self._deframer.overflows - before
        return chunks

    def _track_seq(self, seq: int) -> None:
        if self._rx_expected is not None:
            gap = (seq - self._rx_expected) & 0xFFFF
            if gap < 0x8000:  # a larger "gap" is a repeat or reordering, not a loss
                self._counters.frames_dropped += gap
        self._rx_expected = (seq + 1) & 0xFFFF

    def discard_input(self) -> None:
        """Drop buffered input; the next frame starts a new sequence baseline."""
        self.transport.discard_input()
        self._deframer.reset()
        self._pending = []
        self._rx_expected = None

    def handshake(self, timeout_s: float) -> Hello:
        """Send HELLO_REQUEST (repeated) until HELLO arrives; check the protocol version.

        Raises FrameError naming both versions on a mismatch, RigConnectionError on silence.
        Frames other than HELLO, and the tail of a frame sent before we listened, are skipped
        uncounted.
        """
        self.discard_input()
        self.transport.write(b"\x00")  # ends any half frame the device is holding
        end = time.monotonic() + timeout_s
        next_request = 0.0
        while (now := time.monotonic()) < end:
            if now >= next_request:
                self.send(HelloRequest())
                next_request = now + HELLO_RETRY_S
            chunks = self._deframer.feed(self.transport.read(min(end, next_request) - now))
            for i, chunk in enumerate(chunks):
                try:
                    header, payload = decode_frame(chunk)
                except FrameError:
                    continue
                if header.msg_type != MsgType.HELLO:
                    continue
                if header.version != self.version:
                    raise FrameError(
                        f"{self.transport.url}: device speaks protocol version {header.version}, "
                        f"this host speaks {self.version}; flash matching firmware "
                        "(hardware/firmware) or update the host"
                    )
                hello = decode_hello(payload)
                self._rx_expected = (header.seq + 1) & 0xFFFF
                self._pending = chunks[i + 1 :]
                return hello
        raise RigConnectionError(
            f"no HELLO from {self.transport.url} within {timeout_s:.2f} s: is the Antrum "
            "firmware running, and is this the right port and baud rate?"
        )
