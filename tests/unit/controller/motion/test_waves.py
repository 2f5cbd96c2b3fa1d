"""The protocol's runtime waves: the ramped raised cosine, irregular contractions, rest.

Derivatives are checked against central differences of the positions (an independent
reference, not the formulas again); the ramp against the plain raised cosine it reduces to; the
contractions against their definition (never overlapping, their mean rate, their bounds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.motion.desired import DesiredMotion
from controller.motion.irregular import IrregularWave
from controller.motion.ramped import RampedWave
from controller.motion.rest import Rest
from controller.motion.trajectory import Trajectory


def central_differences(wave, t: np.ndarray, h: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """ẋ and ẍ of the wave's positions by central differences (error O(h²) · x''')."""
    x_minus, x_mid, x_plus = (wave.motion(t + d)[0] for d in (-h, 0.0, h))
    return (x_plus - x_minus) / (2 * h), (x_plus - 2 * x_mid + x_minus) / (h * h)


RAMP = RampedWave(
    amplitude_m=17.7e-3,
    end_amplitude_m=12.2e-3,
    frequency_hz=0.05,
    end_frequency_hz=0.08,
    ramp_s=120.0,
    phase_rad=(0.0, 0.5, 1.0, 1.5, 2.0),
)


def test_the_ramps_derivatives_are_those_of_its_positions() -> None:
    # away from each bellow's start (the acceleration steps there, as a raised cosine's does)
    t = np.linspace(20.0, 200.0, 997)
    x, v, a = RAMP.motion(t)
    # The phase θ ≈ 60 rad is rounded to eps·θ ≈ 1e-14, so x carries ~2e-16 m of noise:
    # h = 1e-5 s gives ẋ to ~1e-11 m/s (truncation h²x'''/6 ≈ 1e-14); ẍ needs h = 1e-3 s
    # (rounding 2e-16/h² ≈ 2e-10, truncation h²x''''/12 ≈ 1e-10 m/s²).
    v_fd, _ = central_differences(RAMP, t)
    _, a_fd = central_differences(RAMP, t, h=1e-3)
    np.testing.assert_allclose(v, v_fd, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-8)
    assert x.min() >= 0.0 and x.max() <= 17.7e-3


def test_a_ramp_that_changes_nothing_is_the_raised_cosine() -> None:
    flat = RampedWave(20.8e-3, 20.8e-3, 0.1, 0.1, 50.0, phase_rad=(0.0, 1.0, 2.0, 3.0, 4.0))
    plain = Trajectory(amplitude_m=20.8e-3, frequency_hz=0.1, phase_rad=(0.0, 1.0, 2.0, 3.0, 4.0))
    t = np.linspace(-1.0, 120.0, 5001)
    for mine, theirs in zip(flat.motion(t), plain.motion(t), strict=True):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-15)  # θ computed two ways
    assert flat.start_s == pytest.approx(plain.start_s, abs=1e-12)


def test_the_ramp_reaches_its_end_stroke_and_frequency() -> None:
    one = RampedWave(17.7e-3, 12.2e-3, 0.05, 0.05, 600.0)
    x, _, _ = one.motion(np.linspace(601.0, 700.0, 20001))  # past the ramp
    assert x[:, 0].max() == pytest.approx(12.2e-3, rel=1e-9)
    faster = RampedWave(10e-3, 10e-3, 0.05, 0.1, 100.0)
    # θ(τ) = 2π(f₀τ + ½(f₁−f₀)τ²/D): 7.5 turns by τ = D, then 0.1 Hz
    assert faster._clock(np.array([100.0]))[2][0] == pytest.approx(2 * math.pi * 7.5)


@pytest.mark.parametrize("rising", [True, False])
def test_clock_at_finds_the_position_on_the_first_cycle(rising: bool) -> None:
    for disp in (1e-3, 8e-3, 15e-3):
        tau = RAMP.clock_at(disp, rising=rising)
        x, v, _ = RAMP.motion(tau)
        # the stroke at τ is A(τ), not the A₀ clock_at solves with: x = disp · A(τ)/A₀
        stroke = RAMP._clock(np.array([tau]))[0][0]
        assert x[0] == pytest.approx(disp * stroke / RAMP.amplitude_m, rel=1e-9)
        assert (v[0] > 0) == rising


def test_irregular_contractions_never_overlap_and_come_at_their_mean_rate() -> None:
    wave = IrregularWave(1.5, 6e-3, 14e-3, span_s=360_000.0, seed=11)
    starts, amplitudes = wave.contractions
    gaps = np.diff(starts)
    assert gaps.min() >= wave.contraction_s
    # 100 h at 1.5/min: ~9000 intervals of mean 40 s and standard deviation 20 s (the
    # exponential part), so the mean is known to 20/√9000 = 0.21 s: 4σ is 0.85 s
    assert gaps.mean() == pytest.approx(40.0, abs=0.85)
    assert gaps.std() / gaps.mean() > 0.3  # irregular, not a clock
    assert amplitudes.min() >= 6e-3 and amplitudes.max() <= 14e-3
    again = IrregularWave(1.5, 6e-3, 14e-3, span_s=360_000.0, seed=11).contractions
    np.testing.assert_array_equal(starts, again[0])
    other = IrregularWave(1.5, 6e-3, 14e-3, span_s=360_000.0, seed=12).contractions
    assert not np.array_equal(starts[:10], other[0][:10])


def test_irregular_derivatives_are_those_of_its_positions() -> None:
    wave = IrregularWave(2.0, 6e-3, 14e-3, span_s=600.0, seed=3, phase_rad=(0, 1, 2, 3, 4))
    t = np.linspace(0.0, 600.0, 60_001)
    x, v, _a = wave.motion(t)
    v_fd, _ = central_differences(wave, t)
    # at a contraction's start and end ẍ steps by ±½aω² ≈ 3.5e-4 m/s², so a difference
    # straddling one errs by up to ½·ẍ·h ≈ 2e-9 m/s; elsewhere by ~1e-12
    np.testing.assert_allclose(v, v_fd, rtol=0, atol=5e-9)
    assert np.abs(x).max() <= 14e-3 and x.min() >= 0.0
    # every contraction is one raised cosine: each reaches its own amplitude
    starts, amplitudes = wave.contractions
    peaks = wave.motion(starts + wave.contraction_s / 2)[0][:, 0]
    np.testing.assert_allclose(peaks, amplitudes, rtol=1e-12)


def test_irregular_refuses_a_rate_its_contractions_cannot_keep() -> None:
    with pytest.raises(ValueError, match="rate_per_min must be in"):
        IrregularWave(3.0, 6e-3, 14e-3, span_s=60.0)


def test_a_switch_to_rest_relaxes_without_a_jump() -> None:
    wave = Trajectory(amplitude_m=20.8e-3, frequency_hz=0.05)
    desired = DesiredMotion(wave)
    dt = 1 / 50
    desired.switch(Rest(), 5.0)  # a quarter period in: 10.4 mm and moving
    x = np.array([desired.at(5.0 + k * dt).disp_m[0] for k in range(2000)])
    before = desired.at(5.0 - dt)
    assert abs(x[0] - wave.motion(5.0)[0][0]) < 1e-15
    assert np.abs(np.diff(x)).max() <= 1.5 * Rest().max_speed_m_s * dt
    assert x[-1] == 0.0 and before is not None
