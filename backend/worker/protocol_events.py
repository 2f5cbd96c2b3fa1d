"""What the worker says about a protocol run: the `step` and `continue` events and the
status's `protocol` section (which step, how long it has left, whether it waits for the
operator). The loop decides the steps (loop.protocol_steps); this module only words them."""

from __future__ import annotations

from typing import Any

from loop.closed_loop import ClosedLoop
from loop.protocol_steps import StepTransition


def step_event(loop: ClosedLoop, transition: StepTransition) -> tuple[str, dict[str, Any]]:
    """(message, data) of the `step` event of a transition; data's `step` is the control step
    it took effect at."""
    assert loop.protocol is not None
    count = len(loop.protocol.clock.protocol.steps)
    message = f"step {transition.index + 1}/{count}: {transition.name}"
    if transition.waits:
        message += " (waits for the operator to continue)"
    if transition.vent:
        message += " (the rig is vented)"
    data = {
        "index": transition.index,
        "count": count,
        "name": transition.name,
        "kind": transition.kind,
        "step": transition.step,
        "waits": transition.waits,
        "vent": transition.vent,
        "note": transition.note,
    }
    return message, data


def continue_event(loop: ClosedLoop, operator: str) -> tuple[str, dict[str, Any]] | None:
    """Continue the hold the run waits in: (message, data) of its `continue` event, or None
    when no hold waits (it ended meanwhile, or the run has none)."""
    if loop.protocol is None or not loop.protocol.clock.request_continue():
        return None
    clock = loop.protocol.clock
    who = operator or "an operator"
    data = {
        "index": clock.index,
        "name": clock.step.name,
        "step": loop.steps_done,  # the control step the next step is entered at (a replay's)
        "operator": operator,
        "waited_s": (loop.steps_done - clock.began_at) * loop.settings.dt_s,
    }
    return f"{who} continued the hold {clock.step.name!r}", data


def protocol_status(loop: ClosedLoop) -> dict[str, Any] | None:
    """The status's `protocol` section: the step (index, count, name, kind, note), its time
    left (None while it waits for the operator), whether it waits, and the protocol's name."""
    if loop.protocol is None:
        return None
    clock = loop.protocol.clock
    if clock.index < 0:
        return None
    step = clock.step
    return {
        "name": clock.protocol.name,
        "compressed": clock.protocol.compressed,
        "index": clock.index,
        "count": len(clock.protocol.steps),
        "step_name": step.name,
        "kind": step.kind,
        "note": step.note,
        "left_s": clock.left_s(loop.steps_done),
        "waiting": clock.waiting,
        "vented": loop.vented,
    }


def timed_out_reason(loop: ClosedLoop) -> str | None:
    """Why the run ends early: a hold waited past its timeout (None: it did not)."""
    if loop.protocol is None or not loop.protocol.clock.timed_out:
        return None
    clock = loop.protocol.clock
    step = clock.step
    timeout = getattr(step, "timeout_s", 0.0)
    return (
        f"no operator continued the hold {step.name!r} within its timeout_s of {timeout:g} s; "
        "the run ended with the ring at rest"
    )
