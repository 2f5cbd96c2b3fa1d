"""The FT-SDRE controller: stability check at the real rate, baseline agreement, saturation."""

from __future__ import annotations

import numpy as np
import pytest

from controller.ftsdre_reference import solve_each
from controller.params import BellowParams, SdreWeights
from controller.sdc import C_OUT, input_matrix
from controller.tracking import ControllerConfig, FtSdreController, UnstableDesignError


def test_default_design_is_stable_at_18_hz():
    ctrl = FtSdreController(ControllerConfig(rate_hz=18.0))
    assert ctrl.stability is not None
    assert ctrl.stability.spectral_radius < 1.0


def test_ten_times_the_position_weight_is_refused_at_18_hz():
    weights = SdreWeights().scaled(10.0)
    with pytest.raises(UnstableDesignError) as err:
        FtSdreController(ControllerConfig(rate_hz=18.0, weights=weights))
    message = str(err.value)
    assert "18 Hz" in message and "Q[0,0]" in message and "spectral radius" in message


def test_a_faster_rate_accepts_the_higher_weight():
    FtSdreController(ControllerConfig(rate_hz=100.0, weights=SdreWeights().scaled(10.0)))


def test_batched_step_equals_scipy_baseline_step():
    cfg = ControllerConfig(rate_hz=18.0)
    fast = FtSdreController(cfg)
    weights = cfg.weights
    B = input_matrix(cfg.bellow)

    def baseline(A, z, w, tau):
        return solve_each(A, B, C_OUT, weights.Q, weights.R, weights.terminal, z, w, tau)

    slow = FtSdreController(cfg, solver=baseline)
    rng = np.random.default_rng(4)
    for k in range(20):
        disp = rng.uniform(0, 20e-3, 5)
        force = rng.uniform(0, 0.5, 5)
        ref = rng.uniform(0, 20e-3, 5)
        vel = rng.normal(0, 5e-3, 5)
        press = rng.uniform(0, 8e4, 5)
        t = k / 18.0
        u_fast = fast.step(t, disp, force, ref, vel, press)
        u_slow = slow.step(t, disp, force, ref, vel, press)
        np.testing.assert_allclose(u_fast, u_slow, rtol=1e-7, atol=1e-6)


def test_command_is_saturated():
    b = BellowParams()
    ctrl = FtSdreController(ControllerConfig())
    u = ctrl.step(1.0, np.zeros(5), np.zeros(5), np.full(5, 0.2), np.zeros(5), np.zeros(5))
    assert np.all(u == b.pressure_max_pa)
    u = ctrl.step(1.1, np.full(5, 0.03), np.zeros(5), np.full(5, -0.2), np.zeros(5), np.zeros(5))
    assert np.all(u == b.pressure_min_pa)


@pytest.mark.parametrize(
    ("horizon", "t", "expected"),
    [
        ("cycle", 0.0, 10.0),
        ("cycle", 12.5, 7.5),
        ("run", 20.0, 40.0),
        ("run", 70.0, 0.0),
        ("receding", 33.0, 1.0),
    ],
)
def test_time_to_go(horizon, t, expected):
    cfg = ControllerConfig(
        weights=SdreWeights(horizon=horizon), cycle_period_s=10.0, run_duration_s=60.0
    )
    ctrl = FtSdreController(cfg)
    assert ctrl.time_to_go(t) == pytest.approx(expected)
