"""A protocol: the ordered steps of a digestion experiment, each a motion with its admittance.

    wave       the raised cosine (controller.motion.trajectory), its stroke and frequency
               optionally ramped linearly across the step (controller.motion.ramped)
    irregular  seeded single contractions at a mean rate (controller.motion.irregular)
    hold       the ring relaxed under control (reference at rest) or vented, for duration_s or
               until an operator continues (then at most timeout_s, after which the run ends)

Every step may set the admittance on or off and its gains (None keeps them as they are); the
loop fades and ramps them as it does live changes. The reference never steps between steps:
the loop switches waves with DesiredMotion, which keeps position continuous and blends the
other bellows' jump out over a stated time (controller.motion.desired).

`ProtocolClock` decides, control step by control step, when a step ends: the loop
(loop.closed_loop) and the preview (controller.motion.preview) both advance with it, so the
preview shows the steps at the control steps a run takes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Final, Literal

import numpy as np

from controller.laws.admittance import AdmittanceGains
from controller.motion.irregular import CONTRACTION_S, IrregularWave
from controller.motion.ramped import RampedWave
from controller.motion.rest import Rest
from controller.motion.trajectory import (
    MOTILITY_FREQUENCY_HZ,
    N_BELLOWS,
    SYMMETRIC_STROKE_M,
    Trajectory,
    Wave,
)

#: Longest an until-continue hold waits for the operator unless it says otherwise (s).
DEFAULT_HOLD_TIMEOUT_S: Final = 3600.0
#: What a preview assumes an operator takes to continue a hold, unless it says (s).
DEFAULT_EXPECTED_S: Final = 300.0
STEP_KINDS: Final = ("wave", "irregular", "hold")


def _ones() -> tuple[float, ...]:
    return (1.0,) * N_BELLOWS


def _zeros() -> tuple[float, ...]:
    return (0.0,) * N_BELLOWS


def _check_duration(value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ValueError(f"duration_s must be a number of seconds > 0, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class StepCommon:
    """What every step has: a name shown to the operator, a note, and the admittance it runs
    with (None: as the step before left it)."""

    name: str
    note: str = ""
    admittance: bool | None = None
    gains: AdmittanceGains | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError("name must be given: every step needs one (shown to the operator)")


@dataclass(frozen=True, kw_only=True)
class WaveStep(StepCommon):
    """The raised cosine for duration_s; end_amplitude_m / end_frequency_hz ramp it linearly
    across the step (None: constant)."""

    duration_s: float
    amplitude_m: float = SYMMETRIC_STROKE_M
    frequency_hz: float = MOTILITY_FREQUENCY_HZ
    end_amplitude_m: float | None = None
    end_frequency_hz: float | None = None
    amplitude_scale: tuple[float, ...] = field(default_factory=_ones)
    phase_rad: tuple[float, ...] = field(default_factory=_zeros)
    asymmetric_bellow: int | None = None
    kind: Literal["wave"] = "wave"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_duration(self.duration_s)
        if self.ramped and self.asymmetric_bellow is not None:
            raise ValueError("asymmetric_bellow must be None on a ramped wave")
        self.wave(0)  # the wave's own checks (stroke within the travel, frequency, phases)

    @property
    def ramped(self) -> bool:
        return self.end_amplitude_m is not None or self.end_frequency_hz is not None

    def wave(self, seed: int) -> Wave:
        """The step's wave (the seed is not used: a wave is deterministic)."""
        if not self.ramped:
            return Trajectory(
                amplitude_m=self.amplitude_m,
                frequency_hz=self.frequency_hz,
                amplitude_scale=self.amplitude_scale,
                phase_rad=self.phase_rad,
                asymmetric_bellow=self.asymmetric_bellow,
                name=self.name,
            )
        return RampedWave(
            amplitude_m=self.amplitude_m,
            end_amplitude_m=self.end_amplitude_m or self.amplitude_m,
            frequency_hz=self.frequency_hz,
            end_frequency_hz=self.end_frequency_hz or self.frequency_hz,
            ramp_s=self.duration_s,
            amplitude_scale=self.amplitude_scale,
            phase_rad=self.phase_rad,
            name=self.name,
        )


@dataclass(frozen=True, kw_only=True)
class IrregularStep(StepCommon):
    """Contractions at random times for duration_s: rate_per_min on average, amplitudes
    uniform in [amplitude_min_m, amplitude_max_m] (m)."""

    duration_s: float
    rate_per_min: float = 1.5
    amplitude_min_m: float = 0.3 * SYMMETRIC_STROKE_M
    amplitude_max_m: float = 0.7 * SYMMETRIC_STROKE_M
    contraction_s: float = CONTRACTION_S
    phase_rad: tuple[float, ...] = field(default_factory=_zeros)
    kind: Literal["irregular"] = "irregular"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_duration(self.duration_s)
        self.wave(0)

    def wave(self, seed: int) -> Wave:
        return IrregularWave(
            rate_per_min=self.rate_per_min,
            amplitude_min_m=self.amplitude_min_m,
            amplitude_max_m=self.amplitude_max_m,
            span_s=self.duration_s,
            seed=seed,
            contraction_s=self.contraction_s,
            phase_rad=self.phase_rad,
            name=self.name,
        )


@dataclass(frozen=True, kw_only=True)
class HoldStep(StepCommon):
    """The ring at rest, under control (vent False) or vented, for duration_s, or until an
    operator continues (until_continue; then for at most timeout_s, after which the run ends).
    expected_s: how long the operator is expected to take (the preview's assumption; by
    default 300 s, or timeout_s when that is shorter)."""

    duration_s: float | None = None
    until_continue: bool = False
    timeout_s: float = DEFAULT_HOLD_TIMEOUT_S
    expected_s: float = DEFAULT_EXPECTED_S
    vent: bool = False
    kind: Literal["hold"] = "hold"

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_duration(self.duration_s)
        if self.duration_s is None and not self.until_continue:
            raise ValueError(
                "duration_s must be given, or until_continue true for an operator to continue "
                "the hold: a hold needs a way out"
            )
        if self.duration_s is not None and self.until_continue:
            raise ValueError("until_continue must be false when duration_s is given (one way out)")
        for name in ("timeout_s", "expected_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if self.expected_s == DEFAULT_EXPECTED_S and self.timeout_s < DEFAULT_EXPECTED_S:
            object.__setattr__(self, "expected_s", self.timeout_s)  # the default, not asked for
        if self.expected_s > self.timeout_s:
            raise ValueError(
                f"expected_s ({self.expected_s:g} s) must not exceed timeout_s "
                f"({self.timeout_s:g} s)"
            )

    def wave(self, seed: int) -> Wave:
        return Rest(name=self.name)

    @property
    def longest_s(self) -> float:
        """The most the hold may last (s)."""
        return self.duration_s if self.duration_s is not None else self.timeout_s


Step = WaveStep | IrregularStep | HoldStep


def longest_s(step: Step) -> float:
    """The most a step may last (s): its duration, or a hold's timeout."""
    return step.longest_s if isinstance(step, HoldStep) else step.duration_s


def waits(step: Step) -> bool:
    """Whether the step is a hold that waits for an operator to continue it."""
    return isinstance(step, HoldStep) and step.until_continue


def vents(step: Step) -> bool:
    """Whether the step is a hold with the rig vented."""
    return isinstance(step, HoldStep) and step.vent


def expected_s(step: Step) -> float:
    """How long a step is expected to last (s): an until-continue hold its expected_s."""
    if isinstance(step, HoldStep) and step.until_continue:
        return step.expected_s
    return longest_s(step)


def step_steps(seconds: float, rate_hz: float) -> int:
    """A duration as the control steps it takes, round(seconds · rate) (at least one)."""
    return max(1, round(seconds * rate_hz))


def step_seed(seed: int, index: int) -> int:
    """Step `index`'s own seed from the run's: one PCG64 stream per step, the same on every
    machine (numpy's SeedSequence)."""
    return int(np.random.SeedSequence((seed, index)).generate_state(1)[0])


@dataclass(frozen=True)
class RunProtocol:
    """A named, ordered list of steps; compressed: the durations are shortened from the
    physiology (a demonstration), which the protocol says wherever it is shown."""

    name: str
    steps: tuple[Step, ...]
    notes: str = ""
    compressed: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError("name must be given: a protocol needs one")
        if len(self.steps) == 0:
            raise ValueError("steps must hold at least one step")

    def check_for_rate(self, rate_hz: float) -> None:
        """Refuse a protocol a run at rate_hz cannot play, naming the step and field: gains
        whose ω_a is beyond the Nyquist rate, a step shorter than one control period."""
        for i, step in enumerate(self.steps):
            where = f"steps.{i}"
            named = f" (step {i}, {step.name!r})"
            if step.gains is not None:
                try:
                    step.gains.validate_for_rate(rate_hz)
                except ValueError as exc:
                    raise ValueError(f"{where}.gains: {exc}{named}") from None
            if longest_s(step) * rate_hz < 1:
                raise ValueError(
                    f"{where}.duration_s: {longest_s(step):g} s is shorter than one control "
                    f"period at {rate_hz:g} Hz{named}"
                )

    def longest_steps(self, rate_hz: float) -> int:
        """The most control steps a run of the protocol takes (holds at their timeout)."""
        return sum(step_steps(longest_s(step), rate_hz) for step in self.steps)

    @property
    def expected_s(self) -> float:
        """How long a run is expected to take (s), holds at their expected_s."""
        return sum(expected_s(step) for step in self.steps)

    @property
    def waits_for_operator(self) -> bool:
        return any(isinstance(s, HoldStep) and s.until_continue for s in self.steps)


def as_expected(protocol: RunProtocol) -> RunProtocol:
    """The protocol with every until-continue hold a timed hold of its expected_s: what a
    preview shows and a simulation with no operator plays."""
    steps = tuple(
        HoldStep(
            name=s.name,
            note=s.note,
            admittance=s.admittance,
            gains=s.gains,
            duration_s=s.expected_s,
            vent=s.vent,
        )
        if isinstance(s, HoldStep) and s.until_continue
        else s
        for s in protocol.steps
    )
    return RunProtocol(protocol.name, steps, protocol.notes, protocol.compressed)


def step_starts(protocol: RunProtocol, rate_hz: float) -> list[int]:
    """The control step each step of a protocol with no until-continue hold starts at, and
    its end as the last entry (ValueError for one that waits for an operator)."""
    if protocol.waits_for_operator:
        raise ValueError("steps: a hold waits for an operator; its steps start when they do")
    starts = [0]
    for step in protocol.steps:
        starts.append(starts[-1] + step_steps(longest_s(step), rate_hz))
    return starts


class ProtocolClock:
    """Which step a run is in, control step by control step.

    `due(k)` before control step k says which step to enter then (None: stay); a timed step of
    duration d ends round(d · rate) control steps after it began; an until-continue hold ends
    at the first step after `request_continue`, or, past its timeout, ends the run
    (`timed_out`). `over(k)`: the protocol has nothing left to run at step k.
    """

    def __init__(self, protocol: RunProtocol, rate_hz: float) -> None:
        self.protocol = protocol
        self.rate_hz = rate_hz
        self.index = -1
        self.began_at = 0
        self.timed_out = False
        self._continued = False
        self._lengths = [
            None
            if isinstance(s, HoldStep) and s.until_continue
            else step_steps(longest_s(s), rate_hz)
            for s in protocol.steps
        ]
        self._timeouts = [
            step_steps(s.timeout_s, rate_hz) if isinstance(s, HoldStep) else None
            for s in protocol.steps
        ]

    @property
    def step(self) -> Step:
        return self.protocol.steps[max(self.index, 0)]

    @property
    def waiting(self) -> bool:
        """The run waits for an operator to continue the current hold."""
        return self.index >= 0 and self._lengths[self.index] is None and not self._continued

    def _ended(self, k: int) -> bool:
        length = self._lengths[self.index]
        if length is not None:
            return k - self.began_at >= length
        return self._continued

    def due(self, k: int) -> int | None:
        """The step to enter before control step k, or None to stay in the current one."""
        if self.index < 0:
            return 0
        if self._ended(k) and self.index + 1 < len(self.protocol.steps):
            return self.index + 1
        return None

    def extend(self, steps: int) -> None:
        """Lengthen the current step by `steps` control steps (a suspension's)."""
        self.began_at += steps

    def enter(self, index: int, k: int) -> None:
        self.index, self.began_at, self._continued = index, k, False

    def over(self, k: int) -> bool:
        """Nothing is left to run at control step k: the last step ended, or a hold waited
        past its timeout (then `timed_out`)."""
        if self.index < 0:
            return False
        timeout = self._timeouts[self.index]
        if self.waiting and timeout is not None and k - self.began_at >= timeout:
            self.timed_out = True
            return True
        return self.index + 1 == len(self.protocol.steps) and self._ended(k)

    def request_continue(self) -> bool:
        """An operator continues the current hold (True), or there is none waiting (False)."""
        if not self.waiting:
            return False
        self._continued = True
        return True

    def left_s(self, k: int) -> float | None:
        """Seconds left in the current step at control step k (None: it waits for the
        operator)."""
        if self.index < 0:
            return None
        length = self._lengths[self.index]
        if length is None:
            return None
        return max(0, length - (k - self.began_at)) / self.rate_hz
