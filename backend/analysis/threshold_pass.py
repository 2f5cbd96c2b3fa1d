"""The metrics that depend on the force threshold, in one pass over a stored run's force.

Time above threshold and upward crossings (controller/evaluation/metrics.py: `_time_above`,
`count_upward_crossings`) need every force sample, so they are computed over the decoded force
a few blocks at a time, each chunk joined to the one before by its last sample (the segment
between them) and by each bellow's last low/high label (a crossing may span chunks). The
kernels work on (bellow, step) arrays, the layout the codec decodes to, and only visit the
segments that touch the threshold: the same per-segment terms as the controller's functions,
added in another order (tests/unit/backend/analysis/test_threshold_pass.py compares them).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection

from backend.storage import reads as sample_reads
from backend.storage.layout import N_BELLOWS

FloatArray = NDArray[np.float64]
_CHUNK_BLOCKS = 32


def time_above(force: FloatArray, dt: FloatArray, threshold: float) -> FloatArray:
    """∫ 1[F > F_thr] dt per row of force (n, N) (s) for segments dt (N − 1,): a segment above
    at both ends counts whole, one that crosses counts the part after (rising) or before
    (falling) the interpolated crossing."""
    above = force > threshold
    a, b = above[:, :-1], above[:, 1:]
    total = (a & b) @ dt
    rows, cols = np.nonzero(a ^ b)
    fa, fb = force[rows, cols], force[rows, cols + 1]
    s = (threshold - fa) / (fb - fa)
    part = dt[cols] * np.where(above[rows, cols], s, 1.0 - s)
    return np.asarray(total + np.bincount(rows, weights=part, minlength=force.shape[0]))


def crossings(
    force: FloatArray, threshold: float, hysteresis: float, state: NDArray[np.int8]
) -> FloatArray:
    """Upward crossings per row of force (n, N): a low sample (F <= F_thr − hysteresis) later
    followed by a high one (F > F_thr) with only neutral samples between. state holds each
    row's last low (−1) / high (+1) label before this chunk (0: none yet) and is updated."""
    high = force > threshold
    low = force <= threshold - hysteresis
    counts = np.zeros(force.shape[0])
    for j in range(force.shape[0]):
        seq = high[j][high[j] | low[j]]  # True high, False low, neutral samples dropped
        if state[j] != 0:
            seq = np.concatenate([[state[j] == 1], seq])
        counts[j] = np.count_nonzero(~seq[:-1] & seq[1:])
        if seq.size:
            state[j] = 1 if seq[-1] else -1
    return counts


def _force_chunks(
    conn: Connection, run_id: int, from_step: int
) -> Iterator[tuple[FloatArray, FloatArray]]:
    """(t_s (k,), force (5, k)) of the run from the block at from_step on, a few blocks a time."""
    ts: list[FloatArray] = []
    forces: list[FloatArray] = []
    for _start, values in sample_reads.iter_blocks(
        conn, run_id=run_id, signals=("t_s", "force_n"), step_from=from_step
    ):
        ts.append(values["t_s"][:, 0])
        forces.append(values["force_n"].T)
        if len(ts) == _CHUNK_BLOCKS:
            yield np.concatenate(ts), np.concatenate(forces, axis=1)
            ts, forces = [], []
    if ts:
        yield np.concatenate(ts), np.concatenate(forces, axis=1)


def threshold_pass(
    conn: Connection,
    *,
    run_id: int,
    from_step: int,
    cut_s: float,
    threshold_n: float,
    hysteresis_n: float,
) -> tuple[FloatArray, FloatArray]:
    """(time above threshold (s), upward crossings) per bellow over the samples with
    t_s >= cut_s, reading from the block that starts at from_step."""
    above = np.zeros(N_BELLOWS)
    count = np.zeros(N_BELLOWS)
    state = np.zeros(N_BELLOWS, dtype=np.int8)
    previous: tuple[FloatArray, FloatArray] | None = None
    for t, force in _force_chunks(conn, run_id, from_step):
        keep = t >= cut_s
        if not keep.all():
            t, force = t[keep], force[:, keep]
        count += crossings(force, threshold_n, hysteresis_n, state)
        if previous is not None:  # the segment that joins this chunk to the one before
            t = np.concatenate([previous[0], t])
            force = np.concatenate([previous[1], force], axis=1)
        above += time_above(force, np.diff(t), threshold_n)
        previous = t[-1:], force[:, -1:]
    return above, count
