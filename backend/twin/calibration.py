"""Calibration: fit the three-phase contact model to a run's samples or to an uploaded CSV.

Contact point rule (a run's fit when `contact_m` is not given), per bellow: take its loading
samples (displacement rising) whose force is between 1 % and 10 % of that bellow's peak force;
in the Hertz phase F = k_H δ^1.5, so F^(2/3) is linear in the displacement x with its zero at the
contact point x_c; x_c is where the Theil–Sen line of F^(2/3) against x crosses zero (a robust
line: a sensor-noise sample far from the contact, which a least-squares line follows, cannot
move it). With fewer than 3 such samples, x_c is the 5th percentile of the displacements at
which the force exceeded 1 % of its peak. The fit then uses δ = x − x_c of the loading samples
of all bellows pooled.
"""

from __future__ import annotations

import csv
import io
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import theilslopes

from controller.contact.baselines import BASELINES
from controller.contact.fit import ThreePhaseFit, contact_samples, fit_three_phase
from hardware.simulated.objects import ROUND_CONTACT_M

FloatArray = NDArray[np.float64]
ONSET_FRACTION = 0.01
HERTZ_FRACTION = 0.10
CURVE_POINTS = 200
#: Plausible magnitudes of a bellow's indentation (m) and contact force (N) in a CSV: far above
#: any real one, far below what overflows the fit.
DELTA_MAX_M = 1.0
FORCE_MAX_N = 1e4
DATA_POINTS = 400


class CsvFormatError(ValueError):
    """An uploaded calibration CSV is malformed; the message names the line and column."""


def parse_csv(text: str) -> tuple[FloatArray, FloatArray]:
    """delta_m (m) and force_n (N) from a CSV with columns delta_m,force_n or delta_mm,force_n."""
    reader = csv.reader(io.StringIO(text))
    header = [h.strip().lstrip("\ufeff") for h in next(reader, [])]
    if "force_n" not in header or not ({"delta_m", "delta_mm"} & set(header)):
        raise CsvFormatError(
            "line 1: header must have columns delta_m (or delta_mm) and force_n, found "
            f"{header[:10]}"
        )
    delta_col = "delta_m" if "delta_m" in header else "delta_mm"
    scale = 1.0 if delta_col == "delta_m" else 1e-3
    i_d, i_f = header.index(delta_col), header.index("force_n")
    delta, force = [], []
    for line_no, row in enumerate(reader, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise CsvFormatError(
                f"line {line_no}: expected {len(header)} columns, found {len(row)}"
            )
        delta.append(_number(row[i_d], line_no, delta_col, DELTA_MAX_M / scale) * scale)
        force.append(_number(row[i_f], line_no, "force_n", FORCE_MAX_N))
    if not delta:
        raise CsvFormatError("the CSV has a header but no data rows")
    return np.array(delta), np.array(force)


def _number(cell: str, line_no: int, column: str, bound: float) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise CsvFormatError(
            f"line {line_no}, column {column}: {cell[:40]!r} is not a number"
        ) from None
    if not math.isfinite(value):
        raise CsvFormatError(f"line {line_no}, column {column}: {cell[:40]!r} is not finite")
    if abs(value) > bound:
        raise CsvFormatError(
            f"line {line_no}, column {column}: {value:g} is outside [-{bound:g}, {bound:g}]"
        )
    return value


def loading_mask(disp_m: FloatArray) -> NDArray[np.bool_]:
    """(N, 5): True where the displacement rose since the previous sample."""
    mask = np.zeros_like(disp_m, dtype=bool)
    mask[1:] = np.diff(disp_m, axis=0) > 0
    return mask


def estimate_contact_m(disp_m: FloatArray, force_n: FloatArray) -> FloatArray:
    """x_c (m) of each bellow by the Hertz-onset rule of the module docstring."""
    loading = loading_mask(disp_m)
    contact = np.empty(disp_m.shape[1])
    for i in range(disp_m.shape[1]):
        x, f = disp_m[loading[:, i], i], force_n[loading[:, i], i]
        peak = float(f.max()) if f.size else 0.0
        if not peak > 0:
            raise ValueError(f"bellow {i} never touched the object: give contact_m explicitly")
        band = (f > ONSET_FRACTION * peak) & (f < HERTZ_FRACTION * peak)
        if band.sum() >= 3 and np.ptp(x[band]) > 0:
            slope, intercept, _lo, _hi = theilslopes(f[band] ** (2.0 / 3.0), x[band])
            contact[i] = -intercept / slope if slope > 0 else np.percentile(x[band], 5)
        else:
            contact[i] = np.percentile(x[f > ONSET_FRACTION * peak], 5)
    return contact


def fit_run(disp_m: FloatArray, force_n: FloatArray, contact_m: FloatArray) -> ThreePhaseFit:
    """Three-phase fit to the loading samples of a run, δ = x − x_c per bellow."""
    return fit_three_phase(disp_m - contact_m[None, :], force_n, loading_only=True)


def curve_points(
    fit: ThreePhaseFit, delta_m: FloatArray, force_n: FloatArray, *, loading_only: bool
) -> dict[str, Any]:
    """What the UI plots: the samples the fit used (the same selection, `contact_samples`:
    in contact, and rising where loading_only), DATA_POINTS of them evenly over δ, with their
    count; a δ grid from 0 with the three-phase force, and each baseline only over the data's
    δ range (None outside it: a baseline says nothing where there were no samples)."""
    d, f = contact_samples(delta_m, force_n, loading_only)
    pick = np.linspace(0, d.size - 1, min(DATA_POINTS, d.size)).astype(int)
    grid = np.linspace(0.0, float(d.max()), CURVE_POINTS)
    inside = (grid >= d.min()) & (grid <= d.max())
    curves: dict[str, list[float | None]] = {"three_phase": fit.predict(grid).tolist()}
    for name in BASELINES:
        values = fit.predict_baseline(name, grid)
        curves[name] = [float(v) if ok else None for v, ok in zip(values, inside, strict=True)]
    return {
        "delta_m": grid.tolist(),
        "force_n": curves,
        "data": {"delta_m": d[pick].tolist(), "force_n": f[pick].tolist()},
        "n_fitted": int(d.size),
        "n_drawn": int(pick.size),
        "data_range_m": [float(d.min()), float(d.max())],
    }


def default_contact_m() -> list[float]:
    """x_c of a CSV fit used as a simulated object: the round gelatin's place in the lumen."""
    return [float(ROUND_CONTACT_M)] * 5


def stored_fields(
    fit: ThreePhaseFit, contact_m: list[float], curve: dict[str, Any]
) -> dict[str, Any]:
    data = fit.to_dict()
    return {
        "params": data["params"],
        "contact_m": contact_m,
        "r2": {k: (v if math.isfinite(v) else None) for k, v in fit.r2.items()},
        "n_points": fit.n_points,
        "fit": _finite(data),
        "curve": curve,
    }


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def contact_list(value: Any) -> list[float] | None:
    """contact_m as 5 floats (m): None/"" -> None; one number -> five; a list or "a,b,..." -> it.
    ValueError naming contact_m otherwise."""
    if value is None or value == "":
        return None
    if isinstance(value, str):
        try:
            value = [float(v) for v in value.split(",")]
        except ValueError:
            raise ValueError(
                f"contact_m: {value[:60]!r} is not a number or list of numbers"
            ) from None
    values = [float(value)] * 5 if isinstance(value, int | float) else [float(v) for v in value]
    if len(values) == 1:
        values *= 5
    if len(values) != 5 or not all(np.isfinite(values)) or min(values) < 0 or max(values) > 0.1:
        raise ValueError(f"contact_m: need 1 or 5 values in [0, 0.1] (m), got {values[:5]!r}")
    return values
