"""How far two runs' stored samples are apart, step by step (a replay against its source).

For every signal (t_s and each SAMPLE_FIELDS name, SI units) the largest |a − b| over the steps
both runs hold, read CHUNK_STEPS at a time so a long run costs a bounded amount of memory. Two
runs are `identical` when every shared step is equal bit for bit (NaN equal to NaN: a stored
value is never NaN, but the comparison should not claim a difference if one were) and both hold
the same steps.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sqlalchemy import Connection

from backend.storage.layout import SIGNALS
from backend.storage.reads import extent, read_range

CHUNK_STEPS = 65_536


def sample_difference(conn: Connection, *, run_id: int, other_id: int) -> dict[str, Any]:
    """{run_id, other_id, steps_compared, steps_only_in_run, steps_only_in_other, identical,
    max_abs_difference: {signal: float}, first_different_step}."""
    mine, theirs = extent(conn, run_id=run_id), extent(conn, run_id=other_id)
    worst = dict.fromkeys(SIGNALS, 0.0)
    compared = only_mine = only_theirs = 0
    first_different: int | None = None
    end = max(mine.end_step if mine else 0, theirs.end_step if theirs else 0)
    for start in range(0, end, CHUNK_STEPS):
        stop = start + CHUNK_STEPS
        a_steps, a = read_range(conn, run_id=run_id, signals=SIGNALS, step_from=start, step_to=stop)
        b_steps, b = read_range(
            conn, run_id=other_id, signals=SIGNALS, step_from=start, step_to=stop
        )
        shared, ia, ib = np.intersect1d(a_steps, b_steps, assume_unique=True, return_indices=True)
        compared += shared.size
        only_mine += a_steps.size - shared.size
        only_theirs += b_steps.size - shared.size
        for name in SIGNALS:
            x, y = a[name][ia], b[name][ib]
            same = (x == y) | (np.isnan(x) & np.isnan(y))
            if not same.all():
                row_differs = ~same.all(axis=1)
                step = int(shared[np.argmax(row_differs)])
                first_different = step if first_different is None else min(first_different, step)
                gap = np.abs(x - y)[~same]
                worst[name] = max(worst[name], float(np.nanmax(gap, initial=0.0)))
    identical = first_different is None and only_mine == 0 and only_theirs == 0
    return {
        "run_id": run_id,
        "other_id": other_id,
        "steps_compared": compared,
        "steps_only_in_run": only_mine,
        "steps_only_in_other": only_theirs,
        "identical": identical,
        "first_different_step": first_different,
        "max_abs_difference": worst,
    }
