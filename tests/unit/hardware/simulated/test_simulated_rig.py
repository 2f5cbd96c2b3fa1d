"""The simulated rig: deterministic physics that agree with an independent integration."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controller.model.params import BellowParams
from hardware.rig import Rig
from hardware.simulated.objects import Balloon, make_object
from hardware.simulated.rig import SimulatedRig, SimulationOptions

IDEAL = SimulationOptions().ideal()


def test_is_a_rig_and_is_deterministic():
    runs = []
    for _ in range(2):
        rig = SimulatedRig("gelatin-round", seed=5)
        assert isinstance(rig, Rig)
        for k in range(30):
            rig.command(np.full(5, 6e4 * np.sin(k / 5.0) ** 2))
            rig.advance(1 / 18)
        runs.append(rig.read())
    np.testing.assert_array_equal(runs[0].disp_m, runs[1].disp_m)
    np.testing.assert_array_equal(runs[0].force_n, runs[1].force_n)
    other = SimulatedRig("gelatin-round", seed=6)
    assert not np.array_equal(other.mass_kg, SimulatedRig("gelatin-round", seed=5).mass_kg)


def test_says_it_is_simulated_and_has_no_port():
    # Found by a user's trial (issue 20): the port field held the object's name.
    info = SimulatedRig("gelatin-round", seed=5).info
    assert (info.kind, info.n_bellows, info.port) == ("simulated", 5, None)


def test_never_sleeps(monkeypatch):
    def no_sleep(_s):
        raise AssertionError("the simulated rig must not sleep")

    monkeypatch.setattr(time, "sleep", no_sleep)
    rig = SimulatedRig()
    rig.command(np.full(5, 5e4))
    rig.advance(10.0)
    assert rig.read().t_s == pytest.approx(10.0)


def test_parameters_are_perturbed_by_a_few_percent():
    rig = SimulatedRig(seed=2)
    d = BellowParams()
    rel = np.abs(rig.stiffness_n_per_m / d.stiffness_n_per_m - 1)
    assert rel.max() <= 0.03 and rel.max() > 0.0
    ideal = SimulatedRig(seed=2, options=IDEAL)
    np.testing.assert_array_equal(ideal.area_m2, np.full(5, d.area_m2))


def test_static_equilibrium_of_the_nonlinear_spring():
    """With p held, the tip settles where A_b p = k0 x + k2 x³."""
    rig = SimulatedRig(options=IDEAL)
    p = 4e4
    rig.command(np.full(5, p))
    rig.advance(5.0)
    d = BellowParams()
    x = rig.disp_m
    residual = d.area_m2 * p - d.stiffness_n_per_m * x - d.hardening_n_per_m3 * x**3
    assert np.abs(residual).max() < 1e-6
    assert x.min() > 10e-3


def test_plant_matches_an_independent_ode_solution():
    """Substeps of exact ZOH + held nonlinear forces vs RK45 on the model with contact."""
    obj = make_object("gelatin-round")
    rig = SimulatedRig(obj, options=IDEAL)
    d = BellowParams()
    commands = [9e4, 2e4, 1.2e5, 0.0]

    def rhs(_t, y, u):
        x, v, p = y
        xs = np.full(5, x)
        force = obj.force(xs, np.full(5, v))[0]
        acc = (
            d.area_m2 * p
            - d.damping_n_s_per_m * v
            - d.stiffness_n_per_m * x
            - d.hardening_n_per_m3 * x**3
            - force
        ) / d.mass_kg
        return [v, acc, (u - p) / d.pressure_lag_s]

    y = [0.0, 0.0, 0.0]
    for u in commands:
        rig.command(np.full(5, u))
        rig.advance(0.5)
        sol = solve_ivp(rhs, (0, 0.5), y, args=(u,), rtol=1e-9, atol=1e-12, max_step=1e-3)
        y = sol.y[:, -1]
        assert rig.disp_m[0] == pytest.approx(y[0], abs=20e-6)
        assert rig.pressure_pa[0] == pytest.approx(y[2], rel=1e-9, abs=1e-6)


def test_noise_quantisation_and_delay():
    opts = SimulationOptions(perturbation=0.0, delay_steps=2)
    rig = SimulatedRig(options=opts)
    first = rig.read()
    rig.command(np.full(5, 8e4))
    rig.advance(0.1)
    rig.advance(0.1)
    assert rig.read().t_s == first.t_s == 0.0  # two periods late
    rig.advance(0.1)
    late = rig.read()
    assert late.t_s == pytest.approx(0.1)
    lsb = opts.disp_lsb_m
    np.testing.assert_allclose(late.disp_m / lsb, np.round(late.disp_m / lsb), atol=1e-6)
    assert np.all(rig.read().force_n >= 0)


def test_vent_drops_pressure_at_once():
    rig = SimulatedRig(options=IDEAL)
    rig.command(np.full(5, 1e5))
    rig.advance(1.0)
    rig.vent()
    assert np.all(rig.pressure_pa == 0)
    rig.advance(1.0)
    assert np.abs(rig.disp_m).max() < 1e-4
    rig.close()
    rig.close()


def test_balloon_couples_the_bellows_through_its_air():
    balloon = Balloon()
    x = np.full(5, balloon.contact_m + 1e-3)
    alone = balloon.force(x, np.zeros(5))
    x[1:] += 4e-3
    together = balloon.force(x, np.zeros(5))
    assert together[0] > alone[0]  # bellow 0 has not moved but feels the others' push
    assert alone[0] > 0.9 * balloon.inflation_pa * min(2 * np.pi * balloon.radius_m * 1e-3, 3.3e-5)


def test_balloon_gas_law_holds():
    balloon = Balloon(compliance_v0_per_p0=3.0)
    x = np.full(5, balloon.contact_m + 5e-3)
    dp = balloon.excess_pressure_pa(x)
    R, delta = balloon.radius_m, 5e-3
    pushed = 5 * np.pi * delta**2 * (3 * R - delta) / 3
    p0 = 101_325.0 + balloon.inflation_pa
    c_m = 3.0 * balloon.volume_m3 / p0
    y = dp - balloon.inflation_pa
    lhs = (p0 + y) * (balloon.volume_m3 - pushed + c_m * y)
    assert lhs == pytest.approx(p0 * balloon.volume_m3, rel=1e-12)


def test_balloon_hysteresis_pushes_harder_while_loading():
    balloon = Balloon()
    x = np.full(5, balloon.contact_m + 4e-3)
    loading = balloon.force(x, np.full(5, 5e-3))
    unloading = balloon.force(x, np.full(5, -5e-3))
    assert np.all(loading > unloading)


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="substep_s"):
        SimulationOptions(substep_s=2e-3)
    with pytest.raises(ValueError, match="object must be one of"):
        SimulatedRig("jelly")


def test_three_phase_force_is_np_interp_of_its_table():
    """The contact force calls the compiled interpolation behind np.interp directly (its
    wrapper cost more than the work): the same numbers, below, inside and beyond the table,
    and a table left writeable (np.interp copies a read-only one at every call)."""
    obj = make_object("gelatin-round")
    disp_m = np.array([-1e-3, 14.75e-3, 15.3e-3, 19.123456e-3, 60e-3])
    expected = np.interp(disp_m - obj.contact_m, obj._grid_m, obj._table_n, left=0.0)
    np.testing.assert_array_equal(obj.force(disp_m, np.zeros(5)), expected)
    assert expected[0] == 0.0 and expected[2] > 0.0
    assert obj._table_n.flags.writeable and obj._grid_m.flags.writeable
