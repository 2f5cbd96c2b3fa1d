"""A comparison's columns are named by what differs between the two runs' RunConfigs, and the
paper's figures come only with the paper's own experiment (same paper object, off -> on)."""

from __future__ import annotations

from typing import Any

from backend.analysis.compare_labels import column_labels, paper_figures
from backend.db.models import Run
from backend.runconfig.model import AdmittanceConfig, PresetObject, RunConfig
from controller.evaluation.paper import PAPER_RESULTS
from controller.laws.admittance import AdmittanceGains
from controller.motion.trajectory import custom


def cfg(**changes: Any) -> dict[str, Any]:
    return RunConfig(**changes).to_dict()


def test_admittance_off_against_on() -> None:
    labels = column_labels(cfg(admittance=AdmittanceConfig(enabled=False)), cfg())
    assert (labels.baseline, labels.other) == ("admittance off", "admittance on")
    assert labels.differs == ["admittance"]


def test_gains_name_only_the_gains_that_differ() -> None:
    soft = AdmittanceConfig(gains=AdmittanceGains(stiffness_n_per_m=600.0))
    labels = column_labels(cfg(), cfg(admittance=soft))
    assert (labels.baseline, labels.other) == ("K 1000 N/m", "K 600 N/m")
    both = AdmittanceConfig(gains=AdmittanceGains(mass_kg=5.0, damping_n_s_per_m=70.0))
    labels = column_labels(cfg(), cfg(admittance=both))
    assert labels.other == "M 5 kg, D 70 N·s/m" and labels.differs == ["gains"]


def test_several_factors_and_the_rest_listed() -> None:
    base = cfg(object=PresetObject(name="balloon"), duration_s=30.0)
    other = cfg(mode="fasting", trajectory=custom(frequency_hz=0.05), realtime=False)
    labels = column_labels(base, other)
    assert labels.baseline == "balloon · custom mode"
    assert labels.other == "gelatin-round · fasting mode"  # the mode names its wave
    assert labels.differs == ["object", "mode", "also: duration_s, realtime"]


def test_identical_settings_are_baseline_and_other() -> None:
    labels = column_labels(cfg(), cfg())
    assert (labels.baseline, labels.other, labels.differs) == ("baseline", "other", [])


def _run(object_name: str, enabled: bool) -> Run:
    config = cfg(
        object=PresetObject(name=object_name), admittance=AdmittanceConfig(enabled=enabled)
    )
    return Run(id=1, object=object_name, mode="custom", config=config)


def test_paper_figures_for_the_papers_experiment_only() -> None:
    off, on = _run("gelatin-round", False), _run("gelatin-round", True)
    paper = paper_figures(off, on, ["admittance"])
    assert paper is not None and paper["applies"]
    expected = PAPER_RESULTS["gelatin-round"]
    assert paper["metrics"]["mean_force_n"] == {
        "baseline": expected.mean_force_off_n,
        "other": expected.mean_force_on_n,
        "change_pct": expected.mean_force_change_pct,
    }
    assert paper["metrics"]["time_above_s"]["change_pct_range"] == [-39.0, -35.0]
    balloon = paper_figures(_run("balloon", False), _run("balloon", True), ["admittance"])
    assert balloon is not None and balloon["metrics"]["cycle_freq_hz"] == {"not_reported": True}
    reversed_pair = paper_figures(on, off, ["admittance"])
    assert reversed_pair is not None and not reversed_pair["applies"] and reversed_pair["note"]
    assert paper_figures(_run("none", False), _run("none", True), ["admittance"]) is None
    assert paper_figures(_run("balloon", False), on, ["admittance", "object"]) is None
