"""Calibration uploads and fits as jobs of the twin's process (backend.twin.process.pool), never in
the server.

A large upload is seconds of Python holding the GIL: the multipart form, the CSV and the
three-phase fit of a 7.8 MB CSV took 28.6 s in a request thread, and three at once put the
e-stop's answer at p95 133 ms. Here they run in the twin's process at lower priority, one job at a
time; the server only reads the body (capped) and stores the result.

Each task returns the fields to store (backend.twin.calibration.stored_fields) or a
`Refusal`: a sentence naming what is wrong with the data, which the route answers with 422.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from backend.twin import calibration as cal
from backend.twin import calibration_form as forms
from controller.contact.fit import fit_three_phase

FloatArray = NDArray[np.float64]
Progress = Callable[[float, str], None]
FIT_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError)


@dataclass(frozen=True)
class Refusal:
    """Why these data make no calibration (the 422's sentence)."""

    detail: str


@dataclass(frozen=True)
class Fitted:
    name: str
    fields: dict[str, Any]


def fit_failed(exc: Exception) -> Refusal:
    """A fit the data cannot make, in words (a sentence about the data, no exception name)."""
    return Refusal(f"the three-phase fit failed on these data: {exc}"[:500])


def fit_upload(content_type: str, body: bytes, *, progress: Progress) -> Fitted | Refusal:
    """The multipart form {name, file (CSV delta_mm|delta_m, force_n), contact_m?} fitted."""
    try:
        form = forms.parse_multipart(content_type, body)
        name, text, contact = forms.calibration_form(form)
        contact_m = cal.contact_list(contact) or cal.default_contact_m()
        progress(0.1, "form read")
        delta, force = cal.parse_csv(text)
    except forms.FormError as exc:
        return Refusal(str(exc))
    except cal.CsvFormatError as exc:
        return Refusal(f"file: {exc}"[:500])
    except ValueError as exc:  # contact_m, named by contact_list
        return Refusal(str(exc)[:500])
    progress(0.2, f"{delta.size} rows read; fitting")
    try:
        fit = fit_three_phase(delta, force)
    except FIT_ERRORS as exc:
        return fit_failed(exc)
    curve = cal.curve_points(fit, delta, force, loading_only=False)
    return Fitted(name, cal.stored_fields(fit, contact_m, curve))


def fit_samples(
    name: str,
    disp_m: FloatArray,
    force_n: FloatArray,
    contact_m: list[float] | None,
    *,
    progress: Progress,
) -> Fitted | Refusal:
    """A stored run's contact samples fitted, δ = x − x_c per bellow (x_c given, or from each
    bellow's force onset)."""
    try:
        contact = np.array(contact_m) if contact_m else cal.estimate_contact_m(disp_m, force_n)
        progress(0.2, "contact points found; fitting")
        fit = cal.fit_run(disp_m, force_n, contact)
    except FIT_ERRORS as exc:
        return fit_failed(exc)
    curve = cal.curve_points(fit, disp_m - contact[None, :], force_n, loading_only=True)
    return Fitted(name, cal.stored_fields(fit, contact.tolist(), curve))
