"""Identification fits against records whose truth is known: an exact integration of the model
(stiff solver), the regulator's exact sampled form, and the identifiability rules."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controller.identification.excitation import Multisine, default_band
from controller.identification.mechanics import fit_mechanics, fit_without_pressure
from controller.identification.regulator import fit_regulator, simulate_regulator
from controller.model.params import BellowParams

M, C, K0, K2, A = 0.006, 0.9, 70.0, 4e4, 3.0e-5
TONES_HZ = np.array([0.05, 0.1, 0.2, 0.35, 0.65, 1.2, 2.3, 3.15])


def _smooth_pressure(t: np.ndarray) -> np.ndarray:
    phases = np.random.default_rng(0).uniform(0, 6, TONES_HZ.size)
    return 3e4 + 2e3 * np.sin(2 * np.pi * TONES_HZ * t[:, None] + phases).sum(axis=1)


def _mechanics_record(dt_s: float, duration_s: float, contact: bool):
    """x(t) of the model driven by a smooth pressure, integrated to 1e-10; F a spring the tip
    meets at 13 mm when `contact`."""
    t = np.arange(0, duration_s, dt_s)

    def force(x: float) -> float:
        return 80.0 * max(x - 13e-3, 0.0) if contact else 0.0

    def rhs(s: float, X: np.ndarray) -> list[float]:
        p = _smooth_pressure(np.array([s]))[0]
        return [X[1], (A * p - C * X[1] - K0 * X[0] - K2 * X[0] ** 3 - force(X[0])) / M]

    sol = solve_ivp(rhs, (0, t[-1]), [0.012, 0.0], t_eval=t, method="LSODA", rtol=1e-10, atol=1e-13)
    x = sol.y[0]
    return t, x, _smooth_pressure(t), np.array([force(v) for v in x])


@pytest.mark.parametrize("contact", [False, True])
def test_mechanics_ratios_from_an_exact_record(contact: bool) -> None:
    _t, x, p, f = _mechanics_record(0.01, 40.0, contact)
    fit = fit_mechanics(0.01, x, p, f)
    truth = {
        "damping_per_area": C / A,
        "stiffness_per_area": K0 / A,
        "hardening_per_area": K2 / A,
    }
    for name, value in truth.items():
        est = fit.terms[name]
        assert est.identified, name
        assert est.value == pytest.approx(value, rel=5e-3), name
    # The inertia is 0.3 % of the pressure at these tones: never claimed from this record.
    assert not fit.terms["mass_per_area"].identified
    assert "excitation" in fit.terms["mass_per_area"].note
    if contact:
        assert fit.terms["inverse_area"].identified
        assert 1 / fit.terms["inverse_area"].value == pytest.approx(A, rel=5e-3)
    else:
        assert "inverse_area" not in fit.terms
    assert fit.nrmse < 0.01


@pytest.mark.parametrize("dead_time_s", [0.0, 0.004, 0.013, 0.021])
def test_regulator_from_its_exact_sampled_form_with_noise(dead_time_s: float) -> None:
    dt = 0.01
    rng = np.random.default_rng(2)
    u = 3e4 + np.cumsum(rng.normal(0, 1500, 5000))
    u = np.clip(u, -5e4, 1.2e5)
    truth = dict(lag_s=0.23, gain=0.93, offset_pa=800.0, dead_time_s=dead_time_s)
    p = simulate_regulator(u, 0.0, dt, *truth.values()) + rng.normal(0, 200, u.size)
    fit = fit_regulator(u, np.round(p / 100) * 100, dt)
    assert fit.lag_s.value == pytest.approx(0.23, rel=0.01)
    assert fit.gain.value == pytest.approx(0.93, rel=0.005)
    assert fit.offset_pa.value == pytest.approx(800.0, abs=150.0)
    assert fit.dead_time_s.value == pytest.approx(dead_time_s, abs=1e-3)
    assert fit.lag_s.identified and fit.gain.identified
    assert fit.nrmse < 0.01


def test_without_a_pressure_sensor_the_lag_and_the_ratios_per_gain() -> None:
    """Commands into a regulator of gain g and lag τ_p, the model behind it, no pressure read:
    τ_p is found and every stiffness ratio comes out divided by g."""
    dt, g, lag = 0.01, 1.1, 0.18
    t = np.arange(0, 40, dt)
    u = _smooth_pressure(t)
    p = simulate_regulator(u, float(u[0]), dt, lag, g, 0.0, 0.0)

    def rhs(s: float, X: np.ndarray) -> list[float]:
        k = min(int(s / dt), p.size - 1)
        return [X[1], (A * p[k] - C * X[1] - K0 * X[0] - K2 * X[0] ** 3) / M]

    x0 = (A * p[0]) / K0
    x = solve_ivp(rhs, (0, t[-1]), [x0, 0.0], t_eval=t, method="LSODA", rtol=1e-9, atol=1e-12).y[0]
    fit = fit_without_pressure(dt, u, x, np.zeros_like(x))
    assert fit.lag_s is not None and fit.lag_s.value == pytest.approx(lag, rel=0.03)
    assert fit.terms["stiffness_per_area"].value == pytest.approx(K0 / A / g, rel=0.02)
    assert fit.terms["hardening_per_area"].value == pytest.approx(K2 / A / g, rel=0.03)


def test_identification_wave_stays_inside_the_stroke_and_its_band() -> None:
    design = BellowParams()
    base, top = default_band(design, 100.0)
    assert top == pytest.approx(4 / (2 * np.pi * design.pressure_lag_s))
    assert default_band(design, 10.0)[1] == pytest.approx(0.25 * 10.0)  # a quarter of the rate
    wave = Multisine(base_hz=base, max_hz=top)
    t = np.linspace(0, 3 * wave.period_s, 30_000)
    x, v, _ = wave.motion(t)
    assert x.min() >= 0.0 and x.max() <= wave.high_m * (1 + 1e-9)
    assert x[t > 3.0].min() >= wave.low_m * (1 - 1e-6)
    np.testing.assert_allclose(x[0], 0.0)  # it leaves rest smoothly
    # The five bellows carry independent phases, and the wave repeats every period.
    assert np.corrcoef(x[t > 5, 0], x[t > 5, 1])[0, 1] < 0.5
    later, _, _ = wave.motion(t[t > 5] + wave.period_s)
    np.testing.assert_allclose(later, x[t > 5], atol=1e-12)
    assert np.abs(v).max() == pytest.approx(wave.max_speed_m_s, rel=0.02)
    assert Multisine.from_dict(wave.to_dict()) == wave
