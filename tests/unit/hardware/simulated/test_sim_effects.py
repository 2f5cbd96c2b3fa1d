"""Actuator effects of the simulated rig (EFFECTS.md): each does what it says, against closed forms.

Every closed form below is written from the physics, not from the code: a chamber connected to a
line relaxes as p = p_line + (p0 − p_line) e^{−t/τ}, a held chamber keeps its pressure, a stuck tip
does not move. The rigs use `ideal()` options (no perturbation or noise) and NoObject unless said.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.simulated.actuator import SolenoidBank, ValveOptions
from hardware.simulated.friction import Friction
from hardware.simulated.objects import P_ATM_PA, Balloon
from hardware.simulated.rig import SimulatedRig, SimulationOptions
from loop.closed_loop import LoopSettings
from loop.experiment import run_experiment

IDEAL = SimulationOptions().ideal()
T_S = 0.05  # a 20 Hz control period: 50 substeps of exactly 1 ms
SUP, VAC = 80e3, -20e3


def _rig(**kwargs: object) -> SimulatedRig:
    return SimulatedRig("none", seed=0, options=replace(IDEAL, **kwargs))  # type: ignore[arg-type]


def _valve(model: str, **kwargs: object) -> ValveOptions:
    return ValveOptions(model, supply_pa=SUP, vacuum_pa=VAC, **kwargs)  # type: ignore[arg-type]


def _step(rig: SimulatedRig, u_pa: float) -> np.ndarray:
    rig.command(np.full(5, u_pa))
    rig.advance(T_S)
    return rig.pressure_pa


def test_pwm_period_matches_closed_form() -> None:
    tau = 0.03
    rig = _rig(valve=_valve("pwm", flow_lag_s=tau))
    duty = 0.4  # 20 ms on the pressure line, then 30 ms on the vacuum line
    p_on = SUP * (1 - math.exp(-duty * T_S / tau))
    p_end = VAC + (p_on - VAC) * math.exp(-(1 - duty) * T_S / tau)
    p = _step(rig, VAC + duty * (SUP - VAC))
    np.testing.assert_allclose(p, p_end, rtol=1e-9)


def test_solenoid_per_period_fills_holds_and_exhausts() -> None:
    tau = 0.05
    rig = _rig(valve=_valve("solenoid", flow_lag_s=tau, band_pa=3e3))
    p1 = SUP * (1 - math.exp(-T_S / tau))  # below u − band: fill from the pressure line all period
    np.testing.assert_allclose(_step(rig, 50e3), p1, rtol=1e-9)
    # inside the band the valve holds: the pressure stays (to rounding)
    np.testing.assert_allclose(_step(rig, p1 + 2e3), p1, rtol=1e-12)
    p3 = VAC + (p1 - VAC) * math.exp(-T_S / tau)  # above u + band: exhaust all period
    np.testing.assert_allclose(_step(rig, 0.0), p3, rtol=1e-9)


def test_solenoid_never_leaves_the_line_range() -> None:
    rig = _rig(valve=_valve("solenoid", flow_lag_s=0.01))
    for u in (150e3, 150e3, -80e3, -80e3):
        p = _step(rig, u)
        assert np.all(p <= SUP + 1e-6) and np.all(p >= VAC - 1e-6)
    assert p == pytest.approx(np.full(5, VAC), abs=10.0)  # τ_f ≪ T: settled on the vacuum line


def test_solenoid_on_a_valve_clock_switches_within_the_period() -> None:
    # A 2 ms clock, filling from 0 towards u = 20 kPa at ≤ 1.6 kPa/ms (τ_f = 50 ms): the valve
    # closes within one clock tick of passing u − band, so the period ends near u; switched once
    # per period it fills for the whole period and overshoots.
    tau = 0.05
    clocked = _step(_rig(valve=_valve("solenoid", flow_lag_s=tau, switch_period_s=2e-3)), 20e3)
    per_period = _step(_rig(valve=_valve("solenoid", flow_lag_s=tau)), 20e3)
    assert np.all(np.abs(clocked - 20e3) < 3e3 + 2 * 1.6e3)
    np.testing.assert_allclose(per_period, SUP * (1 - math.exp(-T_S / tau)), rtol=1e-9)


@settings(max_examples=60, deadline=None)
@given(u_pa=st.floats(VAC, SUP), n_sub=st.integers(10, 80))
def test_pwm_targets_are_line_values_with_the_commanded_duty(u_pa: float, n_sub: int) -> None:
    bank = SolenoidBank(_valve("pwm"), 5, -80e3, 150e3)
    h = 1e-3
    bank.new_command(np.full(5, u_pa), np.zeros(5), n_sub * h)
    targets = np.array([bank.target(np.zeros(5), h) for _ in range(n_sub)])
    assert set(np.unique(targets)) <= {SUP, VAC}
    on = np.count_nonzero(targets[:, 0] == SUP)
    assert abs(on - (u_pa - VAC) / (SUP - VAC) * n_sub) <= 0.5 + 1e-9
    # the pulse comes first: once off, the valve stays off for the rest of the period
    assert np.all(np.diff((targets[:, 0] == SUP).astype(int)) <= 0)


def test_pwm_minimum_pulse_is_a_dead_band_at_both_ends() -> None:
    bank = SolenoidBank(_valve("pwm", min_pulse_s=5e-3), 3, -80e3, 150e3)
    u = VAC + np.array([0.05, 0.5, 0.95]) * (SUP - VAC)  # 2.5 ms on, 25 ms on, 2.5 ms off
    np.testing.assert_allclose(bank.duty(u, T_S), [0.0, 0.5, 1.0])


def test_command_latency_delays_the_command_by_whole_substeps() -> None:
    tau = IDEAL.valve.flow_lag_s  # unused by the proportional path; the lag is τ_p = 0.2 s
    assert tau > 0
    rig = _rig(command_latency_s=0.02)
    p = _step(rig, 100e3)
    np.testing.assert_allclose(p, 100e3 * (1 - math.exp(-(T_S - 0.02) / 0.2)), rtol=1e-9)
    p_next = _step(rig, 0.0)  # the old command acts for the first 20 ms of the next period
    p_mid = 100e3 + (p[0] - 100e3) * math.exp(-0.02 / 0.2)
    np.testing.assert_allclose(p_next, p_mid * math.exp(-(T_S - 0.02) / 0.2), rtol=1e-9)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_delay_shifts_readings_by_k_periods(k: int) -> None:
    plain = SimulatedRig("balloon", seed=5)
    late = SimulatedRig("balloon", seed=5, options=SimulationOptions(delay_steps=k))
    got, want = [], []
    for n in range(12):
        u = np.full(5, 60e3 + 5e3 * n)
        for rig in (plain, late):
            rig.command(u)
            rig.advance(T_S)
        want.append(plain.read())
        got.append(late.read())
    for n in range(k, 12):
        np.testing.assert_array_equal(got[n].force_n, want[n - k].force_n)
        np.testing.assert_array_equal(got[n].disp_m, want[n - k].disp_m)
        assert got[n].t_s == want[n - k].t_s


def _rest_position_after(rig: SimulatedRig, u_pa: float, periods: int) -> np.ndarray:
    for _ in range(periods):
        rig.command(np.full(5, u_pa))
        rig.advance(T_S)
    return rig.disp_m


def test_stiction_holds_a_tip_at_rest_below_the_breakaway_force() -> None:
    area = SimulatedRig("none").design.area_m2
    rig = _rig(stiction_n=0.05, coulomb_n=0.03)
    x = _rest_position_after(rig, 0.045 / area, periods=40)  # 45 mN of drive < F_s = 50 mN
    np.testing.assert_array_equal(x, 0.0)
    np.testing.assert_array_equal(rig.vel_m_s, 0.0)


def test_stiction_releases_above_the_breakaway_force_and_stops_in_the_band() -> None:
    rig = _rig(stiction_n=0.05, coulomb_n=0.03)
    d = rig.design
    drive_n = 0.2
    x = _rest_position_after(rig, drive_n / d.area_m2, periods=60)
    free = _rest_position_after(_rig(), drive_n / d.area_m2, periods=60)
    assert np.all(x > 0)
    assert np.all(x < free)  # friction stops it short of the frictionless equilibrium
    net = drive_n - d.stiffness_n_per_m * x - d.hardening_n_per_m3 * x**3
    assert np.all(np.abs(net) <= 0.05 + 1e-9)  # at rest inside the stiction band
    np.testing.assert_array_equal(rig.read().force_n, 0.0)  # friction is not a contact force


def test_friction_options_are_validated_with_the_field_named() -> None:
    with pytest.raises(ValueError, match="coulomb_n"):
        SimulationOptions(coulomb_n=0.2, stiction_n=0.1)
    with pytest.raises(ValueError, match="stiction_n"):
        Friction(coulomb_n=0.2, stiction_n=0.1)
    with pytest.raises(ValueError, match="flow_lag_s"):
        ValveOptions("pwm", flow_lag_s=0.0)
    with pytest.raises(ValueError, match="command_latency_s"):
        SimulationOptions(command_latency_s=-1e-3)


def _readings(options: SimulationOptions, seed: int, obj: str = "gelatin-round") -> np.ndarray:
    rig = SimulatedRig(obj, seed=seed, options=options)
    out = []
    for n in range(40):
        rig.command(np.full(5, 40e3 + 2e3 * n))
        rig.advance(1 / 18)
        r = rig.read()
        out.append(np.concatenate([r.disp_m, r.force_n, r.pressure_pa]))
    return np.array(out)


COMBO = SimulationOptions(
    valve=ValveOptions("solenoid", flow_lag_s=0.15),
    stiction_n=0.02,
    coulomb_n=0.014,
    command_latency_s=0.01,
    delay_steps=1,
)


def test_effects_are_deterministic_with_a_seed() -> None:
    np.testing.assert_array_equal(_readings(COMBO, 3), _readings(COMBO, 3))
    assert not np.array_equal(_readings(COMBO, 3), _readings(COMBO, 4))


@pytest.mark.parametrize("obj", ["none", "gelatin-round", "balloon"])
def test_effects_loop_with_zero_effects_reproduces_the_default_path(obj: str) -> None:
    # A latency below half a substep rounds to none but runs the effects integrator.
    assert SimulationOptions(command_latency_s=1e-5).effects_on
    np.testing.assert_array_equal(
        _readings(SimulationOptions(command_latency_s=1e-5), 2, obj),
        _readings(SimulationOptions(), 2, obj),
    )


def test_balloon_gas_law_residual() -> None:
    b = Balloon()
    x = b.contact_m + np.array([0.0, 2e-3, 5e-3, 8e-3, 11.95e-3])
    dp = b.excess_pressure_pa(x)
    delta = np.clip(x - b.contact_m, 0.0, None)
    pushed = np.sum(math.pi * delta**2 * (3 * b.radius_m - delta) / 3)
    p0 = P_ATM_PA + b.inflation_pa
    c_m = b.compliance_v0_per_p0 * b.volume_m3 / p0
    lhs = (P_ATM_PA + dp) * (b.volume_m3 - pushed + c_m * (dp - b.inflation_pa))
    assert lhs == pytest.approx(p0 * b.volume_m3, rel=1e-12)


def test_balloon_default_mean_force_is_calibrated_to_the_paper() -> None:
    results = run_experiment(
        lambda: SimulatedRig("balloon", seed=1), LoopSettings(duration_s=30.0), "off"
    )
    mean = results["off"].metrics.mean["mean_force_n"]
    assert 0.75 * 0.1971 <= mean <= 1.25 * 0.1971


def _bulge_m3(b: Balloon, y_pa: float) -> float:
    """The membrane's bulge volume V_m(y), written from its definition (two linear branches)."""
    p0 = P_ATM_PA + b.inflation_pa
    c_m = b.compliance_v0_per_p0 * b.volume_m3 / p0
    c_k = b.stiff_compliance_v0_per_p0 * b.volume_m3 / p0
    v_k = b.bulge_limit_v0 * b.volume_m3
    if c_m * y_pa <= v_k:
        return c_m * y_pa
    return v_k + c_k * (y_pa - v_k / c_m)


@pytest.mark.parametrize("knee", [0.3, 0.7, math.inf])
def test_stiffening_balloon_satisfies_the_gas_law_on_both_branches(knee: float) -> None:
    b = Balloon(compliance_v0_per_p0=15.0, bulge_limit_v0=knee, stiff_compliance_v0_per_p0=0.5)
    p0 = P_ATM_PA + b.inflation_pa
    for depth_m in np.linspace(0.0, 11.95e-3, 25):
        x = np.full(5, b.contact_m + depth_m)
        y = b.excess_pressure_pa(x) - b.inflation_pa
        pushed = 5 * math.pi * depth_m**2 * (3 * b.radius_m - depth_m) / 3
        gas = b.volume_m3 - pushed + _bulge_m3(b, y)
        assert (p0 + y) * gas == pytest.approx(p0 * b.volume_m3, rel=1e-10)


def test_stiffening_balloon_is_continuous_and_stiffer_past_the_knee() -> None:
    soft = Balloon(compliance_v0_per_p0=15.0)
    stiff = replace(soft, bulge_limit_v0=0.7, stiff_compliance_v0_per_p0=1.0)
    depth = np.linspace(0.0, 11.95e-3, 2001)
    dp = np.array([stiff.excess_pressure_pa(np.full(5, stiff.contact_m + d)) for d in depth])
    ref = np.array([soft.excess_pressure_pa(np.full(5, soft.contact_m + d)) for d in depth])
    assert np.max(np.abs(np.diff(dp))) < 300.0  # no jump at the knee (steps of 6 µm)
    below = ref < soft.inflation_pa + 0.7 * P_ATM_PA / 15.0
    np.testing.assert_allclose(dp[below], ref[below], rtol=1e-12)  # linear membrane there
    assert dp[-1] > 1.5 * ref[-1]
