"""How many heavy reads (a run's samples as JSON or CSV, metrics, comparisons) run at once.

Each is a few hundred milliseconds of Python holding the GIL; sixteen at once leave the event
loop (which answers the e-stop) waiting its turn for the GIL behind all of them, 130 ms and
more. With at most HEAVY_READS running, the rest wait on a semaphore (without the GIL), are
served in turn, and the e-stop is answered within milliseconds. One at a time: with the GIL a
second one adds no throughput, only another thread the loop must wait for.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

HEAVY_READS = 1
_slots = threading.BoundedSemaphore(HEAVY_READS)


@contextmanager
def heavy_read() -> Iterator[None]:
    with _slots:
        yield
