"""The two FT-SDRE laws: design checks at the real rate, baseline agreement, saturation, and the
identity that makes the offset-free law the paper's law with the input penalised as u − u_eq."""

from __future__ import annotations

import numpy as np
import pytest

from controller.evaluation.loop_check import check_loop
from controller.laws.design import ControllerConfig, UnstableDesignError
from controller.laws.ftsdre import FiniteHorizonProblem
from controller.laws.ftsdre_reference import solve_each
from controller.laws.reference import ReferencePoint
from controller.laws.tracking import make_controller
from controller.model.params import BellowParams, SdreWeights, default_weights
from controller.model.sdc import C_OUT, disturbance_matrix, input_matrix, state_matrix

LAWS = ("offset-free", "paper")


@pytest.mark.parametrize("law", LAWS)
def test_default_design_is_stable_at_18_hz(law: str) -> None:
    report = check_loop(ControllerConfig(rate_hz=18.0, law=law))
    assert report.stable and report.spectral_radius < 0.95


def test_ten_times_the_paper_position_weight_is_refused_at_18_hz() -> None:
    weights = SdreWeights().scaled(10.0)
    with pytest.raises(UnstableDesignError) as err:
        make_controller(ControllerConfig(rate_hz=18.0, weights=weights, law="paper"))
    message = str(err.value)
    assert "18 Hz" in message and "Q[0,0]" in message and "spectral radius" in message


def test_an_aggressive_offset_free_design_is_refused_and_a_faster_rate_accepts_it() -> None:
    weights = default_weights("offset-free").scaled(100.0)
    with pytest.raises(UnstableDesignError, match="offset-free law is unstable at 18 Hz"):
        make_controller(ControllerConfig(rate_hz=18.0, weights=weights))
    make_controller(ControllerConfig(rate_hz=100.0, weights=weights))


def test_the_paper_law_with_one_period_of_delay_is_refused_and_offset_free_is_not() -> None:
    with pytest.raises(UnstableDesignError, match=r"55\.6 ms"):
        make_controller(ControllerConfig(rate_hz=18.0, law="paper", delay_s=1 / 18))
    make_controller(ControllerConfig(rate_hz=18.0, delay_s=1 / 18))


def _random_inputs(rng: np.random.Generator) -> tuple:
    disp = rng.uniform(0, 20e-3, 5)
    force = rng.uniform(0, 0.5, 5)
    now = ReferencePoint(rng.uniform(0, 20e-3, 5), rng.normal(0, 5e-3, 5), rng.normal(0, 1e-2, 5))
    nxt = ReferencePoint(now.disp_m + 1e-4, now.vel_m_s, now.acc_m_s2)
    return disp, force, now, nxt, rng.uniform(0, 8e4, 5)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("horizon", ["receding", "cycle"])
def test_batched_step_equals_scipy_baseline_step(law: str, horizon: str) -> None:
    """The cycle horizon solves every step in closed form: equal to 1e-7. The offset-free law's
    receding horizon interpolates P from a table (riccati_table, tested to 1e-5 on its own)."""
    cfg = ControllerConfig(rate_hz=18.0, law=law)
    w = cfg.weights
    B = input_matrix(cfg.bellow)

    def baseline(A, z, wd, tau):
        return solve_each(A, B, C_OUT, w.Q, w.R, w.terminal, z, wd, tau)

    # The baseline knows no terminal pressure weight: compare with it switched off.
    plain = ControllerConfig(
        rate_hz=18.0,
        law=law,
        weights=SdreWeights(Q=w.Q, R=w.R, terminal_pressure_weight=0.0, horizon=horizon),
    )
    tabulated = law == "offset-free" and horizon == "receding"
    fast = make_controller(plain)
    slow = make_controller(plain, solver=baseline)
    rng = np.random.default_rng(4)
    for k in range(20):
        disp, force, now, nxt, press = _random_inputs(rng)
        u_fast = fast.step(k, disp, force, now, nxt, press)
        u_slow = slow.step(k, disp, force, now, nxt, press)
        np.testing.assert_allclose(u_fast, u_slow, rtol=1e-5 if tabulated else 1e-7, atol=1e-6)


@pytest.mark.parametrize("law", LAWS)
def test_command_is_saturated(law: str) -> None:
    b = BellowParams()
    ctrl = make_controller(ControllerConfig(law=law))
    far = ReferencePoint.at_rest(np.full(5, 0.2))
    u = ctrl.step(1, np.zeros(5), np.zeros(5), far, far, np.zeros(5))
    assert np.all(u == b.pressure_max_pa)
    back = ReferencePoint.at_rest(np.full(5, -0.2))
    for k in range(2, 40):  # the offset-free estimate needs a few readings to believe 30 mm
        u = ctrl.step(k, np.full(5, 0.03), np.zeros(5), back, back, np.zeros(5))
    assert np.all(u == b.pressure_min_pa)


def test_deviation_law_is_the_paper_law_with_the_input_penalised_from_u_eq() -> None:
    """For a reference at rest, g(τ) with w' = w + B u_eq equals P(τ) X_ref: u − u_eq = −K δX."""
    b = BellowParams()
    w = SdreWeights()
    S_x = np.diag([0.0, 0.0, 3e-9])
    problem = FiniteHorizonProblem(input_matrix(b), C_OUT, w.Q, w.R, w.terminal, S_x)
    x_r = np.array([0.0, 5e-3, 12e-3, 20e-3])
    force = np.array([0.0, 0.1, 0.3, 0.05])
    p_eq = (b.stiffness_at(x_r) * x_r + force) / b.area_m2
    X_ref = np.stack([x_r, np.zeros(4), p_eq], axis=1)
    A = state_matrix(b, x_r)
    w_force = disturbance_matrix(b)[:, 0] * force[:, None]
    w_total = w_force + input_matrix(b)[:, 0] * p_eq[:, None]  # w' = B_d F + B u_eq
    for tau in (0.0, 0.05, 0.7, 5.0):
        taus = np.full(4, tau)
        P, g, _ = problem.solve(A, X_ref[:, :2], w_total, taus, X_ref)
        np.testing.assert_allclose(g, (P @ X_ref[:, :, None])[:, :, 0], rtol=1e-8, atol=1e-6)


def test_paper_law_never_commands_zero_at_the_end_of_a_cycle() -> None:
    """The terminal pressure weight: as τ → 0 the command tends to the holding pressure."""
    cfg = ControllerConfig(law="paper", weights=SdreWeights(horizon="cycle"))
    ctrl = make_controller(cfg)
    steps = round(cfg.cycle_period_s * cfg.rate_hz)
    x = np.full(5, 15e-3)
    ref = ReferencePoint.at_rest(x)
    p_hold = cfg.bellow.stiffness_at(x) * x / cfg.bellow.area_m2
    u = [ctrl.step(k, x, np.zeros(5), ref, ref, p_hold) for k in range(steps)]
    assert np.min(u) > 0.5 * p_hold[0]


@pytest.mark.parametrize("law", LAWS)
def test_a_model_per_bellow_equals_one_controller_per_bellow(law: str) -> None:
    """A rig profile's five models in one batched controller act exactly as five controllers,
    one per bellow, each designed for its own bellow (regulator gain and offset included)."""
    from dataclasses import replace

    base = BellowParams(travel_max_m=31.2e-3)
    models = tuple(
        replace(
            base,
            stiffness_n_per_m=60.0 * s,
            area_m2=3.318e-5 / s,
            pressure_lag_s=0.2 * s,
            regulator_gain=s,
            regulator_offset_pa=500.0 * (s - 1),
        )
        # The paper law is unstable at 18 Hz for the faster, softer ones: a milder spread.
        for s in ((0.8, 0.9, 1.0, 1.1, 1.25) if law == "offset-free" else (0.96, 1.0, 1.04) * 2)[:5]
    )
    batched = make_controller(ControllerConfig(bellow=base, model=models, law=law))
    single = [
        make_controller(ControllerConfig(bellow=m, n_bellows=1, law=law, start_s=(0.0,)))
        for m in models
    ]
    rng = np.random.default_rng(9)
    for k in range(15):
        disp, force, now, nxt, press = _random_inputs(rng)
        u = batched.step(k, disp, force, now, nxt, press)
        for i, ctrl in enumerate(single):
            one = lambda a, i=i: a[i : i + 1]  # noqa: E731
            ref_now = ReferencePoint(one(now.disp_m), one(now.vel_m_s), one(now.acc_m_s2))
            ref_next = ReferencePoint(one(nxt.disp_m), one(nxt.vel_m_s), one(nxt.acc_m_s2))
            u_i = ctrl.step(k, one(disp), one(force), ref_now, ref_next, one(press))
            np.testing.assert_allclose(u[i], u_i[0], rtol=1e-9, atol=1e-6)
