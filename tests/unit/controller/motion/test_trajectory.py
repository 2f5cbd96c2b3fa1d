"""Trajectories: raised-cosine shape, velocity, phase lags, presets, validation, round trip."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from controller.motion.trajectory import (
    MODE_ADMITTANCE_DEFAULT,
    MODES,
    Trajectory,
    custom,
    fasting,
    peristaltic_phases,
    postprandial,
    preset,
)


def test_starts_relaxed_and_peaks_at_amplitude() -> None:
    traj = custom(amplitude_m=18e-3, frequency_hz=0.2, amplitude_scale=(1, 0.5, 1, 0.25, 1))
    x0, v0 = traj.reference(0.0)
    assert np.array_equal(x0, np.zeros(5)) and np.array_equal(v0, np.zeros(5))
    t = np.linspace(0.0, 3 * traj.period_s, 30001)
    x_d, _ = traj.reference(t)
    np.testing.assert_allclose(x_d.max(axis=0), 18e-3 * np.array([1, 0.5, 1, 0.25, 1]), rtol=1e-9)
    assert x_d.min() >= 0.0
    x_half, _ = traj.reference(traj.period_s / 2)  # the peak is half a period in
    np.testing.assert_allclose(x_half, traj.amplitudes_m, rtol=1e-12)
    x_full, _ = traj.reference(2 * traj.period_s)
    np.testing.assert_allclose(x_full, 0.0, atol=1e-15)


@pytest.mark.parametrize("phases", [None, peristaltic_phases()])
def test_velocity_is_the_derivative_of_position(phases: tuple[float, ...] | None) -> None:
    traj = custom(frequency_hz=0.3, phase_rad=phases, asymmetric_bellow=1)
    h = 1e-5
    t = np.linspace(0.01, 7.0, 701)
    x_plus, _ = traj.reference(t + h)
    x_minus, _ = traj.reference(t - h)
    _, v = traj.reference(t)
    numeric = (x_plus - x_minus) / (2 * h)
    scale = float(np.abs(v).max())
    np.testing.assert_allclose(v, numeric, rtol=0, atol=1e-7 * scale)


def test_phase_lag_delays_the_same_wave() -> None:
    phases = peristaltic_phases()
    traj = custom(frequency_hz=0.1, phase_rad=phases)
    start_s = np.array(traj.start_s)
    np.testing.assert_allclose(start_s, np.arange(5) * 2.0)  # 2πi/5 of a 10 s period
    t = np.linspace(-1.0, 35.0, 3601)
    x_d, v_d = traj.reference(t)
    base = custom(frequency_hz=0.1)
    for i in range(5):
        shifted_x, shifted_v = base.reference(t - start_s[i])
        np.testing.assert_allclose(x_d[:, i], shifted_x[:, i], rtol=0, atol=1e-15)
        np.testing.assert_allclose(v_d[:, i], shifted_v[:, i], rtol=0, atol=1e-15)
        before = t < start_s[i]
        assert np.array_equal(x_d[before, i], np.zeros(before.sum()))  # relaxed until its start


def test_shapes_for_scalar_and_array_time() -> None:
    traj = fasting()
    x, v = traj.reference(1.0)
    assert x.shape == v.shape == (5,)
    x, v = traj.reference(np.linspace(0, 1, 7))
    assert x.shape == v.shape == (7, 5)
    x, _ = traj.reference([0.0, 1.0])
    assert x.shape == (2, 5)
    x, _ = traj.reference(np.zeros((3, 4)))
    assert x.shape == (3, 4, 5)


def test_presets() -> None:
    f = fasting()
    assert (f.name, f.amplitude_m, f.frequency_hz, f.asymmetric_bellow) == (
        "fasting",
        20.8e-3,
        0.05,
        None,
    )
    assert f.period_s == pytest.approx(20.0)
    np.testing.assert_array_equal(f.amplitudes_m, np.full(5, 20.8e-3))
    p = postprandial()
    assert (p.name, p.amplitude_m, p.frequency_hz) == ("postprandial", 16e-3, 0.05)
    c = custom()
    assert (c.name, c.amplitude_m, c.frequency_hz) == ("custom", 20.8e-3, 0.1)
    assert preset("fasting") == f and preset("postprandial") == p and preset("custom") == c
    assert set(MODES) == {"fasting", "postprandial", "custom"}
    assert MODE_ADMITTANCE_DEFAULT == {"fasting": False, "postprandial": True}


def test_unknown_mode_lists_valid_modes() -> None:
    with pytest.raises(ValueError, match="fasting, postprandial, custom"):
        preset("nocturnal")


def test_asymmetric_bellow_closes_the_lumen() -> None:
    traj = fasting(asymmetric_bellow=3)
    expected = np.full(5, 20.8e-3)
    expected[3] = 31.2e-3
    np.testing.assert_array_equal(traj.amplitudes_m, expected)
    x_peak, _ = traj.reference(traj.period_s / 2)
    np.testing.assert_allclose(x_peak, expected, rtol=1e-12)
    # The override ignores that bellow's scale.
    scaled = custom(amplitude_scale=(1, 1, 1, 0.1, 1), asymmetric_bellow=3)
    assert scaled.amplitudes_m[3] == 31.2e-3


def test_peristaltic_phases() -> None:
    np.testing.assert_allclose(peristaltic_phases(), [2 * math.pi * i / 5 for i in range(5)])
    assert len(peristaltic_phases(8)) == 8
    with pytest.raises(ValueError, match="n must be"):
        peristaltic_phases(0)


def test_dict_round_trip_through_json() -> None:
    traj = custom(
        amplitude_m=12e-3,
        frequency_hz=0.25,
        amplitude_scale=(1, 0.9, 0.8, 0.7, 0.6),
        phase_rad=peristaltic_phases(),
        asymmetric_bellow=2,
    )
    data = json.loads(json.dumps(traj.to_dict()))
    back = Trajectory.from_dict(data)
    assert back == traj
    assert isinstance(back.phase_rad, tuple)
    hash(back)
    with pytest.raises(ValueError, match="amplitud"):
        Trajectory.from_dict({**data, "amplitud": 1.0})


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"amplitude_m": 0.0}, "amplitude_m"),
        ({"amplitude_m": 31.3e-3}, "amplitude_m"),
        ({"amplitude_m": math.nan}, "amplitude_m"),
        ({"frequency_hz": 0.0}, "frequency_hz"),
        ({"frequency_hz": 0.51}, "frequency_hz"),
        ({"amplitude_scale": (1.0,) * 4}, "amplitude_scale"),
        ({"amplitude_scale": (1, 1, -0.1, 1, 1)}, r"amplitude_scale\[2\]"),
        ({"amplitude_m": 20e-3, "amplitude_scale": (1, 1, 1, 1, 1.6)}, r"amplitude_scale\[4\]"),
        ({"phase_rad": (0.0,) * 6}, "phase_rad"),
        ({"phase_rad": (0, -0.1, 0, 0, 0)}, r"phase_rad\[1\]"),
        ({"phase_rad": (0, 0, 0, 2 * math.pi, 0)}, r"phase_rad\[3\]"),
        ({"asymmetric_bellow": 5}, "asymmetric_bellow"),
        ({"asymmetric_bellow": -1}, "asymmetric_bellow"),
        ({"asymmetric_amplitude_m": 40e-3}, "asymmetric_amplitude_m"),
        ({"name": ""}, "name"),
    ],
)
def test_validation_names_the_field(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Trajectory(**kwargs)


def test_full_travel_is_allowed() -> None:
    Trajectory(amplitude_m=31.2e-3, frequency_hz=0.5)
    Trajectory(amplitude_m=20.8e-3, amplitude_scale=(1, 1, 1, 1, 1.5))  # 31.2 mm exactly


@given(
    amplitude_m=st.floats(1e-4, 31.2e-3),
    frequency_hz=st.floats(1e-3, 0.5),
    t_s=st.floats(0.0, 1e3),
)
def test_reference_stays_within_stroke(amplitude_m: float, frequency_hz: float, t_s: float) -> None:
    traj = custom(
        amplitude_m=amplitude_m, frequency_hz=frequency_hz, phase_rad=peristaltic_phases()
    )
    x, v = traj.reference(t_s)
    assert (x >= 0).all() and (x <= amplitude_m * (1 + 1e-12)).all()
    assert (np.abs(v) <= math.pi * frequency_hz * amplitude_m * (1 + 1e-12)).all()
