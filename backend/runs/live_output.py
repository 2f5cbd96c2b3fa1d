"""What a batch of worker samples becomes besides rows: stream messages and 3D view updates.

Stream decimation is in run time: a sample is kept when its t_s is at least 1/stream_hz after
the last kept one, so a real-time run streams stream_hz samples per second and an as-fast-as-
possible run the same number per second of run time (in fewer, larger messages).
"""

from __future__ import annotations

import logging
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from backend.runconfig.build import contact_object
from backend.runconfig.model import RunConfig
from backend.worker.messages import unpack_field
from loop.closed_loop import SAMPLE_FIELDS

log = logging.getLogger(__name__)


class View(Protocol):
    """The 3D view as the service uses it (backend.view.ring_view.RingView)."""

    def reset_run(self, object_name: str, contact_m: list[float] | float | None) -> None: ...

    def push(self, t_s: float, ref_m: Any, admit_ref_m: Any, disp_m: Any, force_n: Any) -> None: ...

    def push_history(self, t_s: Any, disp_m: Any, force_n: Any) -> None: ...

    def end_run(self) -> None: ...


def decimate(t_s: NDArray[np.float64], next_t_s: float, dt_s: float) -> tuple[list[int], float]:
    """Indices of the samples to stream, and the time the next kept sample must reach."""
    keep = []
    for i, t in enumerate(t_s.tolist()):
        if t >= next_t_s:
            keep.append(i)
            next_t_s = t + dt_s * (1 - 1e-9)  # tolerate rounding in k * dt
    return keep, next_t_s


def samples_message(
    run_id: int, start: int, batch: NDArray[np.float64], keep: list[int], sent_wall_s: float
) -> dict[str, Any]:
    """{"type": "samples", "run_id", "step", "t_s", <field>: [[5 values], ...], "sent_wall_s"}."""
    rows = batch[keep]
    message: dict[str, Any] = {
        "type": "samples",
        "run_id": run_id,
        "step": [start + i for i in keep],
        "t_s": rows[:, 0].tolist(),
        "sent_wall_s": sent_wall_s,
    }
    for name in SAMPLE_FIELDS:
        message[name] = unpack_field(rows, name).tolist()
    return message


def push_view(view: View, batch: NDArray[np.float64]) -> None:
    """The batch to the view (it renders at its own rate): every sample for its space-time
    surface and colour range, the latest for the ring."""
    last = batch[-1:]
    try:
        view.push_history(
            batch[:, 0], unpack_field(batch, "disp_m"), unpack_field(batch, "force_n")
        )
        fields = (unpack_field(last, f)[0] for f in ("ref_m", "admit_ref_m", "disp_m", "force_n"))
        view.push(float(last[0, 0]), *fields)
    except Exception:  # the view must never take the service down
        log.exception("3D view push failed")


def reset_view(view: View, object_name: str, config: RunConfig) -> None:
    """Show the run's object at its contact points."""
    try:
        contact = getattr(contact_object(config), "contact_m", None)
        if contact is not None:
            contact = np.asarray(contact, dtype=float).tolist()
        view.reset_run(object_name, contact)
    except Exception:
        log.exception("3D view reset failed")


def end_view(view: View) -> None:
    """The run ended and the rig is vented: the view shows it idle, at rest (the live rig only,
    not the ended run's last frame)."""
    try:
        view.end_run()
    except Exception:
        log.exception("3D view end failed")
