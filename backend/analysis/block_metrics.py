"""A stored run's metrics from its blocks: the threshold-free ones from the block summaries, the
threshold ones from one pass over the decoded force (backend/analysis/threshold_pass.py).

The result is `loop.experiment.score` of the whole recording: the same window (one reference
period discarded, at least one full period kept, else MetricsWindowError), the threshold rule
over that same window, and the hysteresis; sums agree to rounding
(they are added in another order), counts and maxima exactly (tests/integration/
test_stored_metrics.py compares the two on the same runs). Only the block in which the kept
window starts is decoded in full; of the later ones only t_s and force_n, a few at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sqlalchemy import Connection

from backend.analysis.threshold_pass import threshold_pass
from backend.storage import reads as sample_reads
from backend.storage.block_summary import SUMMARY_SIGNALS, BlockSummary, segment_sums, summarise
from backend.storage.layout import N_BELLOWS
from controller.evaluation.metrics import (
    DEFAULT_HYSTERESIS_FRACTION,
    METRIC_NAMES,
    RunMetrics,
    default_force_threshold,
    kept_window_start,
    window_cut_s,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
_INTEGRALS = ("force_int", "force_sq", "err_d_sq", "err_r_sq")
_MAXIMA = ("force_max", "err_d_max", "err_r_max")


class NotSummarisableError(ValueError):
    """A run whose samples are not all finite, whose t_s does not increase, or that keeps fewer
    than two samples: the full path (`score` of the recording) says exactly what is wrong."""


@dataclass(frozen=True)
class _Index:
    starts: IntArray
    counts: IntArray
    blocks: list[BlockSummary]
    t_first: FloatArray
    t_last: FloatArray


def _summary(conn: Connection, run_id: int, start_step: int) -> BlockSummary:
    """The summary of a block that has none stored (one not yet full)."""
    block = _block(conn, run_id, start_step, SUMMARY_SIGNALS)
    return summarise(block["t_s"][:, 0], *(block[name] for name in SUMMARY_SIGNALS[1:]))


def _index(conn: Connection, run_id: int) -> _Index:
    starts, counts, stored = sample_reads.summaries(conn, run_id=run_id)
    blocks = [
        b if b is not None else _summary(conn, run_id, int(start))
        for start, b in zip(starts, stored, strict=True)
    ]
    t_first = np.array([b.first[0] for b in blocks])
    t_last = np.array([b.last[0] for b in blocks])
    if not all(b.valid for b in blocks) or (t_first[1:] <= t_last[:-1]).any():
        raise NotSummarisableError("samples are not finite or t_s does not strictly increase")
    return _Index(starts, counts, blocks, t_first, t_last)


def _block(
    conn: Connection, run_id: int, start_step: int, signals: tuple[str, ...]
) -> dict[str, FloatArray]:
    blocks = sample_reads.iter_blocks(conn, run_id=run_id, signals=signals, step_from=start_step)
    return next(blocks)[1]


def _peak_mean_force(conn: Connection, run_id: int, index: _Index, from_s: float) -> float:
    """max over samples with t_s >= from_s of the bellow-averaged force (some are: from_s is
    the cut of a kept window)."""
    k = int(np.searchsorted(index.t_last, from_s, side="left"))
    head = _block(conn, run_id, int(index.starts[k]), ("t_s", "force_n"))
    force = np.ascontiguousarray(head["force_n"][head["t_s"][:, 0] >= from_s])
    later = [b.mean_force_max for b in index.blocks[k + 1 :]]
    return max([float(force.mean(axis=1).max()), *later])


def _joins(kept: list[BlockSummary]) -> dict[str, FloatArray]:
    """The integrals over the segments from each kept block's last sample to the next's first:
    pairs laid out as rows (last, first, last, first, ...) with Δt = 0 between pairs."""
    pairs = len(kept) - 1
    if pairs == 0:
        return {name: np.zeros(N_BELLOWS) for name in _INTEGRALS}
    rows = np.empty((2 * pairs, kept[0].first.size))
    rows[0::2] = [b.last for b in kept[:-1]]
    rows[1::2] = [b.first for b in kept[1:]]
    dt = np.zeros(2 * pairs - 1)
    dt[0::2] = rows[1::2, 0] - rows[0::2, 0]
    n = N_BELLOWS
    return segment_sums(dt, rows[:, 1 : 1 + n], rows[:, 1 + n : 1 + 2 * n], rows[:, 1 + 2 * n :])


def stored_metrics(
    conn: Connection, *, run_id: int, period_s: float, threshold_n: float | None
) -> RunMetrics | None:
    """`score(recording, period_s, threshold_n)` of a stored run (None below two steps;
    MetricsWindowError when it keeps less than one full period after the first)."""
    index = _index(conn, run_id)
    n_samples = int(index.counts.sum())
    if n_samples < 2:
        return None
    t_end = float(index.t_last[-1])
    start_s = kept_window_start(float(index.t_first[0]), t_end, n_samples, period_s)
    cut_s = window_cut_s(start_s)  # compute_metrics' own window
    if threshold_n is None:  # score(): half the peak mean force of that same window
        peak_mean_n = _peak_mean_force(conn, run_id, index, cut_s)
        threshold_n = default_force_threshold(np.array([[peak_mean_n]]))
    if not math.isfinite(threshold_n):
        raise ValueError(f"force_threshold_n must be finite, got {threshold_n!r}")
    hysteresis = DEFAULT_HYSTERESIS_FRACTION * abs(threshold_n)
    k0 = int(np.searchsorted(index.t_last, cut_s, side="left"))
    head = _block(conn, run_id, int(index.starts[k0]), SUMMARY_SIGNALS)
    keep = head["t_s"][:, 0] >= cut_s
    if int(keep.sum()) + int(index.counts[k0 + 1 :].sum()) < 2:
        raise NotSummarisableError("fewer than two samples after the discarded first period")
    first = summarise(head["t_s"][keep, 0], *(head[name][keep] for name in SUMMARY_SIGNALS[1:]))
    kept = [first, *index.blocks[k0 + 1 :]]
    total = _joins(kept)
    for name in total:
        total[name] = total[name] + np.sum([b.sums[name] for b in kept], axis=0)
    length = t_end - float(first.first[0])
    above, crossings = threshold_pass(
        conn,
        run_id=run_id,
        from_step=int(index.starts[k0]),
        cut_s=cut_s,
        threshold_n=threshold_n,
        hysteresis_n=hysteresis,
    )
    peak = {name: np.max([b.sums[name] for b in kept], axis=0) for name in _MAXIMA}
    per_bellow = {
        "mean_force_n": total["force_int"] / length,
        "rms_force_n": np.sqrt(total["force_sq"] / length),
        "peak_force_n": peak["force_max"],
        "time_above_s": above,
        "cycle_freq_hz": crossings / length,
        "tracking_rms_m": np.sqrt(total["err_d_sq"] / length),
        "tracking_max_m": peak["err_d_max"],
        "tracking_rms_xr_m": np.sqrt(total["err_r_sq"] / length),
        "tracking_max_xr_m": peak["err_r_max"],
    }
    return RunMetrics(
        per_bellow=per_bellow,
        mean={name: float(np.mean(per_bellow[name])) for name in METRIC_NAMES},
        force_threshold_n=float(threshold_n),
        window_s=(float(first.first[0]), t_end),
        hysteresis_n=float(hysteresis),
    )
