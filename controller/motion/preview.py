"""The reference of a protocol over its whole length, as a run takes it, without a rig.

It advances a ProtocolClock and a DesiredMotion control step by control step, exactly as
loop.closed_loop does (the same switches at the same steps, the same blends), at a rate of its
own: durations that are whole multiples of its period fall at the steps a run at any rate takes
them. Until-continue holds are taken to last their expected_s. The admittance offsets are not
in it (they answer forces a preview has none of): it is x_d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.motion.desired import DesiredMotion
from controller.motion.protocol import (
    ProtocolClock,
    RunProtocol,
    as_expected,
    longest_s,
    step_seed,
    step_steps,
    vents,
    waits,
)
from controller.motion.rest import Rest
from controller.motion.trajectory import N_BELLOWS, FloatArray

#: The preview's default rate (Hz): a 4.5 h protocol is 32 400 points.
PREVIEW_RATE_HZ = 2.0


@dataclass(frozen=True)
class PreviewSpan:
    """One step as the preview places it: index, name, kind, [start_s, end_s), admittance on,
    whether it waits for the operator, its note."""

    index: int
    name: str
    kind: str
    start_s: float
    end_s: float
    admittance: bool
    waits: bool
    vent: bool
    note: str


@dataclass(frozen=True)
class Preview:
    """t_s (n,), ref_m (n, 5), step (n,) index of each point's step, admittance (n,) bool."""

    t_s: FloatArray
    ref_m: FloatArray
    step: np.ndarray
    admittance: np.ndarray
    spans: tuple[PreviewSpan, ...]


def preview(
    protocol: RunProtocol,
    *,
    seed: int = 1,
    rate_hz: float = PREVIEW_RATE_HZ,
    admittance_at_start: bool = True,
) -> Preview:
    """x_d of every bellow at every control step of `protocol` at rate_hz (module docstring)."""
    clock = ProtocolClock(as_expected(protocol), rate_hz)
    n = sum(step_steps(longest_s(s), rate_hz) for s in clock.protocol.steps)
    dt = 1.0 / rate_hz
    desired = DesiredMotion(Rest())
    t = np.arange(n) * dt
    ref = np.empty((n, N_BELLOWS))
    index = np.empty(n, dtype=np.int64)
    admittance = np.empty(n, dtype=bool)
    on = admittance_at_start
    for k in range(n):
        due = clock.due(k)
        if due is not None:
            clock.enter(due, k)
            step = protocol.steps[due]
            desired.switch(step.wave(step_seed(seed, due)), k * dt)
            on = on if step.admittance is None else step.admittance
        ref[k] = desired.at(k * dt).disp_m
        index[k] = clock.index
        admittance[k] = on
    return Preview(
        np.asarray(t, dtype=float), ref, index, admittance, _spans(protocol, index, admittance, dt)
    )


def _spans(
    protocol: RunProtocol, index: np.ndarray, admittance: np.ndarray, dt: float
) -> tuple[PreviewSpan, ...]:
    spans = []
    for i, step in enumerate(protocol.steps):
        where = np.flatnonzero(index == i)
        start, end = (where[0] * dt, (where[-1] + 1) * dt) if where.size else (np.nan, np.nan)
        spans.append(
            PreviewSpan(
                index=i,
                name=step.name,
                kind=step.kind,
                start_s=float(start),
                end_s=float(end),
                admittance=bool(admittance[where[0]]) if where.size else False,
                waits=waits(step),
                vent=vents(step),
                note=step.note,
            )
        )
    return tuple(spans)
