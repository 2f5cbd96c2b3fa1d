"""The controller on the digital twin: offset-free tracking, a compensated delay, no collapse at a
period's end, a reference that never steps, and a pre-run check that simulation agrees with."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from controller.evaluation.lifted_loop import LinearisedLoop
from controller.evaluation.loop_check import check_loop, spectral_radii
from controller.laws.design import ControllerConfig
from controller.laws.reference import ReferencePoint
from controller.laws.tracking import make_controller
from controller.model.params import BellowParams, SdreWeights
from controller.motion.trajectory import Trajectory, custom, peristaltic_phases, preset
from hardware.simulated.rig import SimulatedRig, SimulationOptions
from loop.closed_loop import ClosedLoop, LoopSettings, Recording, run_closed_loop

TRAVEL = BellowParams(travel_max_m=31.2e-3)


def _run(
    trajectory: Trajectory,
    rate_hz: float = 18.0,
    *,
    ideal: bool = False,
    delay_steps: int = 0,
    law: str = "offset-free",
    weights: SdreWeights | None = None,
) -> Recording:
    options = SimulationOptions(delay_steps=delay_steps)
    rig = SimulatedRig("none", seed=1, options=options.ideal() if ideal else options)
    duration = max(40.0, 3 * trajectory.period_s)
    settings = LoopSettings(
        rate_hz=rate_hz,
        duration_s=duration,
        trajectory=trajectory,
        admittance_enabled=False,
        law=law,
        weights=weights,  # type: ignore[arg-type]
    )
    return run_closed_loop(rig, settings)


def _tracking_mm(rec: Recording, period_s: float) -> tuple[float, float]:
    keep = rec.t_s >= period_s  # the metrics discard the first reference period
    error = rec["disp_m"][keep] - rec["ref_m"][keep]
    return float(np.sqrt(np.mean(error**2)) * 1e3), float(np.abs(error).max() * 1e3)


TRAJECTORIES = {
    "paper": custom(),
    "fasting": preset("fasting"),
    "postprandial": preset("postprandial"),
    **{
        f"peristaltic {f} Hz": custom(frequency_hz=f, phase_rad=peristaltic_phases())
        for f in (0.07, 0.15, 0.3)
    },
}


@pytest.mark.parametrize("name", list(TRAJECTORIES))
def test_offset_free_tracking_targets(name: str) -> None:
    """Issue targets: ideal RMS ≤ 0.10 mm, max ≤ 0.30 mm; twin ≤ 0.25 mm; 100 Hz twin ≤ 0.15 mm."""
    trajectory = TRAJECTORIES[name]
    rms, peak = _tracking_mm(_run(trajectory, ideal=True), trajectory.period_s)
    assert rms <= 0.10 and peak <= 0.30, (rms, peak)
    rms, _ = _tracking_mm(_run(trajectory), trajectory.period_s)
    assert rms <= 0.25, rms
    rms, _ = _tracking_mm(_run(trajectory, 100.0), trajectory.period_s)
    assert rms <= 0.15, rms


@pytest.mark.parametrize(("delay_steps", "target_mm"), [(1, 0.40), (2, 0.80)])
def test_a_known_delay_is_compensated(delay_steps: int, target_mm: float) -> None:
    """Readings one or two periods (55.6 or 111 ms) old: stable and within the targets. The
    recorded displacement is itself that old, so about ẋ·D of the figure is the reading's age."""
    rms, peak = _tracking_mm(_run(custom(), delay_steps=delay_steps), 10.0)
    assert rms <= target_mm and peak < 3 * target_mm


@pytest.mark.parametrize("law", ["offset-free", "paper"])
def test_the_cycle_horizon_does_not_collapse_at_a_period_end(law: str) -> None:
    """Per bellow, the error in the last two steps of its own period is no larger than elsewhere."""
    trajectory = custom(frequency_hz=0.15, phase_rad=peristaltic_phases())
    base = SdreWeights() if law == "paper" else None
    weights = SdreWeights(R=(base or _offset_free_weights()).R, horizon="cycle")
    rec = _run(trajectory, law=law, weights=weights, ideal=True)
    error = np.abs(rec["disp_m"] - rec["ref_m"])
    dt = 1 / 18
    for i, start in enumerate(trajectory.start_s):
        into = (rec.t_s - start) % trajectory.period_s
        late = (into > trajectory.period_s - 2.5 * dt) & (rec.t_s > trajectory.period_s + start)
        rest = ~late & (rec.t_s > trajectory.period_s + start)
        assert error[late, i].max() <= error[rest, i].max() + 1e-6, i


def _offset_free_weights() -> SdreWeights:
    from controller.model.params import default_weights

    return default_weights("offset-free")


def test_admittance_toggles_ramps_and_mode_switches_never_step_the_reference() -> None:
    """On the round gelatin: the largest per-step move of x_r stays within 1.5 times the
    trajectory's own, through on/off toggles, a gain ramp and a mode switch."""
    from controller.laws.admittance import AdmittanceGains

    settings = LoopSettings(duration_s=60.0, trajectory=custom(phase_rad=peristaltic_phases()))
    loop = ClosedLoop(SimulatedRig("gelatin-round", seed=1), settings)
    events = {
        12 * 18: lambda: loop.set_admittance_enabled(False),
        17 * 18: lambda: loop.set_admittance_enabled(True),
        24 * 18: lambda: loop.set_gains(AdmittanceGains(stiffness_n_per_m=300.0)),
        33 * 18: lambda: loop.set_trajectory(preset("fasting")),
        44 * 18: lambda: loop.set_admittance_enabled(False),
    }
    x_r = []
    for k in range(settings.n_steps):
        if k in events:
            events[k]()
        x_r.append(loop.step().admit_ref_m)
    moves = np.abs(np.diff(np.array(x_r), axis=0)).max()
    own = max(settings.trajectory.max_speed_m_s, preset("fasting").max_speed_m_s) / 18.0
    assert moves <= 1.5 * own, (moves, own)


def _settle(config: ControllerConfig, options: SimulationOptions, x0_m: float, steps: int):
    """Bellow 0's |x − x₀| (m) and the offset-free law's d̂_F (N, NaN for the paper law) at
    every step, driving the twin to a reference at rest at x₀."""
    ctrl = make_controller(config, check_stability=False)
    rig = SimulatedRig("none", seed=1, options=options)
    ref = ReferencePoint.at_rest(np.full(5, x0_m))
    error, offset = [], []
    for k in range(steps):
        r = rig.read()
        rig.command(ctrl.step(k, r.disp_m, r.force_n, ref, ref, r.pressure_pa))
        rig.advance(config.dt_s)
        error.append(abs(rig.disp_m[0] - x0_m))
        offset.append(float(getattr(ctrl, "force_offset_n", [np.nan])[0]))
    return np.array(error), np.array(offset)


@pytest.mark.parametrize("x0_m", [12e-3, 31e-3])
def test_the_spectral_radius_is_the_decay_rate_of_the_twin(x0_m: float) -> None:
    """After the transient the slowest mode, the learning of the force offset, decays per step
    at the radius the lifted loop predicts at that displacement (measured on d̂_F)."""
    config = ControllerConfig(bellow=TRAVEL)
    predicted = float(spectral_radii(LinearisedLoop(config, np.array([x0_m])))[0, 0])
    _, offset = _settle(config, SimulationOptions().ideal(), x0_m, 500)
    deviation = np.abs(offset - offset[-1])
    measured = (deviation[160] / deviation[60]) ** (1 / 100)
    assert measured == pytest.approx(predicted, abs=2e-3)


@pytest.mark.parametrize(
    ("law", "assumed_steps", "true_steps"),
    [
        ("offset-free", 0, 0),
        ("offset-free", 0, 3),  # within the delay margin of 3.5 periods
        ("offset-free", 0, 4),  # beyond it
        ("offset-free", 2, 2),
        ("paper", 0, 0),
        ("paper", 0, 1),  # the paper law with one period of delay
    ],
)
def test_the_check_agrees_with_the_twin(law: str, assumed_steps: int, true_steps: int) -> None:
    """At the displacement where the check finds the largest radius, configurations it calls
    stable settle in the twin and unstable ones keep moving."""
    config = ControllerConfig(bellow=TRAVEL, law=law, delay_s=assumed_steps / 18)
    extra = (true_steps - assumed_steps) / 18
    grid = np.linspace(-2e-3, 31.2e-3, 9)
    radii = spectral_radii(LinearisedLoop(config, grid), extra_delay_s=extra)[0]
    worst = int(np.argmax(radii))
    options = replace(SimulationOptions().ideal(), delay_steps=true_steps)
    error, _ = _settle(config, options, float(grid[worst]), 900)
    late = error[-180:]
    if radii[worst] < 1.0:
        assert np.ptp(late) < 1e-6, "a stable loop settles"
        if law == "offset-free":
            assert late.max() < 1e-6, "and without an offset"
    else:
        assert np.ptp(late) > 1e-3, "an unstable loop keeps moving"


def test_the_report_has_margins() -> None:
    report = check_loop(ControllerConfig(bellow=TRAVEL))
    assert report.stable and report.robust_to_30_percent
    assert report.delay_margin_periods is not None and report.delay_margin_periods >= 1.0
    assert report.parameter_margin is not None and report.parameter_margin >= 0.3


@pytest.mark.parametrize("rate_hz", [18.0, 50.0, 100.0])
def test_the_delay_margin_in_seconds_brackets_the_twin(rate_hz: float) -> None:
    """The check's delay margin (searched to a second, model.md §5) against the twin with that
    much unmodelled delay in whole periods, the twin's finest: the last whole period inside it
    decays, the first outside keeps moving (a limit cycle the stroke's ends bound), each at the
    displacement where the check finds the largest radius for that delay."""
    config = ControllerConfig(bellow=TRAVEL, rate_hz=rate_hz, delay_s=0.0)
    report = check_loop(config)
    margin = report.delay_margin_periods
    assert report.delay_margin_s is not None and margin is not None
    assert 0.15 < report.delay_margin_s < 0.3  # about the same in seconds at every rate
    inside = math.ceil(margin) - 1
    grid = np.linspace(-2e-3, 31.2e-3, 9)
    steps = int(40 * rate_hz)
    third = steps // 3
    for delay_steps, stable in ((inside, True), (inside + 1, False)):
        radii = spectral_radii(LinearisedLoop(config, grid), extra_delay_s=delay_steps / rate_hz)
        assert (radii.max() < 1.0) == stable, (delay_steps, radii.max())
        x0_m = float(grid[int(np.argmax(radii))])
        options = replace(SimulationOptions().ideal(), delay_steps=delay_steps)
        error, _ = _settle(config, options, x0_m, steps)
        middle, late = np.abs(error[third : 2 * third]).max(), np.abs(error[2 * third :]).max()
        if stable:
            assert late < 0.5 * middle, (delay_steps, middle, late)
        else:
            assert late > 0.9 * middle and np.ptp(error[-steps // 5 :]) > 5e-4, (
                delay_steps, middle, late
            )  # fmt: skip
