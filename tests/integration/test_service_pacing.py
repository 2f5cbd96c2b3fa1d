"""The worker's deadline pacer on a scripted clock: absolute deadlines (no drift), commands
serviced while waiting, missed deadlines counted, re-anchoring after a long stall."""

from __future__ import annotations

import pytest

from hardware import pacing
from hardware.pacing import DeadlinePacer


class Clock:
    """perf_counter stand-in: time moves only when the test (or a poll) says so."""

    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> Clock:
    c = Clock()
    monkeypatch.setattr(pacing.time, "perf_counter", c)
    return c


def test_deadlines_are_absolute_and_polls_fill_the_wait(clock: Clock) -> None:
    pacer = DeadlinePacer(0.01, spin_s=0.0)
    waits: list[float] = []

    def poll(timeout_s: float) -> None:
        waits.append(timeout_s)
        clock.now_s += timeout_s  # a poll that times out

    for k in range(1, 101):
        clock.now_s += 0.003  # 3 ms of work per step
        pacer.wait(poll)
        assert clock.now_s == pytest.approx(100.0 + k * 0.01)  # t0 + k dt, no drift
    assert pacer.missed == 0 and pacer.steps == 100
    assert waits == pytest.approx([0.007] * 100)
    stats = pacer.stats()
    assert stats["jitter_p99_ms"] == pytest.approx(0.0, abs=1e-6)
    assert stats["achieved_rate_hz"] == pytest.approx(100.0)


def test_an_overrun_counts_one_missed_deadline_and_the_loop_catches_up(clock: Clock) -> None:
    pacer = DeadlinePacer(0.01, spin_s=0.0)
    poll = lambda timeout_s: setattr(clock, "now_s", clock.now_s + timeout_s)  # noqa: E731
    clock.now_s += 0.025  # step 0 overran two and a half periods
    pacer.wait(poll)
    assert pacer.missed == 1
    assert pacer.stats()["jitter_max_ms"] == pytest.approx(15.0)  # 25 ms work - 10 ms period
    for _ in range(3):
        pacer.wait(poll)  # deadlines 20 ms and 30 ms are past: no wait; 40 ms is waited for
    assert clock.now_s == pytest.approx(100.04) and pacer.missed == 2


def test_a_long_stall_re_anchors_instead_of_bursting(clock: Clock) -> None:
    pacer = DeadlinePacer(0.01, spin_s=0.0, max_behind=10)
    poll = lambda timeout_s: setattr(clock, "now_s", clock.now_s + timeout_s)  # noqa: E731
    clock.now_s += 0.5  # a 50-period stall
    pacer.wait(poll)
    stalled_at = clock.now_s
    pacer.wait(poll)
    assert clock.now_s == pytest.approx(stalled_at + 0.01)  # the next step one period later
    assert pacer.missed == 1
    # the stall is kept once, with how late the step was and the deadlines that went by
    stall = pacer.take_stall()
    assert stall is not None and pacer.take_stall() is None
    assert stall.late_s == pytest.approx(0.49) and stall.missed_steps == 49
    assert stall.deadline_s == pytest.approx(100.01)
    assert pacer.stats()["stalls"] == 1 and pacer.stats()["stalled_steps"] == 49


def test_an_overrun_within_the_bound_is_missed_not_a_stall(clock: Clock) -> None:
    pacer = DeadlinePacer(0.01, spin_s=0.0, max_behind=10)
    poll = lambda timeout_s: setattr(clock, "now_s", clock.now_s + timeout_s)  # noqa: E731
    clock.now_s += 0.1  # nine periods late: caught up, not re-anchored
    pacer.wait(poll)
    assert pacer.missed == 1 and pacer.take_stall() is None
    assert pacer.stats()["stalls"] == 0
