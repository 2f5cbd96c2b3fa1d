"""How far a twin is from the measurement: NRMSE per signal and bellow, and the curves to plot.

    NRMSE = RMS(simulated − measured) / (max − min of measured)
    (controller.identification.common)

over every step both hold, for displacement, contact force and chamber pressure. A signal whose
measured span is below MIN_SPAN (force in free space, pressure of a rig that does not measure it)
has no meaningful NRMSE: it is reported as None with the reason, never as a number. The curves
are every k-th step, at most `points` of them, of both records.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from controller.identification.common import nrmse
from loop.closed_loop import Recording

FloatArray = NDArray[np.float64]
SIGNALS = ("disp_m", "force_n", "pressure_pa")
#: Below these spans (SI) a measured signal is noise, not a curve to compare with.
MIN_SPAN = {"disp_m": 0.2e-3, "force_n": 0.05, "pressure_pa": 1e3}
NO_PRESSURE = "the rig does not measure pressure: its record is the controller's estimate"


def _score(measured: FloatArray, simulated: FloatArray, name: str) -> dict[str, Any]:
    per_bellow: list[float | None] = []
    for i in range(measured.shape[1]):
        if np.ptp(measured[:, i]) < MIN_SPAN[name]:
            per_bellow.append(None)
        else:
            per_bellow.append(nrmse(measured[:, i], simulated[:, i]))
    scored = [v for v in per_bellow if v is not None]
    return {
        "nrmse": per_bellow,
        "worst": max(scored) if scored else None,
        "mean": float(np.mean(scored)) if scored else None,
    }


def overlay(
    steps: NDArray[np.int64],
    t_s: FloatArray,
    measured: dict[str, FloatArray],
    simulated: Recording,
    *,
    pressure_measured: bool,
    points: int = 2000,
) -> dict[str, Any]:
    """{n_steps, stride, t_s, signals: {name: {measured, simulated, nrmse [5], worst, mean,
    note}}} over the stored steps (indices into the simulation; a gap in the record is left
    out of both) that the simulation reached."""
    keep = steps < len(simulated)
    steps, t_s = steps[keep], t_s[keep]
    n = int(steps.size)
    stride = max(1, -(-n // points))
    out: dict[str, Any] = {"n_steps": n, "stride": stride, "t_s": t_s[::stride].tolist()}
    signals: dict[str, Any] = {}
    for name in SIGNALS:
        meas, sim = measured[name][keep], simulated[name][steps]
        entry = _score(meas, sim, name)
        entry["note"] = None
        if name == "pressure_pa" and not pressure_measured:
            entry.update(nrmse=[None] * meas.shape[1], worst=None, mean=None)
            entry["note"] = NO_PRESSURE
        elif entry["worst"] is None:
            entry["note"] = f"the measured {name} hardly moves (< {MIN_SPAN[name]:g}): no NRMSE"
        entry["measured"] = meas[::stride].tolist()
        entry["simulated"] = sim[::stride].tolist()
        signals[name] = entry
    out["signals"] = signals
    return out
