"""`antrum protocol` and `antrum simulate --protocol`: the presets listed, mmc-demo's exported
reference counted against the MMC's definition, a protocol file simulated step by step, and
files or flags that cannot run refused with a sentence that names them."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from backend.cli.main import main

STROKE_M = 20.8e-3


def exported(tmp_path: Path, name: str) -> dict[str, np.ndarray]:
    path = tmp_path / f"{name}.csv"
    assert main(["protocol", "preview", name, "--csv", str(path)]) == 0
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def contraction_peaks(t_s: np.ndarray, x_m: np.ndarray) -> np.ndarray:
    """Times of the reference's local maxima above 1 mm: one per contraction."""
    inner = (x_m[1:-1] > x_m[:-2]) & (x_m[1:-1] >= x_m[2:]) & (x_m[1:-1] > 1e-3)
    return t_s[1:-1][inner]


def test_mmc_demo_contracts_as_the_mmc_phases_are_defined(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    ref = exported(tmp_path, "mmc-demo")
    assert "phase III" in capsys.readouterr().out
    t, step, x = ref["t_s"], ref["step"], ref["ref_m_0"]
    assert t[-1] < 20 * 60  # at most 20 min
    one, two, three = (step == 0), (step == 1), (step == 2)
    assert np.abs(x[one]).max() == 0.0  # phase I: quiescence
    peaks_ii = contraction_peaks(t[two], x[two])
    gaps_ii = np.diff(peaks_ii)
    assert len(peaks_ii) >= 5
    assert gaps_ii.min() >= 20.0 - 0.5  # never faster than 3 per minute ...
    assert len(peaks_ii) / (two.sum() / 2.0 / 60) < 3.0  # ... fewer than 3 a minute
    assert gaps_ii.std() > 2.0  # at irregular intervals
    assert x[two].max() < 0.75 * STROKE_M  # weaker than phase III
    peaks_iii = contraction_peaks(t[three], x[three])
    # 3 per minute, every 20 s (one sample of the 2 Hz export either way)
    np.testing.assert_allclose(np.diff(peaks_iii), 20.0, atol=0.5)
    assert three.sum() / 2.0 >= 120.0  # phase III lasts at least 2 min
    assert x[three].max() == pytest.approx(STROKE_M, rel=1e-3)  # the full symmetric stroke


def test_a_protocol_file_simulates_step_by_step(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    protocol = {
        "name": "short",
        "steps": [
            {"kind": "wave", "name": "squeeze", "duration_s": 30.0, "frequency_hz": 0.2,
             "admittance": False},
            {"kind": "hold", "name": "sample", "until_continue": True, "expected_s": 5.0},
            {"kind": "wave", "name": "fed", "duration_s": 30.0, "frequency_hz": 0.2,
             "amplitude_m": 0.016, "admittance": True},
        ],
    }  # fmt: skip
    path = tmp_path / "short.json"
    path.write_text(json.dumps(protocol))
    assert main(["simulate", "--protocol", str(path), "--rate-hz", "18", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in out["steps"]] == ["squeeze", "sample", "fed"]
    assert [s["start_s"] for s in out["steps"]] == [0.0, 30.0, 35.0]
    assert out["samples"] == 65 * 18
    squeeze, fed = out["steps"][0]["metrics"], out["steps"][2]["metrics"]
    assert fed["mean_force_n"] < squeeze["mean_force_n"]  # admittance on, a smaller stroke
    assert "unavailable" in out["steps"][1]["metrics"]  # 5 s at rest: not one 20 s period


def test_what_cannot_run_is_refused_with_its_name(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"name": "x", "steps": [{"kind": "hold", "name": "h"}]}))
    assert main(["protocol", "preview", str(bad)]) == 2
    assert "steps.0.hold: duration_s must be given" in capsys.readouterr().err
    assert main(["protocol", "show", "nope"]) == 2
    assert "neither a preset" in capsys.readouterr().err
    assert main(["simulate", "--protocol", "mmc-demo", "--mode", "fasting"]) == 2
    assert "a protocol's steps set them" in capsys.readouterr().err
