"""The e-stop channel and the gains mailbox: never blocking the server, latest gains win, an
acknowledgement only after the worker says so (across a real spawned process)."""

from __future__ import annotations

import multiprocessing
import time

from backend.worker.channels import EstopChannel, GainsMailbox, WorkerEstop
from backend.worker.messages import SetGains

CTX = multiprocessing.get_context("spawn")


def gains(run_id: int, stiffness: float) -> SetGains:
    return SetGains(run_id, 10.0, 140.0, stiffness, 0.0, ramp_s=None, enabled=None)


def test_mailbox_keeps_only_the_latest_and_gives_it_once() -> None:
    box = GainsMailbox(CTX)
    assert box.take() is None
    for k in range(400):  # a dragged slider
        box.post(gains(3, 500.0 + k))
    taken = box.take()
    assert taken == gains(3, 899.0)
    assert box.take() is None  # nothing new
    box.post(SetGains(3, 1.0, 2.0, 3.0, 0.5, ramp_s=0.25, enabled=False))
    assert box.take() == SetGains(3, 1.0, 2.0, 3.0, 0.5, ramp_s=0.25, enabled=False)


def test_mailbox_refuses_a_half_written_slot() -> None:
    box = GainsMailbox(CTX)
    box.post(gains(1, 100.0))
    box.shared[0] += 1  # a writer in the middle of its write (odd sequence number)
    assert box.take() is None
    box.shared[0] += 1  # ... done
    assert box.take() is not None


def test_trigger_never_blocks_even_when_nobody_reads() -> None:
    channel = EstopChannel(CTX)
    t0 = time.perf_counter()
    for _ in range(100_000):  # far more than a pipe buffer of wake-up bytes
        channel.trigger()
    assert time.perf_counter() - t0 < 5.0
    assert channel.last_seq == 100_000 and not channel.acknowledged(1)


def _worker(end: WorkerEstop, outcome: str) -> None:
    end.setup()
    from multiprocessing.connection import wait

    wait([end], 10.0)  # wakes on the e-stop
    seq = end.pending()
    end.acknowledge(seq, outcome=outcome, run_id=7)


def test_a_spawned_worker_wakes_and_acknowledges() -> None:
    channel = EstopChannel(CTX)
    process = CTX.Process(target=_worker, args=(channel.worker_end, "vented"))
    process.start()
    channel.close_worker_end()
    time.sleep(0.5)  # the child is waiting on the wake pipe
    seq = channel.trigger()
    deadline = time.monotonic() + 10.0
    while not channel.acknowledged(seq) and time.monotonic() < deadline:
        time.sleep(0.001)
    process.join(10.0)
    assert channel.acknowledged(seq)
    assert channel.ack_detail() == ("vented", 7)
