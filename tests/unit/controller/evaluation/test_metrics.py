"""Run metrics on synthetic records whose answers are known in closed form."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from controller.evaluation.metrics import (
    METRIC_NAMES,
    MetricsWindowError,
    RunMetrics,
    compare_runs,
    compute_metrics,
    count_upward_crossings,
    default_force_threshold,
    kept_window_start,
    percent_change,
)

FloatArray = NDArray[np.float64]


def _metrics(
    t: FloatArray,
    force: FloatArray,
    *,
    threshold: float = 0.5,
    discard_s: float = 0.0,
    x_d: FloatArray | None = None,
    x_r: FloatArray | None = None,
    disp: FloatArray | None = None,
    hysteresis_n: float | None = None,
) -> RunMetrics:
    zeros = np.zeros_like(force)
    return compute_metrics(
        t,
        force,
        zeros if x_d is None else x_d,
        zeros if x_r is None else x_r,
        zeros if disp is None else disp,
        force_threshold_n=threshold,
        discard_s=discard_s,
        hysteresis_n=hysteresis_n,
    )


def test_constant_force() -> None:
    t = np.linspace(0.0, 10.0, 501)
    force = np.tile([0.2, 0.4, 0.6, 0.8, 1.0], (t.size, 1))
    m = _metrics(t, force, threshold=0.5)
    level = force[0]
    np.testing.assert_allclose(m.per_bellow["mean_force_n"], level, rtol=1e-12)
    np.testing.assert_allclose(m.per_bellow["rms_force_n"], level, rtol=1e-12)
    np.testing.assert_allclose(m.per_bellow["peak_force_n"], level, rtol=0)
    np.testing.assert_allclose(m.per_bellow["time_above_s"], [0, 0, 10, 10, 10], rtol=1e-12)
    np.testing.assert_array_equal(m.per_bellow["cycle_freq_hz"], np.zeros(5))
    assert m.mean["mean_force_n"] == pytest.approx(0.6)
    assert m.window_s == (0.0, 10.0)
    assert set(m.mean) == set(METRIC_NAMES) == set(m.per_bellow)


def test_sine_force_mean_rms_peak_on_non_uniform_time() -> None:
    """F = a + b sin(2πft) over whole periods: mean a, RMS √(a² + b²/2), peak a + b."""
    rng = np.random.default_rng(1)
    t = np.sort(np.concatenate([[0.0, 20.0], rng.uniform(0.0, 20.0, 40000)]))
    a = np.array([0.5, 1.0, 0.0, 2.0, 0.3])
    b = np.array([0.2, 1.0, 1.0, 0.5, 0.3])
    force = a + b * np.sin(2 * np.pi * 0.25 * t[:, None])
    m = _metrics(t, force, threshold=10.0)
    np.testing.assert_allclose(m.per_bellow["mean_force_n"], a, rtol=0, atol=1e-5)
    np.testing.assert_allclose(m.per_bellow["rms_force_n"], np.sqrt(a**2 + b**2 / 2), atol=1e-5)
    np.testing.assert_allclose(m.per_bellow["peak_force_n"], a + b, rtol=0, atol=1e-5)


def test_square_wave_time_above_and_cycle_frequency() -> None:
    """Duty d of period P: above for d·T, one upward crossing per period."""
    period_s, dt_s, n_periods = 2.0, 0.01, 10
    n_samples = round(n_periods * period_s / dt_s) + 1
    t = np.linspace(0.0, (n_samples - 1) * dt_s, n_samples)
    duties = np.array([0.1, 0.25, 0.5, 0.75, 0.9])
    per_period = round(period_s / dt_s)
    k = np.arange(t.size)[:, None] % per_period
    # Integer sample counts keep the edges exact; start low so the first rise is a crossing.
    force = np.where((k >= 10) & (k < 10 + np.round(duties * per_period)), 1.0, 0.0)
    m = _metrics(t, force, threshold=0.5)
    length_s = t[-1] - t[0]
    np.testing.assert_allclose(m.per_bellow["time_above_s"], duties * length_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(m.per_bellow["cycle_freq_hz"], n_periods / length_s, rtol=1e-12)


def test_time_above_interpolates_the_crossing() -> None:
    """A triangle wave is exactly its linear interpolant: above 0.75 for a quarter of the time."""
    t = np.linspace(0.0, 8.0, 9)  # samples at the corners only
    tri = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0])
    force = np.tile(tri[:, None], (1, 5))
    m = _metrics(t, force, threshold=0.75)
    np.testing.assert_allclose(m.per_bellow["time_above_s"], 8.0 * 0.25, rtol=1e-12)
    np.testing.assert_allclose(m.per_bellow["cycle_freq_hz"], 4 / 8.0, rtol=1e-12)
    # ∫ of the squared triangle is T/3 (an RMS of 1/√3), which plain trapezoid of F² would miss.
    np.testing.assert_allclose(m.per_bellow["rms_force_n"], 1 / math.sqrt(3), rtol=1e-12)


def test_time_above_matches_dense_interpolation_of_a_random_record() -> None:
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.01, 0.1, 300))
    force = rng.uniform(0.0, 1.0, (300, 5))
    m = _metrics(t, force, threshold=0.4)
    dense_t = np.linspace(t[0], t[-1], 2_000_001)
    for i in range(5):
        dense = np.interp(dense_t, t, force[:, i])
        reference = np.mean(dense > 0.4) * (t[-1] - t[0])
        assert m.per_bellow["time_above_s"][i] == pytest.approx(reference, abs=2e-4)


def test_hysteresis_stops_noise_from_multiplying_crossings() -> None:
    rng = np.random.default_rng(11)
    t = np.arange(0, 40.0, 0.005)
    clean = np.sin(2 * np.pi * 0.5 * t)  # 20 upward crossings of 0.5 in 40 s
    noisy = clean[:, None] + rng.normal(0.0, 0.01, (t.size, 5))
    with_band = _metrics(t, noisy, threshold=0.5, hysteresis_n=0.1)
    without = _metrics(t, noisy, threshold=0.5, hysteresis_n=0.0)
    length_s = t[-1] - t[0]
    np.testing.assert_allclose(with_band.per_bellow["cycle_freq_hz"] * length_s, 20)
    assert (without.per_bellow["cycle_freq_hz"] * length_s > 20).all()
    # The default band is 2 % of the threshold.
    assert _metrics(t, noisy, threshold=0.5).hysteresis_n == pytest.approx(0.01)


def test_crossing_rule_needs_a_return_below_the_band() -> None:
    threshold, band = 1.0, 0.1
    # Dips to 0.95 (inside the band) do not re-arm; the dip to 0.85 does.
    f = np.array([0.0, 1.2, 0.95, 1.2, 0.95, 1.2, 0.85, 1.2, 1.0, 1.2])[:, None]
    assert count_upward_crossings(f, threshold, band)[0] == 2
    # Without a band every dip to or below 1.0 re-arms (1.0 itself is not above 1.0).
    assert count_upward_crossings(f, threshold, 0.0)[0] == 5


def test_discard_window_is_honoured() -> None:
    t = np.linspace(0.0, 30.0, 3001)
    force = np.full((t.size, 5), 0.3)
    force[t < 10.0] = 50.0  # a start-up transient to be discarded
    m = _metrics(t, force, threshold=1.0, discard_s=10.0)
    assert m.window_s == (pytest.approx(10.0), 30.0)
    np.testing.assert_allclose(m.per_bellow["mean_force_n"], 0.3, rtol=1e-12)
    np.testing.assert_allclose(m.per_bellow["peak_force_n"], 0.3)
    np.testing.assert_array_equal(m.per_bellow["time_above_s"], np.zeros(5))
    # The window is relative to the first sample, not to t = 0.
    shifted = _metrics(t + 100.0, force, threshold=1.0, discard_s=10.0)
    np.testing.assert_allclose(shifted.per_bellow["mean_force_n"], 0.3, rtol=1e-12)
    assert _metrics(t, force, threshold=1.0).per_bellow["peak_force_n"][0] == 50.0


def test_tracking_errors_against_x_d_and_x_r() -> None:
    t = np.linspace(0.0, 10.0, 100001)
    x_d = 10e-3 * (1 - np.cos(2 * np.pi * 0.1 * t))[:, None] * np.ones(5)
    offsets = np.array([0.0, 1e-3, 2e-3, 3e-3, 4e-3])
    x_r = x_d - offsets  # the admittance retreat
    amplitude = np.array([1e-4, 2e-4, 3e-4, 4e-4, 5e-4])
    disp = x_r + amplitude * np.sin(2 * np.pi * 1.0 * t[:, None])  # tracks x_r with a ripple
    m = _metrics(t, np.zeros_like(x_d), x_d=x_d, x_r=x_r, disp=disp)
    np.testing.assert_allclose(
        m.per_bellow["tracking_rms_xr_m"], amplitude / math.sqrt(2), rtol=1e-6
    )
    np.testing.assert_allclose(m.per_bellow["tracking_max_xr_m"], amplitude, rtol=1e-6)
    # Against x_d the error is −offset + ripple: RMS √(o² + A²/2), max o + A.
    np.testing.assert_allclose(
        m.per_bellow["tracking_rms_m"], np.sqrt(offsets**2 + amplitude**2 / 2), rtol=1e-6
    )
    np.testing.assert_allclose(m.per_bellow["tracking_max_m"], offsets + amplitude, rtol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    scale=st.floats(1e-3, 1e3),
    seed=st.integers(0, 2**32 - 1),
)
def test_scaling_force_scales_mean_rms_peak(scale: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.001, 0.05, 200))
    force = rng.uniform(0.0, 2.0, (200, 5))
    base = _metrics(t, force, threshold=1.0, discard_s=0.5)
    scaled = _metrics(t, scale * force, threshold=1.0, discard_s=0.5)
    for name in ("mean_force_n", "rms_force_n", "peak_force_n"):
        np.testing.assert_allclose(
            scaled.per_bellow[name], scale * base.per_bellow[name], rtol=1e-12
        )
        assert scaled.mean[name] == pytest.approx(scale * base.mean[name], rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), threshold=st.floats(0.0, 2.0))
def test_time_above_is_bounded_and_monotone_in_threshold(seed: int, threshold: float) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.001, 0.05, 100))
    force = rng.uniform(0.0, 2.0, (100, 5))
    low = _metrics(t, force, threshold=threshold).per_bellow["time_above_s"]
    high = _metrics(t, force, threshold=threshold + 0.1).per_bellow["time_above_s"]
    assert (low >= -1e-12).all() and (low <= t[-1] - t[0] + 1e-12).all()
    assert (high <= low + 1e-12).all()


def test_to_dict_is_json_safe_and_round_trips() -> None:
    t = np.linspace(0.0, 5.0, 101)
    force = np.abs(np.sin(t))[:, None] * np.ones(5)
    m = _metrics(t, force, threshold=0.5, discard_s=1.0)
    data = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    assert set(data) >= {"mean", "per_bellow", "force_threshold_n", "window_s"}
    assert len(data["per_bellow"]["rms_force_n"]) == 5
    back = RunMetrics.from_dict(data)
    assert back.mean == m.mean and back.window_s == m.window_s
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(back.per_bellow[name], m.per_bellow[name])


def test_default_force_threshold_is_half_the_peak_of_the_mean() -> None:
    force = np.array([[0.0, 0.0], [1.0, 3.0], [0.5, 0.5]])
    assert default_force_threshold(force) == pytest.approx(1.0)
    assert default_force_threshold(force, fraction=0.25) == pytest.approx(0.5)
    assert default_force_threshold(np.zeros((10, 5))) == 0.0


def test_percent_change() -> None:
    change = percent_change(
        {"a": 2.0, "b": -4.0, "c": 0.0, "d": 0.0}, {"a": 1.0, "b": -2.0, "c": 0.0, "d": 3.0}
    )
    assert change == {"a": -50.0, "b": 50.0, "c": 0.0, "d": None}
    with pytest.raises(ValueError, match="same keys"):
        percent_change({"a": 1.0}, {"b": 1.0})


def test_compare_runs_uses_one_threshold() -> None:
    t = np.linspace(0.0, 20.0, 2001)
    wave = np.clip(np.sin(2 * np.pi * 0.1 * t), 0.0, None)[:, None] * np.ones(5)
    off_force, on_force = 0.2 * wave, 0.15 * wave
    threshold = default_force_threshold(off_force)
    off = _metrics(t, off_force, threshold=threshold)
    on = _metrics(t, on_force, threshold=threshold)
    change = compare_runs(off, on)
    assert set(change) == set(METRIC_NAMES)
    assert change["mean_force_n"] == pytest.approx(-25.0)
    assert change["peak_force_n"] == pytest.approx(-25.0)
    assert change["cycle_freq_hz"] == pytest.approx(0.0)
    with pytest.raises(ValueError, match="threshold"):
        compare_runs(off, _metrics(t, on_force, threshold=0.5 * threshold))


def test_invalid_records_are_refused() -> None:
    t = np.linspace(0.0, 1.0, 11)
    good = np.zeros((11, 5))
    with pytest.raises(ValueError, match="x_r_m"):
        compute_metrics(t, good, good, np.zeros((11, 4)), good, force_threshold_n=1, discard_s=0)
    with pytest.raises(ValueError, match="force_n"):
        compute_metrics(t, np.zeros((10, 5)), good, good, good, force_threshold_n=1, discard_s=0)
    with pytest.raises(ValueError, match="strictly increasing"):
        compute_metrics(t[::-1], good, good, good, good, force_threshold_n=1, discard_s=0)
    with pytest.raises(ValueError, match="too short"):
        compute_metrics(t, good, good, good, good, force_threshold_n=1, discard_s=1.0)
    with pytest.raises(ValueError, match="t_s"):
        compute_metrics(
            t[:1], good[:1], good[:1], good[:1], good[:1], force_threshold_n=1, discard_s=0
        )
    bad = good.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="disp_m"):
        compute_metrics(t, good, good, good, bad, force_threshold_n=1, discard_s=0)
    with pytest.raises(ValueError, match="discard_s"):
        compute_metrics(t, good, good, good, good, force_threshold_n=1, discard_s=-1)


@pytest.mark.parametrize("rate_hz", [18.0, 100.0, 1000.0])
def test_two_cycles_of_samples_keep_one_full_cycle(rate_hz: float) -> None:
    """A 20 s run of a 10 s wave ends one step before 20 s; its kept samples and their last
    step cover [10, 20]: the window starts one period after the first sample."""
    n = round(20.0 * rate_hz)
    t = np.arange(n) / rate_hz + 3.0
    assert kept_window_start(float(t[0]), float(t[-1]), n, 10.0) == 13.0
    with pytest.raises(MetricsWindowError, match="less than one full cycle"):
        kept_window_start(float(t[0]), float(t[-2]), n - 1, 10.0)


def test_a_short_record_says_what_it_kept() -> None:
    t = np.arange(227) / 18.0  # stopped at 12.6 s
    with pytest.raises(MetricsWindowError) as caught:
        kept_window_start(float(t[0]), float(t[-1]), t.size, 10.0)
    text = str(caught.value)
    assert "lasted 12.61 s" in text and "keeps 2.611 s" in text and "20 s" in text
    with pytest.raises(MetricsWindowError):
        kept_window_start(0.0, 0.0, 1, 10.0)


def test_a_record_of_exactly_one_period_keeps_zero_seconds_not_rounding_noise() -> None:
    """An identify run of one period: the kept time is 0 s, not 3.553e-15 s."""
    t = np.arange(2000) * (1.0 / 100.0) + 0.37  # 20 s at 100 Hz: one 20 s period
    with pytest.raises(MetricsWindowError) as caught:
        kept_window_start(float(t[0]), float(t[-1]), t.size, 20.0)
    assert "keeps 0 s" in str(caught.value), caught.value
