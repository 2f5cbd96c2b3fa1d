"""The paper's figures as the paper states them (model.md §7 and the paper's discussion)."""

from __future__ import annotations

from controller.evaluation.paper import PAPER_RESULTS


def test_cycle_frequency_rise_is_reported_for_objects_1_and_2_only() -> None:
    assert PAPER_RESULTS["gelatin-irregular"].cycle_freq_change_pct == (110.0, 121.0)
    assert PAPER_RESULTS["gelatin-round"].cycle_freq_change_pct == (110.0, 121.0)
    assert PAPER_RESULTS["balloon"].cycle_freq_change_pct is None
    assert PAPER_RESULTS["balloon"].cycle_freq_text() == "not reported"


def test_table_3_mean_forces_and_their_changes_agree() -> None:
    for result in PAPER_RESULTS.values():
        change = 100 * (result.mean_force_on_n / result.mean_force_off_n - 1)
        assert abs(change - result.mean_force_change_pct) < 0.05
