"""Run metrics: contact force and tracking, per bellow then averaged (model.md §7).

Every integral treats a record as the piecewise-linear interpolant of its samples (the trapezoid
rule's own model), so results hold on non-uniform time and agree with each other:

    mean  = (1/T) ∫ F dt                       exact for the interpolant (trapezoid rule)
    RMS   = √((1/T) ∫ F² dt)                   ∫ of the squared segment: Δt (a² + ab + b²)/3
    above = ∫ 1[F > F_thr] dt                  crossing instants interpolated inside a sample
    peak, max |error|                          largest sample (the interpolant peaks at samples)

over the kept window [t_0 + discard_s, t_end] (t_0 the first sample; T its length), which drops
the first reference cycle and its start-up transient. A run's metrics need at least one full
cycle in that window (`kept_window_start`); its threshold comes from the same window.

Force cycles are upward crossings of F_thr with hysteresis: a crossing counts when F rises above
F_thr after having been at or below F_thr − hysteresis_n since the last count, so noise smaller
than the band around the threshold cannot multiply the count. The frequency is the count per
second of the kept window.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.model import validation as check

FloatArray = NDArray[np.float64]

METRIC_NAMES: Final = (
    "mean_force_n",
    "rms_force_n",
    "peak_force_n",
    "time_above_s",
    "cycle_freq_hz",
    "tracking_rms_m",
    "tracking_max_m",
    "tracking_rms_xr_m",
    "tracking_max_xr_m",
)
DEFAULT_HYSTERESIS_FRACTION: Final = 0.02  # of the threshold
DEFAULT_THRESHOLD_FRACTION: Final = 0.5  # of the peak bellow-averaged force
#: Relative rounding allowance of a window start: a sample at k·dt meant to sit on it is kept.
WINDOW_ROUNDING: Final = 1e-9


class MetricsWindowError(ValueError):
    """The record keeps less than one full reference cycle after the discarded first one, so
    no metric of it (nor a threshold) would describe a cycle: they cannot be computed."""


def window_cut_s(start_s: float) -> float:
    """The smallest t_s kept by a window that starts at start_s (s): samples at k·dt that
    should sit exactly on the start may be off by rounding."""
    return start_s - WINDOW_ROUNDING * max(1.0, abs(start_s))


def kept_window_start(t_first_s: float, t_last_s: float, n_samples: int, period_s: float) -> float:
    """Start (s) of the metrics' kept window [t_first + period, t_last] of a record of n_samples
    samples from t_first_s to t_last_s: the first reference period is discarded, and at least
    one full period must remain.

    The kept samples cover their span plus the last sample's own step, (t_last − t_first)/(n − 1)
    on average: a 20 s run at 18 Hz (last sample at 19.94 s) keeps one full 10 s cycle. Raises
    MetricsWindowError, saying how much was kept, when less than one period remains.
    """
    check.positive("period_s", period_s)
    span_s = t_last_s - t_first_s
    step_s = span_s / (n_samples - 1) if n_samples >= 2 else 0.0
    kept_s = span_s + step_s - period_s
    if n_samples < 2 or kept_s < period_s * (1.0 - WINDOW_ROUNDING):
        kept_s = round(kept_s, 9)  # a run of exactly one period keeps 0 s, not 3.553e-15 s
        raise MetricsWindowError(
            f"metrics cannot be computed: the run lasted {span_s + step_s:.4g} s, and after "
            f"the discarded first cycle ({period_s:.4g} s) it keeps {max(kept_s, 0.0):.4g} s, "
            f"less than one full cycle (runs need at least two cycles, {2 * period_s:.4g} s)"
        )
    return t_first_s + period_s


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run: per bellow (each array (n,)) and their bellow average."""

    per_bellow: dict[str, FloatArray]
    mean: dict[str, float]
    force_threshold_n: float
    window_s: tuple[float, float]
    hysteresis_n: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every value a float or a list of floats."""
        return {
            "mean": {name: float(self.mean[name]) for name in METRIC_NAMES},
            "per_bellow": {
                name: [float(v) for v in self.per_bellow[name]] for name in METRIC_NAMES
            },
            "force_threshold_n": float(self.force_threshold_n),
            "window_s": [float(self.window_s[0]), float(self.window_s[1])],
            "hysteresis_n": float(self.hysteresis_n),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunMetrics:
        """Inverse of `to_dict`."""
        return cls(
            per_bellow={name: np.asarray(data["per_bellow"][name], float) for name in METRIC_NAMES},
            mean={name: float(data["mean"][name]) for name in METRIC_NAMES},
            force_threshold_n=float(data["force_threshold_n"]),
            window_s=(float(data["window_s"][0]), float(data["window_s"][1])),
            hysteresis_n=float(data.get("hysteresis_n", 0.0)),
        )


def _integral(y: FloatArray, dt: FloatArray) -> FloatArray:
    """∫ y dt of the piecewise-linear y (N, n) over steps dt (N−1,): trapezoid rule, (n,)."""
    return np.asarray(dt @ (0.5 * (y[:-1] + y[1:])))


def _integral_sq(y: FloatArray, dt: FloatArray) -> FloatArray:
    """∫ y² dt of the piecewise-linear y, exact per segment: Δt (a² + ab + b²)/3, (n,)."""
    a, b = y[:-1], y[1:]
    return np.asarray(dt @ ((a * a + a * b + b * b) / 3.0))


def _time_above(force: FloatArray, dt: FloatArray, threshold: float) -> FloatArray:
    """∫ 1[F > F_thr] dt of the piecewise-linear F, (n,)."""
    a, b = force[:-1], force[1:]
    above_a, above_b = a > threshold, b > threshold
    crossing = above_a != above_b
    # Where exactly one end is above, b ≠ a, so the interpolated crossing s ∈ [0, 1] is defined.
    s = (threshold - a) / np.where(crossing, b - a, 1.0)
    fraction = np.where(above_a & above_b, 1.0, 0.0)
    fraction = np.where(crossing & above_a, s, fraction)  # falling: above before the crossing
    fraction = np.where(crossing & above_b, 1.0 - s, fraction)  # rising: above after it
    return np.asarray(dt @ fraction)


def count_upward_crossings(force: FloatArray, threshold: float, hysteresis_n: float) -> FloatArray:
    """Upward crossings of `threshold` per column of force (N, n), with a hysteresis band.

    A sample is low if F <= threshold − hysteresis_n, high if F > threshold, else neither; the
    count is the number of low-to-high transitions in each column's sequence of low/high samples.
    """
    counts = np.zeros(force.shape[1])
    label = np.where(force > threshold, 1, np.where(force <= threshold - hysteresis_n, -1, 0))
    for j in range(force.shape[1]):
        seq = label[:, j][label[:, j] != 0]
        counts[j] = np.count_nonzero((seq[:-1] == -1) & (seq[1:] == 1))
    return counts


def _as_record(name: str, value: ArrayLike, n_samples: int, n_bellows: int | None) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if (
        arr.ndim != 2
        or arr.shape[0] != n_samples
        or arr.shape[1] < 1
        or (n_bellows is not None and arr.shape[1] != n_bellows)
    ):
        expected = f"({n_samples}, {'n >= 1' if n_bellows is None else n_bellows})"
        raise ValueError(f"{name}: expected shape {expected} to match t_s, found {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name}: every sample must be finite")
    return arr


def _as_time(t_s: ArrayLike) -> FloatArray:
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"t_s: expected shape (N,) with N >= 2, found {t.shape}")
    if not np.isfinite(t).all():
        raise ValueError("t_s: every sample must be finite")
    steps = np.diff(t)
    if not (steps > 0).all():
        k = int(np.argmax(steps <= 0))
        raise ValueError(f"t_s must be strictly increasing; t_s[{k + 1}] <= t_s[{k}]")
    return t


def compute_metrics(
    t_s: ArrayLike,
    force_n: ArrayLike,
    x_d_m: ArrayLike,
    x_r_m: ArrayLike,
    disp_m: ArrayLike,
    *,
    force_threshold_n: float,
    discard_s: float,
    hysteresis_n: float | None = None,
) -> RunMetrics:
    """Metrics of a run recorded at times t_s (N,) (s), each other record (N, n).

    force_n: contact force (N); x_d_m, x_r_m: desired and admittance-modified references (m);
    disp_m: measured displacement (m). Tracking error is disp − x_d and disp − x_r. discard_s (s)
    is dropped from the start of the record (one reference period is the usual choice).
    hysteresis_n defaults to 2 % of the threshold. Raises ValueError for mismatched shapes,
    non-finite samples, time that does not strictly increase, or fewer than two kept samples.
    """
    t = _as_time(t_s)
    force = _as_record("force_n", force_n, t.size, None)
    n = force.shape[1]
    x_d = _as_record("x_d_m", x_d_m, t.size, n)
    x_r = _as_record("x_r_m", x_r_m, t.size, n)
    disp = _as_record("disp_m", disp_m, t.size, n)
    if not math.isfinite(force_threshold_n):
        raise ValueError(f"force_threshold_n must be finite, got {force_threshold_n!r}")
    check.non_negative("discard_s", discard_s)
    if hysteresis_n is None:
        hysteresis_n = DEFAULT_HYSTERESIS_FRACTION * abs(force_threshold_n)
    check.non_negative("hysteresis_n", hysteresis_n)

    keep = t >= window_cut_s(t[0] + discard_s)
    if np.count_nonzero(keep) < 2:
        raise ValueError(
            f"record too short: {np.count_nonzero(keep)} sample(s) left after discarding "
            f"discard_s = {discard_s} s of a {t[-1] - t[0]:.4g} s record; need at least 2"
        )
    t, force, x_d, x_r, disp = t[keep], force[keep], x_d[keep], x_r[keep], disp[keep]
    dt = np.diff(t)
    length_s = float(t[-1] - t[0])
    error_d, error_r = disp - x_d, disp - x_r

    per_bellow = {
        "mean_force_n": _integral(force, dt) / length_s,
        "rms_force_n": np.sqrt(_integral_sq(force, dt) / length_s),
        "peak_force_n": force.max(axis=0),
        "time_above_s": _time_above(force, dt, force_threshold_n),
        "cycle_freq_hz": count_upward_crossings(force, force_threshold_n, hysteresis_n) / length_s,
        "tracking_rms_m": np.sqrt(_integral_sq(error_d, dt) / length_s),
        "tracking_max_m": np.abs(error_d).max(axis=0),
        "tracking_rms_xr_m": np.sqrt(_integral_sq(error_r, dt) / length_s),
        "tracking_max_xr_m": np.abs(error_r).max(axis=0),
    }
    return RunMetrics(
        per_bellow=per_bellow,
        mean={name: float(np.mean(per_bellow[name])) for name in METRIC_NAMES},
        force_threshold_n=float(force_threshold_n),
        window_s=(float(t[0]), float(t[-1])),
        hysteresis_n=float(hysteresis_n),
    )


def default_force_threshold(
    force_n: ArrayLike, fraction: float = DEFAULT_THRESHOLD_FRACTION
) -> float:
    """Threshold rule: `fraction` (½) of the peak of the bellow-averaged force (N).

    force_n: (N, n) force record of the *baseline* run (admittance off), ideally with its first
    cycle already dropped. Take it once and use the same threshold for both runs of a comparison.
    Returns 0.0 for a record that never pushes (peak <= 0).
    """
    force = np.asarray(force_n, dtype=float)
    if force.ndim != 2 or force.shape[0] < 1:
        raise ValueError(f"force_n: expected shape (N, n), found {force.shape}")
    if not np.isfinite(force).all():
        raise ValueError("force_n: every sample must be finite")
    check.positive("fraction", fraction)
    return max(0.0, fraction * float(force.mean(axis=1).max()))


def percent_change(
    before: Mapping[str, float], after: Mapping[str, float]
) -> dict[str, float | None]:
    """100 (after − before) / |before| for every key (both mappings must have the same keys).

    before == 0: 0.0 if after is 0 too, else None (the relative change is undefined; None keeps
    the result JSON-safe where nan or inf would not be).
    """
    if set(before) != set(after):
        raise ValueError(
            f"percent_change needs the same keys: only in before {sorted(set(before) - set(after))}"
            f", only in after {sorted(set(after) - set(before))}"
        )
    change: dict[str, float | None] = {}
    for key, old in before.items():
        new = after[key]
        if old == 0:
            change[key] = 0.0 if new == 0 else None
        else:
            change[key] = 100.0 * (new - old) / abs(old)
    return change


def compare_runs(off: RunMetrics, on: RunMetrics) -> dict[str, float | None]:
    """Percentage change of each bellow-averaged metric from `off` to `on` (see percent_change).

    Raises ValueError if the two runs used different force thresholds or hysteresis: threshold
    metrics are only comparable against one threshold.
    """
    if off.force_threshold_n != on.force_threshold_n or off.hysteresis_n != on.hysteresis_n:
        raise ValueError(
            f"runs used different thresholds ({off.force_threshold_n} N ± {off.hysteresis_n} vs "
            f"{on.force_threshold_n} N ± {on.hysteresis_n}); compute both with one "
            "force_threshold_n, e.g. default_force_threshold of the baseline run"
        )
    return percent_change(off.mean, on.mean)
