"""A scripted run against the real server: start to completed, samples, metrics, CSV, compare,
listing and deletion. References are computed independently in-process (the same deterministic
simulated run through loop.experiment) or read straight from the SQLite file."""

from __future__ import annotations

import csv
import io
import math
from typing import TYPE_CHECKING

import numpy as np
import pytest

from backend.runconfig.model import RunConfig
from backend.storage.layout import PRECISION
from controller.evaluation.metrics import METRIC_NAMES
from controller.laws.admittance import AdmittanceGains
from controller.model.params import BellowParams
from controller.motion.trajectory import custom
from hardware.simulated.rig import SimulatedRig
from loop.closed_loop import SAMPLE_FIELDS, LoopSettings
from loop.experiment import change_pct, run_experiment

if TYPE_CHECKING:
    from harness import Service

DURATION_S = 12.0
RATE_HZ = 18.0
#: Three cycles in DURATION_S: metrics need two (the first is discarded).
FREQUENCY_HZ = 0.25


def stored_abs(name: str) -> float:
    """How far a metric of the stored run may sit from the in-process run's: tracking errors
    carry the references' storage grid (layout.PRECISION), force metrics only rounding."""
    return PRECISION["ref_m"].tolerance if name.startswith("tracking") else 1e-12


def reference(admittance: str, frequency_hz: float = FREQUENCY_HZ) -> dict:
    """The same runs through loop.experiment, in this process (the sim is deterministic)."""
    settings = LoopSettings(
        rate_hz=RATE_HZ,
        duration_s=DURATION_S,
        trajectory=custom(frequency_hz=frequency_hz),
        gains=AdmittanceGains(),
        bellow=BellowParams(travel_max_m=31.2e-3),
    )
    return run_experiment(lambda: SimulatedRig("gelatin-round", seed=1), settings, admittance)


@pytest.fixture(scope="module")
def completed(service: Service) -> dict:
    run = service.start_run(
        name="scripted",
        operator="ci",
        object="gelatin-round",
        mode="custom",
        duration_s=DURATION_S,
        realtime=False,
        trajectory={"frequency_hz": FREQUENCY_HZ},
    )
    return service.wait_run(run["id"])


def test_run_completes_with_every_sample_and_its_metrics(service: Service, completed: dict) -> None:
    assert completed["status"] == "completed", completed["reason"]
    n = round(DURATION_S * RATE_HZ)
    assert completed["n_samples"] == n
    assert service.stored_samples(completed["id"]) == 5 * n
    with service.db() as conn:  # its samples were sealed into packed blocks when it ended
        sql = "SELECT COUNT(*) FROM sample_block WHERE run_id = ? AND length(summary) = 0"
        assert conn.execute(sql, (completed["id"],)).fetchone()[0] == 0
    ref = reference("on")["on"]
    for name in METRIC_NAMES:
        assert completed["metrics"][name] == pytest.approx(
            ref.metrics.mean[name], rel=1e-9, abs=stored_abs(name)
        )
    cfg = completed["config"]
    assert cfg["object"] == {"kind": "preset", "name": "gelatin-round"}
    assert cfg["simulation"]["seed"] == 1 and cfg["admittance"]["enabled"]
    assert RunConfig.from_dict(cfg).to_dict() == cfg
    assert completed["started_at"] and completed["ended_at"]
    events = service.client.get(f"/api/runs/{completed['id']}/events").json()
    assert [e["kind"] for e in events][:2] == ["check", "start"]
    check = events[0]["data"]  # the pre-run check, stored with the run
    assert check["stable"] and check["spectral_radius"] < 1 and check["parameter_margin"] >= 0.3
    metrics = service.client.get(f"/api/runs/{completed['id']}/metrics").json()
    assert metrics["mean_force_n"] == completed["metrics"]["mean_force_n"]


def test_samples_json_equals_the_reference_recording(service: Service, completed: dict) -> None:
    body = service.client.get(f"/api/runs/{completed['id']}/samples").json()
    rec = reference("on")["on"].recording
    assert body["kind"] == "raw" and body["n"] == len(rec) and "next_cursor" not in body
    np.testing.assert_array_equal(body["t_s"], rec.t_s)  # the loop's clock, bit for bit
    for name in SAMPLE_FIELDS:  # each signal to its stated precision (an ulp on a sensor grid)
        bound = PRECISION[name].tolerance + np.abs(rec[name]) * 2.0**-52
        assert (np.abs(np.array(body[name]) - rec[name]) <= bound).all(), name


def test_time_range_and_raw_pages(service: Service, completed: dict) -> None:
    url = f"/api/runs/{completed['id']}/samples"
    body = service.client.get(url, params={"t0": 2.0, "t1": 6.0}).json()
    expected = [k for k in range(int(DURATION_S * RATE_HZ)) if 2.0 <= k / RATE_HZ <= 6.0]
    assert body["step"] == expected and body["kind"] == "raw"
    pages: list[int] = []
    params: dict[str, object] = {"t0": 2.0, "t1": 6.0, "raw": True, "points": 25}
    params["fields"] = "force_n"
    while True:
        page = service.client.get(url, params=params).json()
        assert page["n"] <= 25 and set(page) >= {"force_n"} and "disp_m" not in page
        pages.extend(page["step"])
        if page.get("next_cursor") is None:
            break
        params["cursor"] = page["next_cursor"]
    assert pages == expected


def test_csv_export_is_the_stored_samples_exactly(service: Service, completed: dict) -> None:
    text = service.client.get(f"/api/runs/{completed['id']}/samples.csv").text
    rows = list(csv.reader(io.StringIO(text)))
    header, data = rows[0], rows[1:]
    assert header == ["step", "t_s"] + [f"{f}_{i}" for f in SAMPLE_FIELDS for i in range(5)]
    assert len(data) == completed["n_samples"]
    stored = service.client.get(f"/api/runs/{completed['id']}/samples").json()
    csv_values = np.array(data, dtype=float)
    np.testing.assert_array_equal(csv_values[:, 0], stored["step"])
    np.testing.assert_array_equal(csv_values[:, 1], stored["t_s"])
    for name in SAMPLE_FIELDS:  # parsing the text gives back the stored floats
        column = [header.index(f"{name}_{i}") for i in range(5)]
        np.testing.assert_array_equal(csv_values[:, column], np.array(stored[name]))


def test_compare_uses_one_threshold_like_the_paper_tables(service: Service) -> None:
    common = dict(object="gelatin-round", mode="custom", duration_s=DURATION_S, realtime=False)
    common["trajectory"] = {"frequency_hz": FREQUENCY_HZ}
    off = service.start_run(**common, admittance={"enabled": False})
    on = service.start_run(**common) if service.wait_run(off["id"]) else None
    assert on is not None
    assert service.wait_run(on["id"])["status"] == "completed"
    body = service.client.get("/api/compare", params={"a": on["id"], "b": off["id"]}).json()
    assert body["baseline"] == off["id"]  # the threshold comes from the run without admittance
    ref = reference("compare")
    assert body["force_threshold_n"] == pytest.approx(ref["off"].metrics.force_threshold_n)
    for name in METRIC_NAMES:
        row = body["metrics"][name]
        tol = {"rel": 1e-9, "abs": stored_abs(name)}
        assert row["a"] == pytest.approx(ref["on"].metrics.mean[name], **tol)
        assert row["b"] == pytest.approx(ref["off"].metrics.mean[name], **tol)
    forward = service.client.get("/api/compare", params={"a": off["id"], "b": on["id"]}).json()
    # a = on or a = off: the change always goes from the baseline (off) to on, like the paper's
    for name, expected in change_pct(ref).items():
        assert body["metrics"][name]["change_pct"] == forward["metrics"][name]["change_pct"]
        got = forward["metrics"][name]["change_pct"]
        assert (got is None) == (expected is None or not math.isfinite(expected))
        if got is not None:  # each run's stored metric may move by stored_abs: so may the change
            a, b = ref["off"].metrics.mean[name], ref["on"].metrics.mean[name]
            slack = 100 * stored_abs(name) * (abs(a) + abs(b)) / a**2
            assert got == pytest.approx(expected, rel=1e-9, abs=1e-9 + slack)
    assert service.client.get("/api/compare", params={"a": on["id"], "b": 99999}).status_code == 404


def test_list_filters_paging_and_delete(service: Service) -> None:
    a = service.start_run(
        name="to-delete", operator="alice", object="none", duration_s=2, realtime=False
    )
    service.wait_run(a["id"])
    listed = service.client.get("/api/runs", params={"operator": "alice"}).json()
    assert [r["id"] for r in listed["data"]] == [a["id"]] and listed["count"] == 1
    page = service.client.get("/api/runs", params={"limit": 1, "offset": 0}).json()
    assert len(page["data"]) == 1 and page["count"] >= 2 and page["data"][0]["id"] == a["id"]
    assert service.client.get("/api/runs", params={"status": "bogus"}).status_code == 422
    assert service.stored_samples(a["id"]) > 0
    assert service.client.delete(f"/api/runs/{a['id']}").status_code == 204
    assert service.client.get(f"/api/runs/{a['id']}").status_code == 404
    assert service.stored_samples(a["id"]) == 0
    assert service.count("event", "WHERE run_id = ?", (a["id"],)) == 0
    assert service.client.delete(f"/api/runs/{a['id']}").status_code == 404


def test_unknown_ids_are_404(service: Service) -> None:
    for path in (
        "/api/runs/424242",
        "/api/runs/424242/samples",
        "/api/runs/424242/samples.csv",
        "/api/runs/424242/metrics",
        "/api/calibrations/424242",
    ):
        response = service.client.get(path)
        assert response.status_code == 404, path
        assert "not found" in response.json()["detail"]
    assert service.client.post("/api/runs/424242/stop").status_code == 404


def test_list_filters_by_creation_date(service: Service, completed: dict) -> None:
    from datetime import UTC, datetime, timedelta, timezone

    created = datetime.fromisoformat(completed["created_at"])
    if created.tzinfo is None:
        created = created.replace(tzinfo=UTC)

    def ids(**params: str) -> list[int]:
        response = service.client.get("/api/runs", params=params)
        assert response.status_code == 200, response.text
        return [r["id"] for r in response.json()["data"]]

    second = timedelta(seconds=1)
    assert completed["id"] in ids(created_after=(created - second).isoformat())
    assert completed["id"] not in ids(created_after=(created + second).isoformat())
    assert completed["id"] in ids(created_before=(created + second).isoformat())
    assert completed["id"] not in ids(created_before=(created - second).isoformat())
    # the same instant written in another zone selects the same runs
    elsewhere = (created - second).astimezone(timezone(timedelta(hours=-5))).isoformat()
    assert completed["id"] in ids(created_after=elsewhere)
    bad = service.client.get("/api/runs", params={"created_after": "yesterday"})
    assert bad.status_code == 422 and "created_after" in bad.text
