"""A study's spec, its points and their RunConfigs, and the adaptive search's determinism."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from backend.cli import simulate as simulate_cli
from backend.cli.main import _parser
from backend.runconfig.refusal import split_sentence
from backend.runconfig.resolve import NoLookups, ServiceDefaults
from backend.studies import plan
from backend.studies.adaptive import NsgaSearch
from backend.studies.spec import StudySpec

SPACE = {"stiffness_n_per_m": {"low": 200, "high": 2000, "steps": 4, "log": True}}
DELAYED = {"label": "delayed", "simulation": {"options": {"delay_steps": 1}}}


def spec(**extra) -> StudySpec:
    return StudySpec.model_validate({"space": SPACE} | extra)


def test_every_point_has_one_index_and_the_indices_fill_the_study():
    s = spec(
        objects=["gelatin-round", "balloon"],
        modes=["custom", "fasting"],
        seeds=[1, 2],
        variations=[{"label": "delayed", "simulation": {"options": {"delay_steps": 1}}}],
        space=SPACE | {"damping_n_s_per_m": {"values": [80, 140, 250]}},
    )
    scenarios = plan.scenarios(s)
    assert s.n_scenarios == len(scenarios) == 2 * 2 * 1 * 2
    candidates = plan.grid_candidates(s.space)
    assert len(candidates) == s.n_candidates == 12
    indices = [plan.baseline_index(sc.index) for sc in scenarios]
    indices += [plan.candidate_index(s, c, sc.index) for c in range(12) for sc in scenarios]
    assert sorted(indices) == list(range(s.n_points))


def test_a_point_is_the_run_antrum_simulate_makes_of_the_same_flags():
    s = spec(objects=["gelatin-irregular"], seeds=[4], base={"duration_s": 20})
    scenario = plan.scenarios(s)[0]
    point = plan.point_config(
        s, scenario, {"stiffness_n_per_m": 600.0}, ServiceDefaults(), NoLookups()
    )
    argv = ["simulate", "--object", "gelatin-irregular", "--seed", "4", "--duration-s", "20"]
    args = _parser("simulate").parse_args([*argv, "--stiffness-n-per-m", "600"])
    cli = simulate_cli.resolved(args)
    assert point.admittance.enabled
    assert point == cli.model_copy(update={"admittance": point.admittance})
    assert point.admittance.gains == cli.admittance.gains
    baseline = plan.point_config(s, scenario, None, ServiceDefaults(), NoLookups())
    assert not baseline.admittance.enabled
    assert baseline.admittance.gains.stiffness_n_per_m == 1000.0  # the base gains


def test_variation_and_weights_reach_the_config_and_a_bad_object_names_the_point():
    s = spec(
        space=SPACE | {"q_position_per_m2": {"values": [1e6]}},
        variations=[{"label": "valves", "simulation": {"options": {"valve": {"model": "pwm"}}}}],
    )
    scenario = plan.scenarios(s)[0]
    params = {"stiffness_n_per_m": 500.0, "q_position_per_m2": 1e6}
    config = plan.point_config(s, scenario, params, ServiceDefaults(rig="serial"), NoLookups())
    assert config.rig == "sim"  # a study never drives the real rig
    assert config.simulation.options.valve.model == "pwm"
    assert config.controller.weights.q_position_per_m2 == 1e6
    bad = spec(objects=["calibration:99"])
    with pytest.raises(
        ValueError, match=r"^objects: no calibration with id .*baseline on calibration:99"
    ):
        plan.point_config(bad, plan.scenarios(bad)[0], None, ServiceDefaults(), NoLookups())


@pytest.mark.parametrize(
    ("change", "params", "field"),
    [
        ({"objects": ["pizza"]}, None, "objects"),
        (
            {"base": {"duration_s": 40, "admittance": {"mass_kg": -1}}},
            None,
            "base.admittance.mass_kg",
        ),
        ({}, {"mass_kg": -5.0}, "space.mass_kg"),
        ({"base": {"duration_s": 1}}, None, "base.duration_s"),
        (
            {"base": {"duration_s": 40, "controller": {"profile_id": 99}}, "variations": [DELAYED]},
            None,
            "base.controller.profile_id",
        ),
        ({"variations": [{"label": "lab", "controller": {"profile_id": 99}}]}, None, "variations"),
        (
            {"base": {"duration_s": 40, "trajectory": {"phase_rad": [0, 0, 99, 0, 0]}}},
            None,
            "base.trajectory.phase_rad.2",
        ),
    ],
)
def test_a_refused_point_starts_with_the_study_field_it_is_about(change, params, field):
    """So the API's 422 puts the refusal's loc on the study's field, the form beside it."""
    s = spec(**change)
    with pytest.raises(ValueError) as refused:
        plan.point_config(s, plan.scenarios(s)[0], params, ServiceDefaults(), NoLookups())
    path, words = split_sentence(str(refused.value))
    assert ".".join(map(str, path)) == field
    assert all(isinstance(p, int) for p in path if str(p).isdigit())  # an index stays a number
    assert words.endswith(", seed 1)")
    assert ("(candidate mass_kg = -5 on" if params else "(baseline on") in words


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"space": {"stiffness": {"values": [1]}}}, "unknown parameter"),
        ({"space": {"mass_kg": {"low": 5, "high": 1}}}, "low <= high"),
        ({"space": {"mass_kg": {"low": 0, "high": 1, "log": True}}}, "low > 0"),
        ({"space": {"mass_kg": {"values": [1], "low": 1, "high": 2}}}, "not both"),
        ({"seeds": [1, 1]}, "each value once"),
        ({"search": {"kind": "random"}}, "needs it"),
        ({"modes": ["identify"]}, "modes"),
        ({"space": {"mass_kg": {"low": 1, "high": 2, "steps": 1000},
                    "stiffness_n_per_m": {"low": 1, "high": 2, "steps": 1000}}}, "more than"),
    ],
)  # fmt: skip
def test_a_bad_spec_is_refused_with_what_is_wrong(change, message):
    with pytest.raises(ValidationError, match=message):
        StudySpec.model_validate({"space": SPACE} | change)


def test_random_candidates_are_drawn_in_range_and_repeat_with_the_seed():
    space = spec(space={"mass_kg": {"low": 1, "high": 20, "log": True},
                        "force_setpoint_n": {"values": [0.0, 0.1]}}).space  # fmt: skip
    a = plan.random_candidates(space, 50, seed=3)
    assert a == plan.random_candidates(space, 50, seed=3)
    assert a != plan.random_candidates(space, 50, seed=4)
    assert all(1 <= c["mass_kg"] <= 20 and c["force_setpoint_n"] in (0.0, 0.1) for c in a)


def _objectives(params: dict[str, float]) -> tuple[float, float]:
    k = params["stiffness_n_per_m"]
    return (-1e4 / k, k * 1e-6)  # a trade-off: softer reduces more, tracks worse


def _run_search(seed: int) -> list[dict[str, float]]:
    search = NsgaSearch(spec().space, seed=seed, population=6)
    seen = []
    for g in range(3):
        asked = search.ask(list(range(6 * g, 6 * g + 6)))
        for index, params, generation in asked:
            assert generation == g
            seen.append(params)
            search.tell(index, params, generation, _objectives(params))
    return seen


def test_the_adaptive_search_is_deterministic_with_its_seed_and_accepts_resumed_trials():
    assert _run_search(1) == _run_search(1)
    assert _run_search(1) != _run_search(2)
    resumed = NsgaSearch(spec().space, seed=1, population=6)
    for index, params in enumerate(_run_search(1)[:6]):
        resumed.tell(index, params, 0, _objectives(params))  # asked by an earlier process
    next_generation = resumed.ask(list(range(6, 12)))
    assert [g for _, _, g in next_generation] == [1] * 6
    assert all(200 <= p["stiffness_n_per_m"] <= 2000 for _, p, _ in next_generation)


@pytest.mark.parametrize("log", [True, False])
def test_a_grid_ends_exactly_at_its_range_ends(log: bool) -> None:
    """exp(log(3000)) is 2999.9999999999977: the ends are the values given, not recomputed."""
    spec = StudySpec.model_validate(
        {"space": {"stiffness_n_per_m": {"low": 200, "high": 3000, "steps": 4, "log": log}}}
    )
    grid = spec.space["stiffness_n_per_m"].grid()
    assert grid[0] == 200 and grid[-1] == 3000 and len(grid) == 4
    assert grid == sorted(grid) and len(set(grid)) == 4


def test_an_optuna_space_is_checked_at_its_corners_not_its_whole_grid() -> None:
    """1000 steps on four gains is 10^12 grid points; the plannability check takes the 16
    corners (each range's lowest and highest value)."""
    big = {"low": 1, "high": 1000, "steps": 1000}
    space = {name: dict(big) for name in ("mass_kg", "damping_n_s_per_m", "stiffness_n_per_m")}
    space["force_setpoint_n"] = {"values": [0.1, 0.0, 0.05]}
    spec = StudySpec.model_validate(
        {"space": space, "search": {"kind": "optuna", "n_candidates": 10}}
    )
    corners = plan.planned_candidates(spec)
    assert len(corners) == 16
    assert {c["mass_kg"] for c in corners} == {1, 1000}
    assert {c["force_setpoint_n"] for c in corners} == {0.0, 0.1}


@pytest.mark.parametrize(
    ("space", "field"),
    [
        ({"q_position_per_m2": {"values": [1e6]}}, "base.admittance"),  # the base gains fail
        ({"stiffness_n_per_m": {"values": [300, 1000]}}, "space.stiffness_n_per_m"),
        ({"stiffness_n_per_m": {"values": [300]}, "damping_n_s_per_m": {"values": [80]}}, "space"),
    ],
)
def test_a_study_no_candidate_of_which_can_run_names_the_field_to_change(space, field):
    """At 1 Hz the Nyquist rate is π rad/s: ω_a = √(K/M) with M 10 kg is above it for K 300."""
    s = StudySpec.model_validate(
        {
            "space": space,
            "base": {"rate_hz": 1, "duration_s": 25, "admittance": {"stiffness_n_per_m": 1000}},
        }
    )
    with pytest.raises(ValueError, match="no candidate of this study can run") as refused:
        plan.check_plannable(s, ServiceDefaults(), NoLookups())
    path, _ = split_sentence(str(refused.value))
    assert ".".join(map(str, path)) == field
