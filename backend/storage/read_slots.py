"""How many heavy reads (a run's samples as JSON or CSV, metrics, comparisons) run at once, and
where the others wait.

Each is a few hundred milliseconds of Python holding the GIL; sixteen at once leave the event
loop (which answers the e-stop) waiting its turn for the GIL behind all of them, 130 ms and
more. With at most HEAVY_READS running, the rest wait on a semaphore (without the GIL), are
served in turn, and the e-stop is answered within milliseconds. One at a time: with the GIL a
second one adds no throughput, only another thread the loop must wait for.

A route waits for its turn on the event loop (`await run_heavy(...)`), not in a thread: a flood
of reads then holds none of the server's 40 request threads, which stay free for the other
routes (a gain change, the status), and no thread is woken, runnable, for each queued read.
Services that are called in a thread (profiles, the twin's inputs, replay, compare) take
`heavy_read()` directly. The semaphore is not re-entrant: a function given to `run_heavy` must
never take `heavy_read()` itself.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import ParamSpec, TypeVar

import anyio
import anyio.to_thread

HEAVY_READS = 1
_slots = threading.BoundedSemaphore(HEAVY_READS)
#: The routes' turn, taken on the event loop before a thread is: one thread at a time from them.
_route_turns = anyio.CapacityLimiter(HEAVY_READS)

P = ParamSpec("P")
T = TypeVar("T")


@contextmanager
def heavy_read() -> Iterator[None]:
    with _slots:
        yield


def _under_slot(fn: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> T:
    with heavy_read():
        return fn(*args, **kwargs)


async def run_heavy(fn: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> T:
    """fn(*args, **kwargs) in a thread under heavy_read(), after waiting for the routes' turn on
    the event loop (see the module's docstring)."""
    return await anyio.to_thread.run_sync(
        lambda: _under_slot(fn, *args, **kwargs), limiter=_route_turns
    )
