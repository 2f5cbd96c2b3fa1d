"""The time to go of each horizon, per bellow, and no collapse at a period's end."""

from __future__ import annotations

import numpy as np
import pytest

from controller.laws.horizon import Horizon
from controller.motion.trajectory import custom, peristaltic_phases


@pytest.mark.parametrize(
    ("kind", "step", "expected"),
    [
        ("cycle", 0, 10.0),
        ("cycle", 225, 7.5),  # 12.5 s at 18 Hz
        ("run", 360, 40.0),
        ("run", 70 * 18, 0.0),
        ("receding", 594, 1.0),
    ],
)
def test_time_to_go(kind: str, step: int, expected: float) -> None:
    h = Horizon(kind, 1 / 18, receding_s=1.0, run_duration_s=60.0, period_s=10.0)
    np.testing.assert_allclose(h.time_to_go(step, 5), expected, atol=1e-12)


def test_each_bellow_ends_its_cycle_at_its_own_phase() -> None:
    traj = custom(frequency_hz=0.1, phase_rad=peristaltic_phases())
    h = Horizon("cycle", 1 / 18, period_s=traj.period_s, start_s=traj.start_s)
    tau = h.time_to_go(0, 5)
    # Bellow i starts i/5 of a period late: at t = 0 it is that far from its period's end.
    np.testing.assert_allclose(tau, [10.0, 2.0, 4.0, 6.0, 8.0], atol=1e-9)


@pytest.mark.parametrize("frequency_hz", [0.07, 0.15, 0.3])
@pytest.mark.parametrize("rate_hz", [18.0, 100.0])
def test_no_sample_lands_a_hair_before_the_end(frequency_hz: float, rate_hz: float) -> None:
    """A floating-point modulo of t gives τ ≈ 1e-15 s at 0.15 and 0.3 Hz; the step count never."""
    traj = custom(frequency_hz=frequency_hz, phase_rad=peristaltic_phases())
    h = Horizon("cycle", 1 / rate_hz, period_s=traj.period_s, start_s=traj.start_s)
    taus = np.array([h.time_to_go(k, 5) for k in range(int(5 * traj.period_s * rate_hz))])
    assert taus.min() > 1e-6
    assert taus.max() <= traj.period_s + 1e-9
    # A new period starts with the full horizon (within one step of the true boundary).
    assert np.isclose(taus, traj.period_s, atol=1 / rate_hz).any(axis=0).all()
