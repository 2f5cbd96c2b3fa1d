"""The spans a run was suspended (its `suspend` and `resume` events), and a recording without
them: metrics are computed over what the run did while it ran, not while it was held.

The samples a hold stored (a relaxed or a vented hold that still read) are taken out and the
rest re-timed contiguously at the run's rate (t = t₀ + k·dt), so no integral counts the held
time and no threshold crossing is counted across a seam. A hold with no step (a lost link, a
faulty sensor) stored nothing to take out, and is counted in held_s all the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection, select
from sqlmodel import col

from backend.db.models import Event
from loop.closed_loop import Recording


@dataclass(frozen=True)
class HeldSpan:
    """Control steps [first, end) held, and how long the hold lasted (s)."""

    first: int
    end: int
    held_s: float


def held_spans(conn: Connection, *, run_id: int) -> list[HeldSpan]:
    """Each resume of the run with the suspend before it, in order."""
    query = (
        select(col(Event.kind), col(Event.data))
        .where(col(Event.run_id) == run_id, col(Event.kind).in_(("suspend", "resume")))
        .order_by(col(Event.id))
    )
    spans, since = [], None
    for kind, data in conn.execute(query):
        data = data or {}
        if kind == "suspend":
            since = int(data.get("step", 0))
        elif since is not None:
            spans.append(HeldSpan(since, int(data.get("step", since)), float(data["held_s"])))
            since = None
    return spans


def without_held(
    recording: Recording, steps: NDArray[np.int64], spans: list[HeldSpan], dt_s: float
) -> Recording:
    """The recording without the steps of any span, re-timed at dt_s (module docstring)."""
    keep = np.ones(steps.size, dtype=bool)
    for span in spans:
        keep &= ~((steps >= span.first) & (steps < span.end))
    if keep.all():
        return recording
    t = recording.t_s[keep]
    retimed = t[0] + np.arange(t.size) * dt_s if t.size else t
    return Recording(retimed, {k: v[keep] for k, v in recording.fields.items()})
