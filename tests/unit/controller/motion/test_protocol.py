"""Protocols: the clock's steps, a continue and a timeout, the presets against the physiology's
figures, and the preview against a run of the loop (the same reference, bit for bit)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from controller.laws.admittance import AdmittanceGains
from controller.motion.preview import preview
from controller.motion.protocol import (
    HoldStep,
    IrregularStep,
    ProtocolClock,
    RunProtocol,
    WaveStep,
)
from controller.motion.protocol_presets import (
    FED_OCCLUSION,
    PRESET_NAMES,
    fasting_to_fed,
    fed,
    mmc,
    mmc_demo,
    preset_protocol,
    stroke_for_occlusion,
)

RATE_HZ = 10.0


def walk(clock: ProtocolClock, n: int, continue_at: dict[int, bool] | None = None) -> list[int]:
    """The step index at each control step 0..n-1 (a continue asked before the steps given)."""
    at = []
    for k in range(n):
        if continue_at and k in continue_at:
            clock.request_continue()
        due = clock.due(k)
        if due is not None:
            clock.enter(due, k)
        if clock.over(k + 1):
            at.append(clock.index)
            break
        at.append(clock.index)
    return at


def test_timed_steps_end_after_their_control_steps() -> None:
    protocol = RunProtocol(
        "p",
        (WaveStep(name="a", duration_s=1.0), HoldStep(name="b", duration_s=0.5),
         WaveStep(name="c", duration_s=2.0)),
    )  # fmt: skip
    clock = ProtocolClock(protocol, RATE_HZ)
    at = walk(clock, 100)
    assert at == [0] * 10 + [1] * 5 + [2] * 20
    assert protocol.longest_steps(RATE_HZ) == 35 and not protocol.waits_for_operator


def test_a_hold_waits_for_a_continue_or_ends_the_run_at_its_timeout() -> None:
    protocol = RunProtocol(
        "p",
        (WaveStep(name="a", duration_s=1.0),
         HoldStep(name="meal", until_continue=True, timeout_s=3.0, expected_s=1.0),
         WaveStep(name="fed", duration_s=1.0)),
    )  # fmt: skip
    clock = ProtocolClock(protocol, RATE_HZ)
    assert not clock.request_continue()  # nothing waits yet
    at = walk(clock, 100, continue_at={17: True})
    assert at == [0] * 10 + [1] * 7 + [2] * 10
    timed = ProtocolClock(protocol, RATE_HZ)
    at = walk(timed, 100)
    assert at == [0] * 10 + [1] * 30 and timed.timed_out
    assert protocol.longest_steps(RATE_HZ) == 50 and protocol.expected_s == 3.0


def test_steps_refuse_what_cannot_run_naming_the_field() -> None:
    with pytest.raises(ValueError, match="amplitude_m must be in"):
        WaveStep(name="a", duration_s=5, amplitude_m=0.04)
    with pytest.raises(ValueError, match="duration_s must be given"):
        HoldStep(name="h")
    with pytest.raises(ValueError, match="until_continue must be false"):
        HoldStep(name="h", duration_s=5, until_continue=True)
    with pytest.raises(ValueError, match="steps must hold"):
        RunProtocol("empty", ())
    stiff = AdmittanceGains(mass_kg=0.01, stiffness_n_per_m=1e6)
    protocol = RunProtocol("p", (WaveStep(name="stiff", duration_s=5, gains=stiff),))
    with pytest.raises(ValueError, match=r"steps\.0\.gains: .*\(step 0, 'stiff'\)"):
        protocol.check_for_rate(18.0)
    short = RunProtocol("p", (HoldStep(name="blink", duration_s=0.01),))
    with pytest.raises(ValueError, match=r"steps\.0\.duration_s: 0.01 s is shorter"):
        short.check_for_rate(18.0)


def test_the_mmc_presets_hold_the_physiologys_figures() -> None:
    cycle = mmc()
    minutes = [s.duration_s / 60 for s in cycle.steps]
    assert 90 <= sum(minutes) <= 120
    assert minutes[0] / sum(minutes) == pytest.approx(0.55)  # phase I: 55 % of the cycle
    assert 5 <= minutes[2] <= 12  # phase III: 5-12 min
    kinds = [s.kind for s in cycle.steps]
    assert kinds == ["hold", "irregular", "wave"]
    two = cycle.steps[1]
    assert isinstance(two, IrregularStep) and two.rate_per_min < 3
    three = cycle.steps[2]
    assert isinstance(three, WaveStep) and three.frequency_hz * 60 == pytest.approx(3.0)
    assert three.amplitude_m == pytest.approx(20.8e-3) and three.admittance is False
    demo = mmc_demo()
    assert demo.compressed and "COMPRESSED" in demo.notes
    assert demo.expected_s <= 20 * 60 and demo.steps[2].duration_s >= 120
    with pytest.raises(ValueError, match="cycle_min"):
        mmc(60.0)


def test_the_fed_presets_decay_over_the_meal_and_hold_for_samples() -> None:
    meal = fed(90.0)
    (step,) = meal.steps
    assert isinstance(step, WaveStep) and step.admittance is True
    assert step.amplitude_m == pytest.approx(stroke_for_occlusion(FED_OCCLUSION[0]))
    assert step.end_amplitude_m == pytest.approx(stroke_for_occlusion(FED_OCCLUSION[1]))
    assert 12e-3 < step.end_amplitude_m < step.amplitude_m < 18e-3  # 47-68 % of 26 mm
    transition = fasting_to_fed(120.0, (15.0, 30.0, 60.0))
    names = [s.name for s in transition.steps]
    assert names[:2] == ["phase III", "load the meal"]
    assert [n for n in names if n.startswith("sample")] == [
        "sample at 15 min", "sample at 30 min", "sample at 60 min",
    ]  # fmt: skip
    waves = [s for s in transition.steps if isinstance(s, WaveStep)][1:]
    assert sum(w.duration_s for w in waves) == pytest.approx(120 * 60)
    # one decay across the meal: each segment starts where the one before ended
    for before, after in itertools.pairwise(waves):
        assert after.amplitude_m == pytest.approx(before.end_amplitude_m)
    assert all(isinstance(preset_protocol(name), RunProtocol) for name in PRESET_NAMES)


def test_the_preview_places_the_steps_where_the_clock_does() -> None:
    view = preview(mmc_demo(), rate_hz=2.0)
    assert [(s.name, s.start_s, s.end_s) for s in view.spans] == [
        ("phase I", 0.0, 480.0), ("phase II", 480.0, 960.0), ("phase III", 960.0, 1200.0),
    ]  # fmt: skip
    assert np.all(view.ref_m[view.t_s < 480.0] == 0.0)
    assert not view.admittance.any()  # the MMC runs with admittance off
