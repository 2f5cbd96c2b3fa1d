"""The Pareto front against a brute-force non-dominated filter, the aggregation per object and
across objects, and the recommended knee."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.studies.pareto import (
    ALL_OBJECTS,
    candidate_figures,
    front,
    non_dominated,
    recommend,
)


def brute_force(values: np.ndarray) -> np.ndarray:
    """Row i is kept unless some row j is <= in both and < in one (both minimised)."""
    n = len(values)
    keep = np.ones(n, dtype=bool)
    for i in range(n):
        for j in range(n):
            if np.all(values[j] <= values[i]) and np.any(values[j] < values[i]):
                keep[i] = False
                break
    return keep


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(-5, 5), st.integers(-5, 5)),  # small ints: many ties and duplicates
        min_size=1,
        max_size=40,
    )
)
def test_non_dominated_equals_the_brute_force_filter_with_ties(rows: list[tuple[int, int]]) -> None:
    values = np.array(rows, dtype=float)
    np.testing.assert_array_equal(non_dominated(values), brute_force(values))


def test_non_dominated_equals_the_brute_force_filter_on_random_floats() -> None:
    rng = np.random.default_rng(7)
    for n in (1, 2, 10, 200):
        values = rng.normal(size=(n, 2))
        np.testing.assert_array_equal(non_dominated(values), brute_force(values))


@dataclass
class Row:
    point_index: int
    candidate: int | None
    scenario: int
    status: str
    params: dict[str, Any] | None
    mean_force_change_pct: float | None
    peak_force_change_pct: float | None
    tracking_rms_m: float | None
    mean_force_n: float | None


def _row(
    index: int, candidate: int, scenario: int, change: float, rms: float, status: str = "done"
):
    done = status == "done"
    return Row(
        index,
        candidate,
        scenario,
        status,
        {"stiffness_n_per_m": 100.0 * (candidate + 1)},
        change if done else None,
        2 * change if done else None,
        rms if done else None,
        1.0 if done else None,
    )


def test_figures_per_object_are_means_over_its_scenarios_and_across_weighs_objects_equally():
    # scenarios 0, 1: object a (two seeds); scenario 2: object b
    objects = ["a", "a", "b"]
    rows = [
        _row(3, 0, 0, -10.0, 1e-3),
        _row(4, 0, 1, -20.0, 3e-3),
        _row(5, 0, 2, -40.0, 5e-3),
        _row(6, 1, 0, -5.0, 1e-3),
        _row(7, 1, 1, -5.0, 1e-3),
        _row(8, 1, 2, 0.0, 0.0, status="aborted"),
    ]
    figures = candidate_figures(rows, objects)
    a0 = figures["a"][0]
    assert a0.feasible and a0.mean_force_change_pct == pytest.approx(-15.0)
    assert a0.tracking_rms_m == pytest.approx(2e-3) and a0.points == [3, 4]
    across0 = figures[ALL_OBJECTS][0]
    assert across0.mean_force_change_pct == pytest.approx((-15.0 - 40.0) / 2)
    assert across0.tracking_rms_m == pytest.approx((2e-3 + 5e-3) / 2)
    b1 = figures["b"][1]
    assert not b1.feasible and "aborted" in b1.reason
    across1 = figures[ALL_OBJECTS][1]
    assert not across1.feasible and "b:" in across1.reason
    assert [f.candidate for f in front(figures[ALL_OBJECTS])] == [0]
    assert {f.candidate for f in front(figures["a"])} == {0, 1}  # 1 tracks better, 0 reduces more


def test_a_candidate_with_points_still_pending_is_not_on_the_front():
    rows = [_row(1, 0, 0, -10.0, 1e-3, status="pending"), _row(2, 1, 0, 5.0, 9e-3)]
    figures = candidate_figures(rows, ["a"])
    assert [f.candidate for f in front(figures["a"])] == [1]
    assert "pending" in figures["a"][0].reason


def test_recommend_is_the_knee_of_the_front():
    rows = [
        _row(1, 0, 0, -50.0, 10e-3),  # most reduction, worst tracking
        _row(2, 1, 0, -40.0, 2e-3),  # the knee
        _row(3, 2, 0, -5.0, 1e-3),  # best tracking, little reduction
    ]
    on_front = front(candidate_figures(rows, ["a"])["a"])
    assert [f.candidate for f in on_front] == [2, 1, 0]
    best = recommend(on_front)
    assert best is not None and best.candidate == 1
    assert recommend([]) is None
