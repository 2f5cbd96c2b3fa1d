"""Admittance filter: exactness of the ZOH, designed dynamics, vectorisation, gain ramps."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from controller.laws.admittance import AdmittanceFilter, AdmittanceGains, zoh_matrices
from controller.laws.admittance_bank import AdmittanceBank

DT_S = 1.0 / 18.0  # the paper's control rate


def _run(
    filt: AdmittanceFilter, forces: NDArray[np.float64], x_d: NDArray[np.float64] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Step through forces (K, n); return x_r and ẋ_r (K, n) for x_d = ẋ_d = 0 unless given."""
    x_d = np.zeros_like(forces) if x_d is None else x_d
    out = [filt.step(f, xd, np.zeros_like(xd)) for f, xd in zip(forces, x_d, strict=True)]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def test_defaults_match_design_guide() -> None:
    gains = AdmittanceGains()
    assert gains.omega_rad_s == pytest.approx(10.0, rel=1e-12)
    assert gains.zeta == pytest.approx(0.7, rel=1e-12)


@pytest.mark.parametrize(
    ("gains", "force_n"),
    [
        (AdmittanceGains(), 0.0),
        (AdmittanceGains(force_setpoint_n=0.5), 0.4999),  # below F_d, dead zone on
    ],
)
def test_no_force_leaves_reference_bitwise_untouched(
    gains: AdmittanceGains, force_n: float
) -> None:
    filt = AdmittanceFilter(gains, DT_S)
    t = np.arange(200) * DT_S
    phase = 2 * np.pi * 0.1 * t[:, None] - np.linspace(0, 2, 5)
    x_d = 10e-3 * (1 - np.cos(phase))
    xdot_d = 10e-3 * 2 * np.pi * 0.1 * np.sin(phase)
    for k in range(t.size):
        x_r, xdot_r = filt.step(np.full(5, force_n), x_d[k], xdot_d[k])
        assert np.array_equal(x_r, x_d[k])
        assert np.array_equal(xdot_r, xdot_d[k])
    assert np.array_equal(filt.state, np.zeros((5, 2)))


def test_force_below_setpoint_without_dead_zone_pulls_forward() -> None:
    gains = AdmittanceGains(force_setpoint_n=0.5, dead_zone=False)
    filt = AdmittanceFilter(gains, DT_S)
    _run(filt, np.full((400, 5), 0.2))
    np.testing.assert_allclose(filt.state[:, 0], (0.5 - 0.2) / 1000.0, rtol=1e-9)


@pytest.mark.parametrize("force_setpoint_n", [0.0, 0.3])
def test_constant_force_settles_at_quasi_static_retreat(force_setpoint_n: float) -> None:
    gains = AdmittanceGains(force_setpoint_n=force_setpoint_n)
    filt = AdmittanceFilter(gains, DT_S)
    force = np.array([0.1, 0.5, 1.0, 2.0, 0.0])
    _run(filt, np.tile(force, (400, 1)))  # 22 s ≫ 1/(ζω) = 0.14 s
    expected = -np.maximum(force - force_setpoint_n, 0.0) / gains.stiffness_n_per_m
    np.testing.assert_allclose(filt.state[:, 0], expected, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(filt.state[:, 1], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "gains",
    [
        AdmittanceGains(),
        AdmittanceGains(mass_kg=2.0, damping_n_s_per_m=20.0, stiffness_n_per_m=800.0),
    ],
)
def test_step_response_is_the_analytic_second_order_response(gains: AdmittanceGains) -> None:
    """e(t) = −(F/K)[1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t)], exact at sample instants.

    The force read at sample k is held over the period that ends there, so a force read from
    sample 0 on has acted for (k + 1) periods at sample k.
    """
    force_n, dt_s = 1.5, 1e-3
    filt = AdmittanceFilter(gains, dt_s, n_bellows=1)
    x_r, xdot_r = _run(filt, np.full((3000, 1), force_n))
    t = (np.arange(3000) + 1) * dt_s
    w, z = gains.omega_rad_s, gains.zeta
    wd = w * math.sqrt(1 - z * z)
    envelope = np.exp(-z * w * t)
    e = -(force_n / gains.stiffness_n_per_m) * (
        1 - envelope * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    )
    edot = (
        -(force_n / gains.stiffness_n_per_m)
        * envelope
        * (w / math.sqrt(1 - z * z))
        * np.sin(wd * t)
    )
    np.testing.assert_allclose(x_r[:, 0], e, rtol=0, atol=1e-12 * force_n / gains.stiffness_n_per_m)
    np.testing.assert_allclose(xdot_r[:, 0], edot, rtol=0, atol=1e-10 * force_n)

    # The designed ω and ζ, recovered from the overshoot and the time of the first peak.
    final = -force_n / gains.stiffness_n_per_m
    k_peak = int(np.argmin(x_r[:, 0]))
    overshoot = x_r[k_peak, 0] / final - 1.0
    zeta_fit = -math.log(overshoot) / math.sqrt(math.pi**2 + math.log(overshoot) ** 2)
    omega_fit = math.pi / (t[k_peak] * math.sqrt(1 - zeta_fit**2))
    assert zeta_fit == pytest.approx(z, rel=1e-3)
    assert omega_fit == pytest.approx(w, rel=5e-3)


def test_zoh_matches_continuous_solution_with_piecewise_constant_force() -> None:
    gains = AdmittanceGains(mass_kg=3.0, damping_n_s_per_m=50.0, stiffness_n_per_m=900.0)
    rng = np.random.default_rng(7)
    forces = rng.uniform(-0.5, 3.0, size=(60, 1))
    filt = AdmittanceFilter(gains, DT_S, n_bellows=1)
    x_r, xdot_r = _run(filt, forces)
    M, D, K = gains.mass_kg, gains.damping_n_s_per_m, gains.stiffness_n_per_m
    state = np.zeros(2)
    for k, force in enumerate(forces[:, 0]):
        u = -max(force, 0.0)
        sol = solve_ivp(
            lambda _t, s, u=u: [s[1], (u - D * s[1] - K * s[0]) / M],
            (0.0, DT_S),
            state,
            method="DOP853",
            rtol=1e-12,
            atol=1e-15,
        )
        state = sol.y[:, -1]
        # Sample k answers the force read at k, held over the period that ended there.
        np.testing.assert_allclose([x_r[k, 0], xdot_r[k, 0]], state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(filt.state[0], state, rtol=0, atol=1e-12)


def test_zoh_matrices_against_closed_form_free_response() -> None:
    """Φ of a critically damped system: e^{−ωt}[[1 + ωt, t], [−ω²t, 1 − ωt]]."""
    gains = AdmittanceGains(
        mass_kg=4.0, damping_n_s_per_m=2 * math.sqrt(400.0 * 4.0), stiffness_n_per_m=400.0
    )
    w, t = gains.omega_rad_s, 0.037
    Phi, Gamma = zoh_matrices(gains, t)
    expected = math.exp(-w * t) * np.array([[1 + w * t, t], [-(w**2) * t, 1 - w * t]])
    np.testing.assert_allclose(Phi, expected, rtol=1e-12)
    # Γ is the response to a unit input: K · Γ[0] = 1 − Φ[0, 0] (steady state 1/K).
    assert gains.stiffness_n_per_m * Gamma[0] == pytest.approx(1 - Phi[0, 0], rel=1e-12)


def test_five_bellows_equal_five_scalar_filters() -> None:
    gains = AdmittanceGains(force_setpoint_n=0.1)
    rng = np.random.default_rng(3)
    forces = rng.uniform(0.0, 2.0, size=(150, 5)) * np.array([0.0, 0.5, 1.0, 1.5, 2.0])
    x_d = rng.uniform(0.0, 20e-3, size=(150, 5))
    x_r, xdot_r = _run(AdmittanceFilter(gains, DT_S), forces, x_d)
    for i in range(5):
        single = AdmittanceFilter(gains, DT_S, n_bellows=1)
        xs, vs = _run(single, forces[:, i : i + 1], x_d[:, i : i + 1])
        np.testing.assert_allclose(x_r[:, i], xs[:, 0], rtol=1e-14, atol=1e-18)
        np.testing.assert_allclose(xdot_r[:, i], vs[:, 0], rtol=1e-14, atol=1e-18)


def test_scalar_inputs_broadcast_and_bad_shapes_are_refused() -> None:
    filt = AdmittanceFilter(AdmittanceGains(), DT_S)
    x_r, _ = filt.step(1.0, 0.01, 0.0)
    assert x_r.shape == (5,)
    with pytest.raises(ValueError, match="force_n"):
        filt.step(np.ones(4), np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match="x_d_m"):
        filt.step(np.ones(5), np.zeros((5, 1)), np.zeros(5))
    before = filt.state
    with pytest.raises(ValueError, match="finite"):
        filt.step(np.array([1.0, np.nan, 0, 0, 0]), np.zeros(5), np.zeros(5))
    assert np.array_equal(filt.state, before)


def test_reset_zeroes_state() -> None:
    filt = AdmittanceFilter(AdmittanceGains(), DT_S)
    _run(filt, np.ones((20, 5)))
    assert np.abs(filt.state).max() > 0
    filt.reset()
    assert np.array_equal(filt.state, np.zeros((5, 2)))
    x_r, _ = filt.step(np.zeros(5), np.full(5, 0.01), np.zeros(5))
    assert np.array_equal(x_r, np.full(5, 0.01))


def _field_values(g: AdmittanceGains) -> NDArray[np.float64]:
    return np.array([g.mass_kg, g.damping_n_s_per_m, g.stiffness_n_per_m, g.force_setpoint_n])


def test_gain_ramp_is_linear_monotone_and_ends_on_target() -> None:
    old = AdmittanceGains()
    new = AdmittanceGains(
        mass_kg=5.0, damping_n_s_per_m=200.0, stiffness_n_per_m=400.0, force_setpoint_n=0.2
    )
    dt_s, ramp_s = 0.01, 0.5
    filt = AdmittanceFilter(old, dt_s, ramp_s=ramp_s)
    filt.set_gains(new)
    assert filt.target_gains == new and filt.gains == old and filt.ramping
    history = [_field_values(filt.gains)]
    for _ in range(80):
        filt.step(np.ones(5), np.zeros(5), np.zeros(5))
        history.append(_field_values(filt.gains))
    values = np.array(history)
    steps = round(ramp_s / dt_s)
    alpha = np.minimum(np.arange(values.shape[0]) / steps, 1.0)
    expected = _field_values(old) + alpha[:, None] * (_field_values(new) - _field_values(old))
    np.testing.assert_allclose(values, expected, rtol=1e-12)
    sign = np.sign(_field_values(new) - _field_values(old))
    assert (np.diff(values, axis=0) * sign >= 0).all()
    assert (values[steps - 1] != _field_values(new)).all()  # not there before ramp_s
    assert filt.gains == new and not filt.ramping


def test_filter_after_ramp_behaves_like_target_gains() -> None:
    """Once the ramp is over, Φ and Γ are exactly those of the target gains."""
    old, new = AdmittanceGains(), AdmittanceGains(stiffness_n_per_m=500.0, damping_n_s_per_m=99.0)
    filt = AdmittanceFilter(old, DT_S, n_bellows=1, ramp_s=1.0)
    filt.set_gains(new)
    _run(filt, np.full((18, 1), 0.7))
    state = filt.state
    Phi, Gamma = zoh_matrices(new, DT_S)
    filt.step(np.array([0.3]), np.zeros(1), np.zeros(1))
    np.testing.assert_allclose(filt.state[0], Phi @ state[0] - 0.3 * Gamma, rtol=1e-14)


def test_gain_change_does_not_jump_the_reference() -> None:
    """Halving K_a under a steady 1 N doubles the retreat: ramped, x_r moves evenly."""
    force = np.ones((1, 5))
    dt_s, ramp_s = 0.01, 1.0

    def increments(ramp: float) -> NDArray[np.float64]:
        filt = AdmittanceFilter(AdmittanceGains(), dt_s, ramp_s=ramp_s)
        before, _ = _run(filt, np.repeat(force, 300, axis=0))
        filt.set_gains(AdmittanceGains(stiffness_n_per_m=500.0), ramp_s=ramp)
        after, _ = _run(filt, np.repeat(force, 400, axis=0))
        x_r = np.concatenate([before, after])[:, 0]
        assert x_r[-1] == pytest.approx(-1.0 / 500.0, rel=1e-6)
        return np.abs(np.diff(x_r))[295:]

    ramped, stepped = increments(ramp_s), increments(0.0)
    total = 1.0 / 500.0 - 1.0 / 1000.0
    # ramped[:4] come before the set_gains call (settled: no motion); ramped[4] = x_r[300] −
    # x_r[299] spans it and is one ramp step, like those after it.
    assert ramped[:4].max() < 1e-12
    # The retreat is spread over the ramp: no step moves more than twice the even share.
    assert ramped.max() < 2.0 * total * dt_s / ramp_s
    assert stepped.max() > 2.0 * ramped.max()


def test_gain_change_mid_ramp_starts_from_current_gains() -> None:
    filt = AdmittanceFilter(AdmittanceGains(), 0.01, ramp_s=1.0)
    filt.set_gains(AdmittanceGains(stiffness_n_per_m=2000.0))
    for _ in range(50):
        filt.step(np.zeros(5), np.zeros(5), np.zeros(5))
    mid = filt.gains
    assert mid.stiffness_n_per_m == pytest.approx(1500.0)
    filt.set_gains(AdmittanceGains(stiffness_n_per_m=1000.0), ramp_s=0.1)
    assert filt.gains == mid
    filt.step(np.zeros(5), np.zeros(5), np.zeros(5))
    assert filt.gains.stiffness_n_per_m == pytest.approx(1450.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mass_kg": -1.0}, "mass_kg"),
        ({"mass_kg": 0.0}, "mass_kg"),
        ({"damping_n_s_per_m": -0.1}, "damping_n_s_per_m"),
        ({"stiffness_n_per_m": 0.0}, "stiffness_n_per_m"),
        ({"stiffness_n_per_m": math.inf}, "stiffness_n_per_m"),
        ({"mass_kg": math.nan}, "mass_kg"),
        ({"force_setpoint_n": math.nan}, "force_setpoint_n"),
    ],
)
def test_gain_validation_names_the_field(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        AdmittanceGains(**kwargs)


def test_gains_must_be_below_nyquist() -> None:
    stiff = AdmittanceGains(mass_kg=1.0, stiffness_n_per_m=4000.0)  # ω = 63 rad/s > π·18
    stiff.validate_for_rate(100.0)
    with pytest.raises(ValueError, match="Nyquist"):
        stiff.validate_for_rate(18.0)
    with pytest.raises(ValueError, match="Nyquist"):
        AdmittanceFilter(stiff, DT_S)
    filt = AdmittanceFilter(AdmittanceGains(), DT_S)
    with pytest.raises(ValueError, match="Nyquist"):
        filt.set_gains(stiff)
    assert filt.target_gains == AdmittanceGains()  # a refused change leaves the filter alone


def test_a_law_that_is_off_is_checked_against_nyquist_when_turned_on() -> None:
    """A study's baseline runs admittance off: its gains never reach x_r, so they are not
    refused; turning the law on checks them."""
    stiff = AdmittanceGains(mass_kg=1.0, stiffness_n_per_m=4000.0)  # ω = 63 rad/s > π·18
    off = AdmittanceFilter(stiff, DT_S, enabled=False)
    with pytest.raises(ValueError, match="Nyquist"):
        off.set_enabled(True)
    assert not off.enabled
    AdmittanceBank([stiff], [False], DT_S)
    with pytest.raises(ValueError, match="Nyquist"):
        AdmittanceBank([stiff], [True], DT_S)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"dt_s": 0.0}, "dt_s"), ({"n_bellows": 0}, "n_bellows"), ({"ramp_s": -1.0}, "ramp_s")],
)
def test_filter_validation_names_the_argument(kwargs: dict[str, float], field: str) -> None:
    args: dict[str, float] = {"dt_s": DT_S, **kwargs}
    with pytest.raises(ValueError, match=field):
        AdmittanceFilter(AdmittanceGains(), **args)  # type: ignore[arg-type]
