"""The two paths to the worker that are not the command pipe: the emergency stop, and the
one-slot gains mailbox. Neither can block the server, whatever state the worker is in.

EstopChannel: a shared-memory word the server bumps (request sequence number) plus one byte
written to a non-blocking wake pipe, so a worker waiting anywhere (idle, pacer wait) wakes at
once; the worker also reads the word before every step. When it has called rig.vent() the
worker stores the sequence number it handled (and whether a rig was vented) in a second word,
which the server reads when a byte arrives on the ack pipe, waiting a bounded time. No lock is
shared with the worker (a stopped or killed worker cannot hold one), no queue a client can
fill: a full wake pipe already means "wake up".

GainsMailbox: the latest SetGains in shared memory under a sequence lock (odd while the server
writes, even when done; the worker keeps a copy only if the number did not change while it
read). A dragged slider's 400 PUTs overwrite one slot; the worker applies the newest before
its next step.
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from backend.worker.messages import SetGains

# shared words of the e-stop channel
_REQUEST, _ACK, _ACK_VENTED, _ACK_RUN = range(4)
_NO_RUN = -1.0
ESTOP_OUTCOMES = ("vented", "vent_failed", "no_rig")


@dataclass
class WorkerEstop:
    """The worker's end: read the request word, wait on the wake pipe, acknowledge (the ack
    word, then a byte on the ack pipe so the server wakes at once rather than poll)."""

    shared: Any  # multiprocessing RawArray("d", 4)
    wake: Connection
    ack: Connection
    handled: int = 0

    def setup(self) -> None:
        os.set_blocking(self.wake.fileno(), False)
        os.set_blocking(self.ack.fileno(), False)

    def fileno(self) -> int:
        return self.wake.fileno()

    def pending(self) -> int:
        """The sequence number of an e-stop not yet handled, else 0 (one memory read)."""
        seq = int(self.shared[_REQUEST])
        return seq if seq > self.handled else 0

    def drain(self) -> None:
        with contextlib.suppress(BlockingIOError, OSError):
            while os.read(self.wake.fileno(), 4096):
                pass

    def acknowledge(self, seq: int, *, outcome: str, run_id: int | None) -> None:
        """After rig.vent(): outcome is one of ESTOP_OUTCOMES ("vented": it returned;
        "vent_failed": it raised; "no_rig": no rig was open, nothing to vent)."""
        self.shared[_ACK_VENTED] = float(ESTOP_OUTCOMES.index(outcome))
        self.shared[_ACK_RUN] = _NO_RUN if run_id is None else float(run_id)
        self.shared[_ACK] = float(seq)  # last: the server reads the others once it sees this
        self.handled = seq
        self.drain()
        with contextlib.suppress(BlockingIOError, OSError):  # full: the server is awake anyway
            os.write(self.ack.fileno(), b"!")


class EstopChannel:
    """The server's end. `trigger()` never blocks; `acknowledged(seq)` is one memory read."""

    def __init__(self, ctx: Any) -> None:
        self.shared = ctx.RawArray("d", 4)
        wake_recv, self._wake_send = ctx.Pipe(duplex=False)
        os.set_blocking(self._wake_send.fileno(), False)
        self.ack_recv, ack_send = ctx.Pipe(duplex=False)
        os.set_blocking(self.ack_recv.fileno(), False)
        self.worker_end = WorkerEstop(self.shared, wake_recv, ack_send)
        self._lock = threading.Lock()  # e-stop callers only, held for a memory write
        self._seq = 0

    def close_worker_end(self) -> None:
        """After the spawn: the child holds its own copy of the wake pipe's read end."""
        self.worker_end.wake.close()
        self.worker_end.ack.close()

    def drain_acks(self) -> None:
        with contextlib.suppress(BlockingIOError, OSError):
            while os.read(self.ack_recv.fileno(), 4096):
                pass

    def trigger(self) -> int:
        with self._lock:
            self._seq += 1
            seq = self._seq
            self.shared[_REQUEST] = float(seq)
        with contextlib.suppress(BlockingIOError, OSError):
            os.write(self._wake_send.fileno(), b"!")
        return seq

    @property
    def last_seq(self) -> int:
        """The newest e-stop sent (0: none yet)."""
        return self._seq

    def acknowledged(self, seq: int) -> bool:
        return int(self.shared[_ACK]) >= seq

    def ack_detail(self) -> tuple[str, int | None]:
        """(outcome, the run that was live) of the last acknowledgement."""
        run = self.shared[_ACK_RUN]
        outcome = ESTOP_OUTCOMES[int(self.shared[_ACK_VENTED])]
        return outcome, None if run == _NO_RUN else int(run)


# mailbox words: sequence, then the SetGains fields (NaN ramp_s: None; enabled -1: None)
_FIELDS = ("run_id", "mass_kg", "damping_n_s_per_m", "stiffness_n_per_m", "force_setpoint_n")
_N_WORDS = 1 + len(_FIELDS) + 2


class GainsMailbox:
    """One slot, latest wins. `post` (server, any thread) and `take` (worker) never block on
    each other: the server's lock only orders its own writers."""

    def __init__(self, ctx: Any) -> None:
        self.shared = ctx.RawArray("d", _N_WORDS)
        self._lock = threading.Lock()
        self._seen = 0

    def __getstate__(self) -> dict[str, Any]:
        return {"shared": self.shared}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.shared = state["shared"]
        self._lock = threading.Lock()
        self._seen = 0

    def post(self, gains: SetGains) -> None:
        words = [float(getattr(gains, name)) for name in _FIELDS]
        words.append(math.nan if gains.ramp_s is None else float(gains.ramp_s))
        words.append(-1.0 if gains.enabled is None else float(gains.enabled))
        with self._lock:
            seq = int(self.shared[0])
            self.shared[0] = float(seq + 1)  # odd: being written
            self.shared[1:] = words
            self.shared[0] = float(seq + 2)

    def take(self) -> SetGains | None:
        """The newest gains not taken yet, or None (nothing new, or a write in progress)."""
        seq = int(self.shared[0])
        if seq == self._seen or seq % 2:
            return None
        words = list(self.shared[1:])
        if int(self.shared[0]) != seq:
            return None  # overwritten while we read: the next step takes the newer one
        self._seen = seq
        ramp_s, enabled = words[len(_FIELDS)], words[len(_FIELDS) + 1]
        values = dict(zip(_FIELDS, words, strict=False))
        return SetGains(
            run_id=int(values.pop("run_id")),
            **values,
            ramp_s=None if math.isnan(ramp_s) else ramp_s,
            enabled=None if enabled < 0 else bool(enabled),
        )
