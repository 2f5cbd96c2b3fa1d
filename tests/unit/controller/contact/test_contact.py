"""Three-phase contact model (controller.contact.model) against model.md section 3.

References are re-derived here from model.md's formulas, never taken from the module under test.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.special import expit

import controller.contact.model as contact
from controller.contact.model import (
    GELATIN_IRREGULAR,
    GELATIN_ROUND,
    ThreePhaseParams,
    blend_weights,
    force_piecewise,
    force_smooth,
    gw_force,
    hertz_force,
    power_force,
    stiffness_smooth,
)

PRESETS = pytest.mark.parametrize(
    "p", [GELATIN_IRREGULAR, GELATIN_ROUND], ids=["irregular", "round"]
)


def literal_blend(p: ThreePhaseParams, d: np.ndarray) -> np.ndarray:
    """model.md's blend as written: logistic weights everywhere, phase formulas evaluated as is."""
    f1 = p.k_h * d**1.5
    f2 = p.k_h * p.delta1_m**1.5 + p.c_gw_n * (np.exp((d - p.delta1_m) / p.sigma_s_m) - 1.0)
    f3 = p.k_p * d**p.n
    s1, s2 = expit((d - p.delta1_m) / p.w1_m), expit((d - p.delta2_m) / p.w2_m)
    return (1 - s1) * f1 + s1 * (1 - s2) * f2 + s1 * s2 * f3


def dense_grid(top_m: float) -> np.ndarray:
    """0, a log-spaced approach to contact (1e-12 m up), then a fine linear grid to top_m."""
    return np.concatenate(
        [[0.0], np.geomspace(1e-12, 1e-4, 400)[:-1], np.linspace(1e-4, top_m, 20001)]
    )


# --- presets and parameters -------------------------------------------------------------------


def test_presets_keep_model_md_boundaries_and_k_p_by_continuity() -> None:
    """The calibrated presets (see the comment above them) keep model.md's phase boundaries,
    σ_s and blend widths, and k_P is set by force continuity at δ2 for each one's own n."""
    for p, d1, d2 in ((GELATIN_IRREGULAR, 0.8e-3, 3.0e-3), (GELATIN_ROUND, 1.0e-3, 4.0e-3)):
        assert (p.delta1_m, p.delta2_m, p.sigma_s_m, p.w1_m, p.w2_m) == (d1, d2, 5e-3, 1e-4, 1e-4)
        f_ii_at_d2 = p.k_h * d1**1.5 + p.c_gw_n * (math.exp((d2 - d1) / 5e-3) - 1.0)
        assert p.k_p == pytest.approx(f_ii_at_d2 / d2**p.n, rel=1e-12)
        assert force_piecewise(p, np.array([d2 * (1 - 1e-12)]))[0] == pytest.approx(
            force_piecewise(p, np.array([d2 * (1 + 1e-12)]))[0], rel=1e-9
        )


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("k_h", 0.0),
        ("k_h", -1.0),
        ("delta1_m", 0.0),
        ("delta2_m", 0.8e-3),  # equal to delta1_m
        ("delta2_m", 0.5e-3),
        ("c_gw_n", 0.0),
        ("sigma_s_m", -5e-3),
        ("k_p", 0.0),
        ("n", 1.0),
        ("w1_m", -1e-6),
        ("w2_m", -1e-6),
        ("w2_m", 5e-3),  # = sigma_s_m
        ("k_h", math.nan),
        ("sigma_s_m", math.inf),
    ],
)
def test_invalid_parameters_raise_value_error_naming_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"^{field}:"):
        dataclasses.replace(GELATIN_IRREGULAR, **{field: value})


def test_non_numbers_raise_type_error_and_numbers_are_stored_as_float() -> None:
    with pytest.raises(TypeError, match=r"^n:"):
        dataclasses.replace(GELATIN_IRREGULAR, n="3")
    with pytest.raises(TypeError, match=r"^k_h:"):
        dataclasses.replace(GELATIN_IRREGULAR, k_h=True)
    p = dataclasses.replace(GELATIN_IRREGULAR, n=3, k_h=np.float64(1050.0))
    assert type(p.n) is float and type(p.k_h) is float


def test_dict_round_trip_through_json_and_key_checks() -> None:
    text = json.dumps(GELATIN_ROUND.to_dict())
    assert ThreePhaseParams.from_dict(json.loads(text)) == GELATIN_ROUND
    data = GELATIN_ROUND.to_dict()
    del data["n"]
    with pytest.raises(ValueError, match="missing keys \\['n'\\]"):
        ThreePhaseParams.from_dict(data)
    with pytest.raises(ValueError, match="unknown \\['x'\\]"):
        ThreePhaseParams.from_dict({**GELATIN_ROUND.to_dict(), "x": 1.0})


# --- the force law ----------------------------------------------------------------------------


@PRESETS
def test_no_force_without_compression_and_no_warnings_at_extremes(p: ThreePhaseParams) -> None:
    d = np.array([-np.inf, -1e300, -1.0, -1e-3, -5e-324, -0.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for fn in (force_smooth, force_piecewise, stiffness_smooth, hertz_force, power_force):
            assert np.all(fn(p, d) == 0.0), fn.__name__
        huge = np.array([5e-324, 1e-310, 1.0, 1e3, 1e300, np.inf])
        for fn in (force_smooth, force_piecewise, stiffness_smooth):
            out = fn(p, huge)
            assert np.all(np.isfinite(out)) and np.all(out >= 0.0), fn.__name__
        assert np.all(np.isfinite(gw_force(p, huge)))  # its analytic form: negative near contact
    # beyond the 1 m evaluation cap the force is held, not extrapolated
    assert force_smooth(p, 1e300) == force_smooth(p, contact.DELTA_CAP_M)


@PRESETS
def test_vectorised_over_any_shape(p: ThreePhaseParams) -> None:
    d = np.linspace(-1e-3, 6e-3, 60).reshape(3, 4, 5)
    for fn in (force_smooth, force_piecewise, stiffness_smooth):
        out = fn(p, d)
        assert out.shape == d.shape
        assert np.array_equal(out.ravel(), fn(p, d.ravel()))
    assert force_smooth(p, 2e-3).shape == ()
    assert float(force_smooth(p, 2e-3)) == pytest.approx(float(force_smooth(p, [2e-3])[0]))


@PRESETS
def test_hertz_scaling_in_phase_one(p: ThreePhaseParams) -> None:
    d = np.geomspace(1e-6, p.delta1_m / 4, 20)
    ratio_pw = force_piecewise(p, 2 * d) / force_piecewise(p, d)
    np.testing.assert_allclose(ratio_pw, 2**1.5, rtol=1e-12)
    # the smooth model leaks at most S1 ≈ (δ/δ1)^(δ1/w1) of phase II into phase I
    ratio_smooth = force_smooth(p, 2 * d) / force_smooth(p, d)
    np.testing.assert_allclose(ratio_smooth, 2**1.5, rtol=1e-3)
    np.testing.assert_allclose(force_piecewise(p, d), p.k_h * d**1.5, rtol=1e-12)


@PRESETS
def test_piecewise_continuous_at_both_boundaries(p: ThreePhaseParams) -> None:
    for b in (p.delta1_m, p.delta2_m):
        eps = 1e-12
        left, right = force_piecewise(p, b - eps), force_piecewise(p, b + eps)
        slope_bound = 2e3  # N/m, above any preset slope near the boundaries
        assert abs(right - left) < slope_bound * 2 * eps + 1e-12
    # and each piece is the model.md formula on its own interval
    d = np.array([0.5, 1.5, 2.5, 3.5, 5.0]) * 1e-3
    expected = np.where(
        d <= p.delta1_m,
        p.k_h * d**1.5,
        np.where(
            d <= p.delta2_m,
            p.k_h * p.delta1_m**1.5 + p.c_gw_n * np.expm1((d - p.delta1_m) / p.sigma_s_m),
            p.k_p * d**p.n,
        ),
    )
    np.testing.assert_allclose(force_piecewise(p, d), expected, rtol=1e-12)


@PRESETS
def test_smooth_model_non_decreasing_on_a_dense_grid(p: ThreePhaseParams) -> None:
    d = dense_grid(3 * p.delta2_m)
    f = force_smooth(p, d)
    assert f[0] == 0.0
    assert np.all(np.diff(f) > 0.0)
    assert np.all(stiffness_smooth(p, d[1:]) > 0.0)


@PRESETS
def test_stiffness_is_the_derivative_and_continuous_across_boundaries(p: ThreePhaseParams) -> None:
    d = np.concatenate(
        [
            np.linspace(1e-5, 3 * p.delta2_m, 3001),
            p.delta1_m + np.linspace(-5, 5, 101) * p.w1_m,
            p.delta2_m + np.linspace(-5, 5, 101) * p.w2_m,
        ]
    )
    h = 1e-9
    numeric = (force_smooth(p, d + h) - force_smooth(p, d - h)) / (2 * h)
    analytic = stiffness_smooth(p, d)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6)
    for b in (p.delta1_m, p.delta2_m):  # one-sided limits agree: C1, not just C0
        k_left, k_right = stiffness_smooth(p, [b - 1e-12, b + 1e-12])
        assert k_left == pytest.approx(k_right, rel=1e-6)
    # at contact F and dF/dδ tend to 0 like Hertz (k_H δ^1.5, 1.5 k_H δ^0.5), matching δ <= 0
    tiny = np.array([1e-14, 1e-12, 1e-10])
    np.testing.assert_allclose(force_smooth(p, tiny), p.k_h * tiny**1.5, rtol=1e-9)
    np.testing.assert_allclose(stiffness_smooth(p, tiny), 1.5 * p.k_h * tiny**0.5, rtol=1e-9)


@PRESETS
def test_literal_blend_fails_at_contact_and_ours_stays_within_0_2_percent(
    p: ThreePhaseParams,
) -> None:
    """Why the module deviates from model.md: the literal logistic blend is negative at contact."""
    d = np.concatenate([np.geomspace(1e-9, 1e-4, 200), np.linspace(1e-4, 3 * p.delta2_m, 20000)])
    lit = literal_blend(p, d)
    assert lit[0] < 0.0  # negative force just after contact (~ -2 µN)
    assert np.any(np.diff(np.concatenate([[0.0], lit])) < 0.0)
    ours = force_smooth(p, d)
    assert np.all(np.abs(ours - lit) <= 2e-3 * ours + 5e-6)
    above = d >= p.delta1_m  # above δ1 the weight S1 is exactly model.md's logistic
    s1 = expit((d - p.delta1_m) / p.w1_m)
    np.testing.assert_allclose(1.0 - blend_weights(p, d)[0][above], s1[above], rtol=1e-12)


def test_zero_width_is_the_piecewise_model() -> None:
    p = dataclasses.replace(GELATIN_ROUND, w1_m=0.0, w2_m=0.0)
    d = np.linspace(-1e-3, 8e-3, 5001)
    np.testing.assert_allclose(force_smooth(p, d), force_piecewise(p, d), rtol=1e-12, atol=0.0)
    narrow = dataclasses.replace(GELATIN_ROUND, w1_m=1e-7, w2_m=1e-7)
    away = (np.abs(d - p.delta1_m) > 5e-6) & (np.abs(d - p.delta2_m) > 5e-6)
    np.testing.assert_allclose(
        force_smooth(narrow, d)[away], force_piecewise(p, d)[away], rtol=1e-6, atol=1e-12
    )


# --- properties over parameter ranges ---------------------------------------------------------

positive = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False)


@st.composite
def any_params(draw: st.DrawFn) -> ThreePhaseParams:
    """Any valid parameters, widths included (no shape assumptions)."""
    d1 = draw(st.floats(1e-5, 1e-2))
    sigma = draw(st.floats(1e-5, 1e-1))
    return ThreePhaseParams(
        k_h=draw(positive),
        delta1_m=d1,
        c_gw_n=draw(st.floats(1e-4, 1e2)),
        sigma_s_m=sigma,
        delta2_m=d1 * draw(st.floats(1.01, 20.0)),
        k_p=draw(positive),
        n=draw(st.floats(1.01, 8.0)),
        w1_m=draw(st.floats(0.0, 1e-2)),
        w2_m=sigma * draw(st.floats(0.0, 0.999)),
    )


@st.composite
def fit_range_params(draw: st.DrawFn) -> ThreePhaseParams:
    """Gelatin-like parameters: k_P by continuity, slopes matching within a factor 6 at each
    boundary, w_j between 0.01 and 0.2 of the narrower neighbouring phase (w2 also <= 0.2 σ_s;
    the range `fit_three_phase` uses). Outside it the blend can dip: a GW slope 7.5x the Hertz
    slope at δ1 with w1 = 0.2 δ1, or w1 = 0 (a step) with w2 > 0, which jumps by
    S2(δ1) (F_III − F_II)(δ1) at δ1."""
    k_h = draw(st.floats(100.0, 3e4))
    d1 = draw(st.floats(0.2e-3, 3e-3))
    d2 = d1 + draw(st.floats(0.3e-3, 5e-3))
    sigma = draw(st.floats(5e-4, 5e-2))
    slope_ratio_1 = 6.0 ** draw(st.floats(-1.0, 1.0))
    c_gw = slope_ratio_1 * 1.5 * k_h * math.sqrt(d1) * sigma
    p = ThreePhaseParams.with_continuous_k_p(
        k_h=k_h,
        delta1_m=d1,
        c_gw_n=c_gw,
        sigma_s_m=sigma,
        delta2_m=d2,
        n=draw(st.floats(1.05, 8.0)),
        w1_m=draw(st.floats(0.01, 0.2)) * min(d1, d2 - d1),
        w2_m=draw(st.floats(0.01, 0.2)) * min(d2 - d1, sigma),
    )
    slope_ii = c_gw / sigma * math.exp(min((d2 - d1) / sigma, 700.0))
    assume(1 / 6 <= p.n * p.k_p * d2 ** (p.n - 1) / slope_ii <= 6)
    return p


@settings(max_examples=150, deadline=None)
@given(p=any_params(), d=st.lists(st.floats(-1e3, 0.0), min_size=1, max_size=20))
def test_property_zero_force_for_non_positive_compression(
    p: ThreePhaseParams, d: list[float]
) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.all(force_smooth(p, d) == 0.0)
        assert np.all(force_piecewise(p, d) == 0.0)
        assert np.all(stiffness_smooth(p, d) == 0.0)


@settings(max_examples=150, deadline=None)
@given(p=any_params(), d=st.lists(st.floats(-1.0, 10.0), min_size=1, max_size=30))
def test_property_blend_weights_in_unit_interval_and_sum_to_one(
    p: ThreePhaseParams, d: list[float]
) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        w = np.array(blend_weights(p, d))
        f = force_smooth(p, d)
    assert np.all((w >= 0.0) & (w <= 1.0))
    np.testing.assert_allclose(w.sum(axis=0), 1.0, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(f))


@settings(max_examples=60, deadline=None)
@given(p=fit_range_params())
def test_property_monotone_in_the_fit_range(p: ThreePhaseParams) -> None:
    d = dense_grid(3 * p.delta2_m)
    assert np.all(np.diff(force_smooth(p, d)) >= 0.0)
    assert np.all(stiffness_smooth(p, d) >= 0.0)


@settings(max_examples=60, deadline=None)
@given(p=fit_range_params())
def test_property_c1_in_the_fit_range(p: ThreePhaseParams) -> None:
    """Analytic stiffness = numerical derivative (the widths are > 0: w = 0 is a kink)."""
    x = np.linspace(0.05, 3.0, 400) * p.delta2_m
    h = 1e-7 * p.delta2_m
    numeric = (force_smooth(p, x + h) - force_smooth(p, x - h)) / (2 * h)
    scale = float(np.max(np.abs(stiffness_smooth(p, x))))
    np.testing.assert_allclose(stiffness_smooth(p, x), numeric, rtol=1e-4, atol=1e-6 * scale)


# --- module boundaries ------------------------------------------------------------------------


def test_the_controller_modules_import_each_other_without_a_cycle() -> None:
    """The contact model, its fit and its baselines once imported each other in a circle (for a
    lazy re-export); no module of controller/ may be part of an import cycle."""
    root = Path(contact.__file__).parent
    graph: dict[str, set[str]] = {}
    for path in root.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("controller."):
                deps.add(node.module.split(".")[1])
            elif isinstance(node, ast.Import):
                deps |= {
                    a.name.split(".")[1] for a in node.names if a.name.startswith("controller.")
                }
        graph[path.stem] = deps
    done: set[str] = set()

    def visit(name: str, trail: tuple[str, ...]) -> None:
        assert name not in trail, "import cycle: " + " -> ".join((*trail, name))
        if name in done:
            return
        for dep in graph.get(name, ()):
            visit(dep, (*trail, name))
        done.add(name)

    for name in graph:
        visit(name, ())
