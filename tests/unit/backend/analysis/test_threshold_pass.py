"""The threshold kernels equal controller/evaluation/metrics.py's definitions on any record, whole
or cut into chunks: time above threshold to rounding, upward crossings exactly."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.analysis.threshold_pass import crossings, time_above
from controller.evaluation.metrics import _time_above, count_upward_crossings


def record(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Force (N, 5) with plateaus, exact threshold hits and noise; t (N,) non-uniform."""
    rng = np.random.default_rng(seed)
    force = np.round(np.abs(np.cumsum(rng.normal(0, 0.02, (n, 5)), axis=0)), 2)
    force[rng.random((n, 5)) < 0.1] = 0.05  # samples exactly on the threshold
    t = np.cumsum(rng.uniform(0.005, 0.015, n))
    return t, force


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(2, 3000),
    cuts=st.lists(st.integers(1, 2999), max_size=6),
    threshold=st.sampled_from([0.05, 0.0, 0.013, 0.2]),
)
def test_chunked_kernels_equal_the_controllers_functions(
    seed: int, n: int, cuts: list[int], threshold: float
) -> None:
    t, force = record(seed, n)
    hysteresis = 0.02 * threshold
    expected_above = _time_above(force, np.diff(t), threshold)
    expected_count = count_upward_crossings(force, threshold, hysteresis)
    edges = [0, *sorted({c for c in cuts if c < n}), n]
    above = np.zeros(5)
    count = np.zeros(5)
    state = np.zeros(5, dtype=np.int8)
    for lo, hi in pairwise(edges):
        count += crossings(force[lo:hi].T.copy(), threshold, hysteresis, state)
        lo_join = max(lo - 1, 0)  # each chunk carries the segment from the one before
        above += time_above(force[lo_join:hi].T.copy(), np.diff(t[lo_join:hi]), threshold)
    np.testing.assert_array_equal(count, expected_count)
    np.testing.assert_allclose(above, expected_above, rtol=1e-12, atol=1e-12)
