"""Ending a ProcessPoolExecutor when the service stops, with nothing left behind.

A pool's queues hold named POSIX semaphores (five per ProcessPoolExecutor, two per SimpleQueue),
unlinked when their objects are freed or by multiprocessing's exit handlers. The server's
process never runs those: uvicorn ends it by raising the SIGTERM it caught again, after the
app's shutdown. So whatever is still alive then is left to the resource tracker, which said
"There appear to be 12 leaked semaphore objects to clean up at shutdown" (the twin pool's, and
the study point runs'). `stop_pool` frees them during the app's shutdown instead.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

#: How long a pool's process is given to end once terminated (s).
JOIN_S = 5.0


def stop_pool(executor: ProcessPoolExecutor) -> None:
    """Cancel what waits, terminate the pool's processes (a job in flight is abandoned: the
    service is stopping, and waiting for a long simulation would hold its shutdown), then shut
    the pool down and wait for its manager thread, which closes and drops its queues."""
    # No public handle on the processes before Python 3.14 (terminate_workers).
    processes = list((getattr(executor, "_processes", None) or {}).values())
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(JOIN_S)
    executor.shutdown(wait=True, cancel_futures=True)
