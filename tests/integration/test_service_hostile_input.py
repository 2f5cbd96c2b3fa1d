"""Input a hostile tester sent in issue 9, each now a 4xx naming what is wrong, nothing
written, and never a 500: ids beyond SQLite's integers, gains that overflow the admittance
filter, JSON NaN / Infinity / 1e309, lone surrogates, `calibration:<huge>`, CSV values of 1e300,
over-long names, uploads past the limit, a run beyond the sample budget; a CSV with a BOM is
accepted, a stored over-long calibration no longer breaks the listing and can be deleted."""

from __future__ import annotations

import json
import sqlite3
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from harness import Service, ServiceFactory

TABLES = ("run", "sample_block", "event", "calibration", "rig_profile")
GOOD = {"object": "none", "mode": "custom", "duration_s": 1.0, "realtime": False}
JSON = {"Content-Type": "application/json"}
CSV_OK = "delta_mm,force_n\n" + "".join(f"{d / 10:.2f},{0.02 * (d / 10) ** 1.5:.5f}\n"
                                        for d in range(1, 120))  # fmt: skip


def counts(service: Service) -> dict[str, int]:
    return {t: service.count(t) for t in TABLES}


def no_tracebacks(service: Service) -> None:
    log = service.log_path.read_text()[LOG_START.get(service.port, 0) :]
    assert "Traceback" not in log and " 500 " not in log, log[-3000:]


LOG_START: dict[int, int] = {}


@pytest.fixture(autouse=True)
def _log_start(service: Service) -> None:
    """Each test looks only at what the server logged during it."""
    LOG_START[service.port] = len(service.log_path.read_text())


@pytest.mark.parametrize(
    "path",
    [f"/api/runs/{2**63}", f"/api/runs/{2**64}/samples", f"/api/calibrations/{2**63}",
     f"/api/compare?a={2**70}&b=1", "/api/runs/0", "/api/runs/-3"],
)  # fmt: skip
def test_ids_beyond_sqlite_integers_are_422(service: Service, path: str) -> None:
    response = service.client.get(path)
    assert response.status_code == 422, response.text
    no_tracebacks(service)


GAINS_422 = [
    {"mass_kg": 5e-324, "damping_n_s_per_m": 5e-324, "stiffness_n_per_m": 5e-324},
    {"mass_kg": 1e-100, "damping_n_s_per_m": 1e6, "stiffness_n_per_m": 1e-100},
    {"mass_kg": 1e-300, "damping_n_s_per_m": 1.0, "stiffness_n_per_m": 1e-300},
    {"mass_kg": 10.0, "damping_n_s_per_m": 0.0, "stiffness_n_per_m": 1000.0},  # ρ(Φ) = 1
]


@pytest.mark.parametrize("gains", GAINS_422)
def test_gains_the_filter_cannot_take_are_422_at_start(
    service: Service, gains: dict[str, float]
) -> None:
    before = counts(service)
    response = service.client.post("/api/runs", json={**GOOD, "admittance": gains})
    assert response.status_code == 422, response.text
    assert response.json()["detail"][0]["loc"][:2] == ["body", "admittance"]
    assert counts(service) == before
    no_tracebacks(service)


def test_gains_the_filter_cannot_take_are_422_live(service: Service) -> None:
    run = service.start_run(object="none", duration_s=20.0, rate_hz=50.0, realtime=True)
    # live: running, not still pending. A fresh server's first run is pending about 1 s here
    # (the worker's first pre-run check), and a stop answers as the run stands after 2 s, which
    # on a loaded CI machine was still "pending"
    service.wait_steps(run["id"], 1)
    for gains in GAINS_422:
        response = service.client.put(f"/api/runs/{run['id']}/admittance", json=gains)
        assert response.status_code == 422, (gains, response.text)
    assert service.client.post(f"/api/runs/{run['id']}/stop").json()["status"] == "stopped"
    ended = service.wait_run(run["id"])
    assert ended["status"] == "stopped" and not ended["data_incomplete"]
    events = service.client.get(f"/api/runs/{run['id']}/events").json()
    assert not [e for e in events if e["kind"] in ("gains", "fault", "error")]
    no_tracebacks(service)


@pytest.mark.parametrize(
    "body",
    [
        b'{"object": "none", "duration_s": NaN}',
        b'{"object": "none", "duration_s": Infinity}',
        b'{"object": "none", "duration_s": 1e309}',
        b'{"object": "none", "duration_s": 1, "admittance": {"mass_kg": -Infinity}}',
        b'{"object": "none", "duration_s": 1, "name": "\\ud800"}',
        b'{"object": "none", "duration_s": 1, "notes": "a\\u0000b"}',
        b'{"object": "calibration:99999999999999999999999999", "duration_s": 1}',
        b'{"object": "calibration:\xd9\xa3", "duration_s": 1}',
    ],
)
def test_non_finite_numbers_and_unstorable_text_are_422(service: Service, body: bytes) -> None:
    before = counts(service)
    response = service.client.post("/api/runs", content=body, headers=JSON)
    assert response.status_code == 422, response.text
    response.json()  # the answer is valid JSON, whatever was echoed
    assert counts(service) == before
    no_tracebacks(service)


def upload(service: Service, text: str | bytes, name: str = "cal", **extra: str) -> Any:
    data = text.encode() if isinstance(text, str) else text
    return service.client.post(
        "/api/calibrations", data={"name": name, **extra}, files={"file": ("c.csv", data)}
    )


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("delta_mm,force_n\n1e300,0.1\n2,0.2\n3,0.3\n", "outside"),
        ("delta_m,force_n\n0.001,1e300\n", "outside"),
        (b"delta_mm,force_n\n\xff\xfe,1\n", "UTF-8"),
    ],
)
def test_csv_values_out_of_range_are_422(service: Service, text: str | bytes, named: str) -> None:
    before = counts(service)
    response = upload(service, text)
    assert response.status_code == 422, response.text
    assert named in response.json()["detail"][0]["msg"]
    assert counts(service) == before


def test_csv_with_a_bom_is_accepted(service: Service) -> None:
    response = upload(service, "\ufeff" + CSV_OK)
    assert response.status_code == 201, response.text
    assert response.json()["n_points"] > 100


def test_overlong_names_are_422(service: Service) -> None:
    before = counts(service)
    assert upload(service, CSV_OK, name="x" * 100_000).status_code == 422
    long_json = {"name": "x" * 100_000, "run_id": 1}
    assert service.client.post("/api/calibrations", json=long_json).status_code == 422
    assert counts(service) == before


def test_a_poisoned_calibration_row_no_longer_breaks_the_listing(service: Service) -> None:
    with sqlite3.connect(service.db_path) as conn:  # as stored by an older server
        conn.execute(
            "INSERT INTO calibration (name, source, created_at, n_points) VALUES (?, 'csv', "
            "'2026-01-01 00:00:00', 0)",
            ("y" * 100_000,),
        )
        (row_id,) = conn.execute("SELECT max(id) FROM calibration").fetchone()
    listing = service.client.get("/api/calibrations")
    assert listing.status_code == 200 and any(c["id"] == row_id for c in listing.json())
    assert service.client.delete(f"/api/calibrations/{row_id}").status_code == 204
    assert service.client.delete(f"/api/calibrations/{row_id}").status_code == 404
    assert all(c["id"] != row_id for c in service.client.get("/api/calibrations").json())


def test_uploads_past_the_limit_are_413(service_factory: ServiceFactory) -> None:
    service = service_factory(env={"ANTRUM_UPLOAD_MAX_BYTES": "50000"})
    big = "delta_mm,force_n\n" + "1.0,0.1\n" * 20_000  # 160 kB
    response = upload(service, big)
    assert response.status_code == 413 and "50000" in response.json()["detail"]
    assert service.count("calibration") == 0
    assert upload(service, CSV_OK).status_code == 201  # under the limit: fine
    # no Content-Length (chunked): refused as the bytes arrive
    chunked = service.client.post(
        "/api/calibrations", content=iter([b'{"name": "x", "run_id": 1, "p": "', b"z" * 60_000,
                                            b'"}']), headers=JSON,
    )  # fmt: skip
    assert chunked.status_code == 413


def test_json_bodies_past_the_limit_are_413_unread(service_factory: ServiceFactory) -> None:
    service = service_factory(env={"ANTRUM_JSON_BODY_MAX_BYTES": "10000"})
    padded = {**GOOD, "notes": "x" * 20_000}
    response = service.client.post("/api/runs", json=padded)
    assert response.status_code == 413, response.text
    assert "10000 bytes (ANTRUM_JSON_BODY_MAX_BYTES)" in response.json()["detail"]
    # no Content-Length (chunked): refused at the first byte past the limit
    body = json.dumps(padded).encode()
    chunks = iter([body[:6000], body[6000:12000], body[12000:]])
    chunked = service.client.post("/api/runs", content=chunks, headers=JSON)
    assert chunked.status_code == 413
    assert service.count("run") == 0
    # under the limit, streamed in pieces: read whole and handed to the route
    small = json.dumps(GOOD).encode()
    pieces = iter([small[:10], small[10:]])
    assert service.client.post("/api/runs", content=pieces, headers=JSON).status_code == 201
    assert service.count("run") == 1
    no_tracebacks(service)


def test_a_run_beyond_the_sample_budget_is_422(service_factory: ServiceFactory) -> None:
    service = service_factory(env={"ANTRUM_SAMPLE_BUDGET_STEPS": "1000"})
    response = service.client.post("/api/runs", json={**GOOD, "duration_s": 60, "rate_hz": 100})
    assert response.status_code == 422 and "sample budget" in response.text
    assert service.count("run") == 0
    assert service.client.post("/api/runs", json={**GOOD, "duration_s": 5}).status_code == 201
