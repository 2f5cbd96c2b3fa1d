"""A protocol in the closed loop: the steps at their control steps, the reference the preview
shows (bit for bit: both advance one ProtocolClock and one DesiredMotion), a vented hold that
commands nothing, an operator's continue, and a reference that never steps."""

from __future__ import annotations

import numpy as np

from controller.motion.preview import preview
from controller.motion.protocol import HoldStep, IrregularStep, RunProtocol, WaveStep
from hardware.simulated.rig import SimulatedRig
from loop.closed_loop import ClosedLoop, LoopSettings

RATE_HZ = 20.0
TIMED = RunProtocol(
    "timed",
    (
        HoldStep(name="quiet", duration_s=2.0),
        IrregularStep(name="irregular", duration_s=60.0, rate_per_min=2.5, contraction_s=10.0),
        WaveStep(name="waves", duration_s=20.0, frequency_hz=0.2, admittance=False),
        HoldStep(name="vented", duration_s=5.0, vent=True),
        WaveStep(
            name="fed", duration_s=20.0, amplitude_m=17.7e-3, end_amplitude_m=12.2e-3,
            frequency_hz=0.2, admittance=True,
        ),
    ),
)  # fmt: skip


def run(protocol: RunProtocol, continue_at: int | None = None) -> tuple[ClosedLoop, list]:  # type: ignore[type-arg]
    settings = LoopSettings(
        rate_hz=RATE_HZ,
        duration_s=protocol.longest_steps(RATE_HZ) / RATE_HZ,
        protocol=protocol,
        protocol_seed=5,
        admittance_enabled=False,
    )
    loop = ClosedLoop(SimulatedRig("gelatin-round", seed=2), settings)
    samples, transitions = [], []
    while not loop.done:
        if continue_at is not None and loop.steps_done == continue_at:
            assert loop.protocol is not None and loop.protocol.clock.request_continue()
        samples.append(loop.step())
        transitions += loop.take_transitions()
    return loop, [samples, transitions]


def test_the_loop_plays_what_the_preview_shows_bit_for_bit() -> None:
    loop, (samples, transitions) = run(TIMED)
    assert [t.step for t in transitions] == [0, 40, 1240, 1640, 1740]
    assert loop.steps_done == 2140
    ref = np.array([s.ref_m for s in samples])
    view = preview(TIMED, seed=5, rate_hz=RATE_HZ, admittance_at_start=False)
    assert np.array_equal(ref, view.ref_m)
    assert view.admittance[-1] and not view.admittance[1240]


def test_a_vented_hold_commands_nothing_and_the_reference_never_steps() -> None:
    _, (samples, transitions) = run(TIMED)
    vented = slice(transitions[3].step, transitions[4].step)
    command = np.array([s.pressure_cmd_pa for s in samples])
    assert np.all(command[vented] == 0.0)
    assert np.abs(command[: transitions[3].step]).max() > 1e3  # the loop commanded before
    pressure = np.array([s.pressure_pa for s in samples])
    # the chambers are open to atmosphere: what the sensor reads is its noise (σ = 200 Pa,
    # 100 Pa steps), under 5σ in 500 readings; before the vent the loop held kilopascals
    assert np.abs(pressure[vented]).max() < 1000.0
    assert np.abs(pressure[: transitions[3].step]).max() > 5000.0
    ref = np.array([s.ref_m for s in samples])
    own = np.pi * 0.2 * 20.8e-3 / RATE_HZ  # the fastest wave's largest step per period
    assert np.abs(np.diff(ref, axis=0)).max() <= 1.5 * own


def test_a_continue_ends_the_hold_at_the_next_control_step() -> None:
    protocol = RunProtocol(
        "meal",
        (
            WaveStep(name="waves", duration_s=5.0, frequency_hz=0.2),
            HoldStep(name="load", until_continue=True, timeout_s=60.0, expected_s=10.0),
            WaveStep(name="fed", duration_s=5.0, frequency_hz=0.2),
        ),
    )
    loop, (_, transitions) = run(protocol, continue_at=250)
    assert [t.step for t in transitions] == [0, 100, 250]
    assert loop.steps_done == 350 and not loop.protocol.clock.timed_out  # type: ignore[union-attr]
    left, (_samples, transitions) = run(protocol)  # nobody continues
    assert left.protocol is not None and left.protocol.clock.timed_out
    assert left.steps_done == 100 + 60 * 20
