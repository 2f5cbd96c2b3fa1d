"""stop_pool ends a process pool at once, a job in flight included, and frees what it held."""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import CancelledError, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import pytest

from backend.process_pool import stop_pool


def test_a_pool_with_a_long_job_in_flight_stops_at_once() -> None:
    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    running = pool.submit(time.sleep, 120.0)
    waiting = pool.submit(time.sleep, 120.0)
    deadline = time.monotonic() + 30
    while not running.running():  # the process has started and taken the first job
        assert time.monotonic() < deadline
        time.sleep(0.05)
    processes = list(pool._processes.values())
    t0 = time.monotonic()
    stop_pool(pool)
    assert time.monotonic() - t0 < 10.0
    assert processes and not any(p.is_alive() for p in processes)
    with pytest.raises(BrokenProcessPool):
        running.result(timeout=1)
    with pytest.raises((CancelledError, BrokenProcessPool)):  # whichever came first
        waiting.result(timeout=1)
    assert pool._call_queue is None and pool._result_queue is None  # dropped: freed now


def test_an_idle_pool_stops_too() -> None:
    pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
    assert pool.submit(abs, -3).result(timeout=30) == 3
    stop_pool(pool)
    assert pool._result_queue is None
