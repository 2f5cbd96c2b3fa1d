"""Scheduling of the worker process: a higher priority, and SCHED_FIFO while a run is paced."""

from __future__ import annotations

import contextlib
import os


def raise_priority(nice: int) -> int:
    """Ask the OS to schedule this process ahead of the server and the rest (lower nice value);
    needs CAP_SYS_NICE (root, or a raised RLIMIT_NICE). Returns the nice value in effect."""
    with contextlib.suppress(PermissionError, OSError):
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    return os.getpriority(os.PRIO_PROCESS, 0)


def set_scheduler(rt_priority: int) -> str:
    """SCHED_FIFO at rt_priority (1..99) for a real-time run, or back to normal scheduling (0).

    Under load a normal process waits for the CPU for tens of milliseconds (measured: p99 step
    wall time 12 ms for 0.4 ms of CPU, on 2 busy cores); a FIFO process runs as soon as it wakes.
    Used only while a real-time run is paced, never for as-fast-as-possible runs, which would
    hold a core. Needs CAP_SYS_NICE or an rtprio limit; returns the policy in effect.
    """
    try:
        if rt_priority > 0:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(rt_priority))
            return f"fifo:{rt_priority}"
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (PermissionError, OSError, AttributeError):
        pass
    return f"other:nice={os.getpriority(os.PRIO_PROCESS, 0)}"
