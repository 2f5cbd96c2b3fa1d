"""Every invalid value gets its status and a message naming the field, and nothing is written;
a configured token guards every mutating endpoint (reads: test_service_exposure.py); no token
means loopback only."""

from __future__ import annotations

import os
import subprocess
import sys
from typing import TYPE_CHECKING, Any

import pytest

from backend.runconfig.model import MAX_DURATION_S

if TYPE_CHECKING:
    from harness import Service, ServiceFactory

TABLES = ("run", "sample_block", "sample_envelope", "event", "calibration")
GOOD = {"object": "none", "mode": "custom", "duration_s": 1.0, "realtime": False}

BAD_RUNS: list[tuple[dict[str, Any], str]] = [
    ({"admittance": {"mass_kg": 0}}, "mass_kg"),
    ({"admittance": {"mass_kg": -2}}, "mass_kg"),
    ({"admittance": {"damping_n_s_per_m": -1}}, "damping_n_s_per_m"),
    ({"admittance": {"stiffness_n_per_m": 0}}, "stiffness_n_per_m"),
    ({"admittance": {"mass_kg": 0.001, "stiffness_n_per_m": 1e6}}, "Nyquist"),
    ({"mode": "sleepy"}, "mode"),
    ({"duration_s": 0}, "duration_s"),
    ({"duration_s": -5}, "duration_s"),
    ({"duration_s": MAX_DURATION_S + 1}, "duration_s"),
    ({"object": "brick"}, "object"),
    ({"object": "calibration:999"}, "calibration"),
    ({"object": ""}, "object"),
    ({"rate_hz": 0}, "rate_hz"),
    ({"trajectory": {"frequency_hz": 2.0}}, "frequency_hz"),
    ({"trajectory": {"amplitude_mm": 10, "amplitude_m": 0.01}}, "amplitude"),
    ({"trajectory": {"amplitude_scale": [1, 1, 1]}}, "amplitude_scale"),
    ({"mode": "fasting", "trajectory": {"frequency_hz": 0.2}}, "trajectory"),
    ({"colour": "red"}, "colour"),
]


def counts(service: Service) -> dict[str, int]:
    return {t: service.count(t) for t in TABLES}


@pytest.mark.parametrize(("change", "named"), BAD_RUNS, ids=[n for _, n in BAD_RUNS])
def test_invalid_run_is_422_naming_the_field_and_writes_nothing(
    service: Service, change: dict[str, Any], named: str
) -> None:
    before = counts(service)
    response = service.client.post("/api/runs", json={**GOOD, **change})
    assert response.status_code == 422, response.text
    assert named in response.text
    assert_one_shape(response.json())
    assert counts(service) == before


def assert_one_shape(body: dict[str, Any]) -> None:
    """Every 422: {"detail": [{"loc": [...], "msg": ..., "type": ...}]}, msg in plain words, and
    nothing else (pydantic's "input" echoed the refused value, however long, and "ctx")."""
    assert isinstance(body["detail"], list) and body["detail"], body
    for item in body["detail"]:
        assert set(item) == {"loc", "msg", "type"}, item
        assert item["loc"][0] in ("body", "query", "path"), item
        assert item["msg"] and not item["msg"].startswith("Value error"), item


def test_every_422_has_one_shape_naming_the_field(service: Service) -> None:
    """pydantic's refusals, a model validator's, the domain's sentences (a run, a gain change,
    a study, a query) all come as the list OpenAPI documents, loc naming the field."""
    client = service.client
    cases = [
        (client.post("/api/runs", json={**GOOD, "duration_s": 0}), ["body", "duration_s"]),
        (client.post("/api/runs", json={**GOOD, "trajectory": {"amplitude_mm": 10,
         "amplitude_m": 0.01}}), ["body", "trajectory"]),
        (client.post("/api/runs", json={**GOOD, "object": "calibration:999"}), ["body"]),
        (client.post("/api/studies", json={"space": {"mass_kg": {"low": 2, "high": 1}}}),
         ["body", "space", "mass_kg"]),
        (client.post("/api/studies", json={"space": {"stiffness": {"values": [1]}}}),
         ["body", "space"]),
        (client.get("/api/events", params={"since": "soon"}), ["query", "since"]),
        (client.post("/api/runs", json={**GOOD, "mode": "identify", "duration_s": 20,
         "rate_hz": 18}), ["body", "duration_s"]),
        (client.post("/api/runs", json={**GOOD, "trajectory": {"phase_rad": [0, 0, 7, 0, 0]}}),
         ["body", "trajectory", "phase_rad", 2]),
        (client.post("/api/runs", json={**GOOD, "name": "x" * 10_000}), ["body", "name"]),
        (client.post("/api/studies", json={"space": {"banana": {"values": [1]}}}), ["body"]),
        (client.post("/api/studies", json={"space": {"mass_kg": {"values": [10]}},
         "base": {"duration_s": 5}}), ["body", "base", "duration_s"]),
        (client.post("/api/studies", json={"space": {"mass_kg": {"values": [10]}},
         "objects": ["pizza"]}), ["body", "objects"]),
        (client.post("/api/studies", json={"space": {"mass_kg": {"low": -5, "high": 10,
         "steps": 3}}}), ["body", "space", "mass_kg"]),
        (client.post("/api/studies", json={"space": {"mass_kg": {"values": [10]}},
         "base": {"admittance": {"damping_n_s_per_m": -1}}}),
         ["body", "base", "admittance", "damping_n_s_per_m"]),
    ]  # fmt: skip
    for response, loc in cases:
        assert response.status_code == 422, response.text
        body = response.json()
        assert_one_shape(body)
        assert body["detail"][0]["loc"][: len(loc)] == loc, body
        assert len(response.content) < 2000, "a refusal does not echo the request back"
    short = client.post(
        "/api/runs", json={**GOOD, "mode": "identify", "duration_s": 20, "rate_hz": 18}
    ).json()["detail"][0]["msg"]
    assert "at least 1000 control steps" in short and "at least 56 s" in short, short
    nyquist = client.post(
        "/api/runs", json={**GOOD, "admittance": {"mass_kg": 0.001, "stiffness_n_per_m": 1e6}}
    ).json()["detail"]
    assert nyquist[0]["loc"] == ["body", "admittance"] and "Nyquist" in nyquist[0]["msg"]
    schema = client.get("/openapi.json").json()["components"]["schemas"]
    detail = schema["HTTPValidationError"]["properties"]["detail"]
    assert detail["type"] == "array" and detail["items"]["$ref"].endswith("/ValidationError")
    assert schema["ValidationError"]["required"] == ["loc", "msg", "type"]


def test_admittance_in_the_run_pages_words(service: Service) -> None:
    """Found by a user's trial (issue 20): `"admittance": "off"`, the page's word, was a 422
    that did not say what is accepted."""
    for word, enabled in (("off", False), ("on", True)):
        run = service.start_run(**GOOD, admittance=word)
        assert run["config"]["admittance"]["enabled"] is enabled
        assert service.wait_run(run["id"])["status"] == "completed"
    for wrong in ("of", True, 1):
        response = service.client.post("/api/runs", json={**GOOD, "admittance": wrong})
        assert response.status_code == 422, response.text
        (item,) = response.json()["detail"]
        assert item["loc"] == ["body", "admittance"], item
        assert item["msg"].startswith('expected "on", "off" or an object like {"enabled": false'), (
            item
        )


def test_refusals_in_plain_words(service: Service) -> None:
    """Where pydantic's own words say too little: a body that is not JSON, a list too short, a
    number too large for a float, a NaN refused by a bound."""
    client = service.client
    broken = client.post(
        "/api/runs", content=b'{"object": "none",', headers={"content-type": "application/json"}
    ).json()["detail"][0]
    assert broken["loc"][0] == "body" and broken["type"] == "json_invalid", broken
    assert broken["msg"].startswith("the body is not valid JSON: "), broken
    assert "at character 18" in broken["msg"], broken
    empty = client.post("/api/studies", json={"space": {"mass_kg": {"values": [10]}},
                        "objects": []}).json()["detail"][0]  # fmt: skip
    assert empty["loc"] == ["body", "objects"], empty
    assert empty["msg"] == "needs at least 1 item(s), got 0", empty
    huge = client.post(
        "/api/runs", content=b'{"object": "none", "duration_s": 1' + b"0" * 400 + b"}",
        headers={"content-type": "application/json"},
    ).json()["detail"][0]  # fmt: skip
    assert huge["loc"] == ["body", "duration_s"], huge
    assert huge["msg"] == "is too large for a number: 401 digits (at most about 1.8e308)", huge
    for nan in ("nan", "NaN"):
        item = client.get("/api/runs/1/samples", params={"t0": nan}).json()["detail"][0]
        assert item["loc"] == ["query", "t0"] and item["msg"] == f"must be a number, got '{nan}'"
    body = b'{"object": "none", "duration_s": NaN}'
    headers = {"content-type": "application/json"}
    item = client.post("/api/runs", content=body, headers=headers).json()["detail"][0]
    assert item["loc"] == ["body", "duration_s"] and "finite number" in item["msg"], item


CSV_CASES = [
    ("x,force_n\n1,2\n", "line 1"),
    ("delta_mm,force_n\n1.0,0.1\n1.5,abc\n", "line 3, column force_n"),
    ("delta_m,force_n\n0.001,0.1\n0.002\n", "line 3: expected 2 columns"),
    ("delta_mm,force_n\n1.0,nan\n", "line 2, column force_n"),
    ("delta_mm,force_n\n", "no data rows"),
    ("delta_mm,force_n\n1,0.1\n2,0.2\n", "samples"),  # too few points to fit three phases
]


@pytest.mark.parametrize(("text", "named"), CSV_CASES)
def test_malformed_calibration_csv_is_422_with_line_and_column(
    service: Service, text: str, named: str
) -> None:
    before = counts(service)
    files = {"file": ("cal.csv", text.encode(), "text/csv")}
    response = service.client.post("/api/calibrations", data={"name": "bad"}, files=files)
    assert response.status_code == 422, response.text
    (item,) = response.json()["detail"]
    assert named in item["msg"]
    assert counts(service) == before


def test_calibration_json_errors(service: Service) -> None:
    before = counts(service)
    assert (
        service.client.post("/api/calibrations", json={"name": "x", "run_id": 9999}).status_code
        == 404
    )
    response = service.client.post("/api/calibrations", json={"run_id": 1})
    assert response.status_code == 422 and "name" in response.text
    assert counts(service) == before


def test_token_guards_every_mutating_endpoint(service_factory: ServiceFactory) -> None:
    service = service_factory(env={"ANTRUM_API_TOKEN": "s3cret"})
    mutating = [
        ("post", "/api/runs", GOOD),
        ("post", "/api/runs/1/stop", None),
        (
            "put",
            "/api/runs/1/admittance",
            {"mass_kg": 1, "damping_n_s_per_m": 1, "stiffness_n_per_m": 1},
        ),
        ("put", "/api/runs/1/mode", {"mode": "fasting"}),
        ("post", "/api/estop", None),
        ("delete", "/api/runs/1", None),
        ("post", "/api/calibrations", {"name": "x", "run_id": 1}),
    ]
    for method, path, body in mutating:
        for headers in ({}, {"Authorization": "Bearer wrong"}):
            response = service.client.request(method, path, json=body, headers=headers)
            assert response.status_code == 401, (method, path)
    assert service.count("run") == 0
    ok = service.client.post("/api/runs", json=GOOD, headers={"Authorization": "Bearer s3cret"})
    assert ok.status_code == 201


def test_serve_refuses_a_public_host_without_a_token(tmp_path: Any) -> None:
    env = {k: v for k, v in os.environ.items() if k != "ANTRUM_API_TOKEN"}
    env["ANTRUM_DATABASE_URL"] = f"sqlite:///{tmp_path}/x.db"
    result = subprocess.run(
        [sys.executable, "-m", "backend.cli.main", "serve", "--host", "0.0.0.0", "--port", "1"],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=60,
    )
    assert result.returncode == 2
    assert "refusing to bind to '0.0.0.0' without an API token" in result.stderr
    assert not (tmp_path / "x.db").exists()
