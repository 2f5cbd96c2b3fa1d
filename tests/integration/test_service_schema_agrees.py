"""The OpenAPI document says what the server accepts: each value schemathesis found where the
schema said yes and the server no (or the other way round) now gets the same answer from both,
and every refusal is a 422 whose loc names the field. (test_service_schemathesis_open.py and
_token.py run the whole document; these are its findings, one by one.)"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import pytest

from backend.runconfig.model import MAX_ID, MIN_RATE_HZ

if TYPE_CHECKING:
    from harness import Service, ServiceFactory

ABOVE_SQLITE = 2**63 + 191  # 9223372036854775999: a float's 2^63 let it through the schema


@pytest.fixture(scope="module")
def ended(service: Service) -> dict[str, Any]:
    """A short run that has ended (replays nothing)."""
    run = service.start_run(object="none", duration_s=1.0, realtime=False)
    return service.wait_run(run["id"])


def _refused(response: Any, loc: list[Any]) -> str:
    """The 422's message for the field at `loc` (the test fails unless one names it)."""
    assert response.status_code == 422, response.text
    items = response.json()["detail"]
    found = [item for item in items if item["loc"][: len(loc)] == loc]
    assert found, (loc, items)
    return str(found[0]["msg"])


def _schema(service: Service, name: str) -> dict[str, Any]:
    document = service.client.get("/openapi.json").json()
    return dict(document["components"]["schemas"][name])


def test_profile_ids_to_compare_are_ids(service: Service) -> None:
    response = service.client.get("/api/profiles/compare", params={"ids": [0, 0]})
    _refused(response, ["query", "ids", 0])
    document = service.client.get("/openapi.json").json()
    (ids,) = document["paths"]["/api/profiles/compare"]["get"]["parameters"]
    assert ids["schema"]["items"] == {"type": "integer", "minimum": 1, "maximum": MAX_ID}


def test_a_difference_with_no_other_run_is_a_conflict_not_a_bad_request(
    service: Service, ended: dict[str, Any]
) -> None:
    """`against` is optional (a replay's default is its source): for a run that replays none
    the request is well formed and the run's state refuses it."""
    response = service.client.get(f"/api/runs/{ended['id']}/difference")
    assert response.status_code == 409 and "?against=" in response.text
    document = service.client.get("/openapi.json").json()
    assert "409" in document["paths"]["/api/runs/{run_id}/difference"]["get"]["responses"]


def test_sample_fields_are_the_listed_ones(service: Service, ended: dict[str, Any]) -> None:
    url = f"/api/runs/{ended['id']}/samples"
    for bad in ("", "speed"):
        msg = _refused(service.client.get(url, params={"fields": bad}), ["query", "fields"])
        assert "choose from" in msg and "force_n" in msg
    document = service.client.get("/openapi.json").json()
    parameters = document["paths"]["/api/runs/{run_id}/samples"]["get"]["parameters"]
    (fields,) = [p for p in parameters if p["name"] == "fields"]
    assert "force_n" in fields["schema"]["items"]["enum"]


@pytest.mark.parametrize("operator", ["", "   ", "\x1c\u3000\t"])
def test_an_acknowledgement_names_someone(service: Service, operator: str) -> None:
    """White space alone (Python's, \\x1c and the ideographic space too) is nobody, and the
    schema's pattern says so in characters a JSON Schema regex reads the same way."""
    body = {"keys": ["event:987654"], "operator": operator}
    msg = _refused(service.client.post("/api/alarms/ack", json=body), ["body", "operator"])
    assert "say who acknowledges" in msg
    named = service.client.post("/api/alarms/ack", json={**body, "operator": " sj "})
    assert named.status_code == 404  # the name passes; the alarm is unknown
    pattern = _schema(service, "AlarmAckIn")["properties"]["operator"]["pattern"]
    assert pattern.startswith("^[^\\x00]*[^") and "\\u3000" in pattern


def test_ids_above_sqlites_integers_are_refused_by_the_schema_too(service: Service) -> None:
    msg = _refused(
        service.client.post("/api/profiles", json={"run_id": ABOVE_SQLITE}), ["body", "run_id"]
    )
    assert str(MAX_ID) in msg
    run_id = _schema(service, "ProfileCreate")["properties"]["run_id"]
    assert run_id["maximum"] == MAX_ID and isinstance(run_id["maximum"], int)
    apply = service.client.post("/api/studies/1/apply", json={"candidate": ABOVE_SQLITE})
    _refused(apply, ["body", "candidate"])
    candidate = _schema(service, "ApplyGains")["properties"]["candidate"]["anyOf"][0]
    assert candidate["type"] == "integer" and "exclusiveMaximum" in candidate


def test_a_rate_below_the_slowest_wave_s_nyquist_rate_is_refused(service: Service) -> None:
    for rate_hz in (5e-324, MIN_RATE_HZ / 2):
        body = {"rate_hz": rate_hz, "duration_s": 1.0, "realtime": False}
        _refused(service.client.post("/api/runs", json=body), ["body", "rate_hz"])
        study = {"space": {"mass_kg": {"values": [10]}}, "base": {"rate_hz": rate_hz}}
        _refused(service.client.post("/api/studies", json=study), ["body", "base", "rate_hz"])
    assert _schema(service, "RunCreate")["properties"]["rate_hz"]["anyOf"][0]["minimum"] == 1.0
    limits = service.client.get("/api/config/defaults").json()["limits"]
    assert limits["rate_hz"]["minimum"] == MIN_RATE_HZ


def test_a_study_space_names_parameters_and_says_values_or_a_range(service: Service) -> None:
    cases = [
        ({"": {}}, ["body", "space"]),
        ({"mass_kg": {}}, ["body", "space", "mass_kg"]),
        ({"mass_kg": {"low": 1}}, ["body", "space", "mass_kg"]),
        ({"mass_kg": {"values": None}}, ["body", "space", "mass_kg"]),
    ]
    for space, loc in cases:
        _refused(service.client.post("/api/studies", json={"space": space}), loc)
    schema = service.client.get("/openapi.json").json()["components"]["schemas"]
    assert "mass_kg" in schema["StudySpec"]["properties"]["space"]["propertyNames"]["enum"]
    shapes = schema["ParameterRange"]["anyOf"]
    assert [shape["required"] for shape in shapes] == [["values"], ["low", "high"]]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"realtime": 0}, "realtime"),
        ({"realtime": "true"}, "realtime"),
        ({"duration_s": "1"}, "duration_s"),
        ({"seed": True}, "seed"),
        ({"admittance": {"enabled": 1}}, "admittance"),
        ({"trajectory": {"amplitude_scale": ["1", 1, 1, 1, 1]}}, "trajectory"),
    ],
)
def test_a_body_s_values_have_the_json_types_of_its_schema(
    service: Service, ended: dict[str, Any], change: dict[str, Any], field: str
) -> None:
    """pydantic's lax mode read 0 as false and "1" as 1.0: the schema says neither."""
    body = {"duration_s": 1.0, "realtime": False, "object": "none", **change}
    _refused(service.client.post("/api/runs", json=body), ["body", field])
    if "realtime" in change:
        replay = service.client.post(f"/api/runs/{ended['id']}/replay", json=change)
        _refused(replay, ["body", "realtime"])


def test_an_integral_number_is_an_integer(service: Service) -> None:
    """JSON Schema's integer includes 4.0; strict mode's int alone would refuse it."""
    body = {"duration_s": 1.0, "realtime": False, "object": "none", "seed": 4.0}
    run = service.start_run(**body)
    assert service.wait_run(run["id"])["config"]["simulation"]["seed"] == 4
    _refused(service.client.post("/api/runs", json={**body, "seed": 4.5}), ["body", "seed"])


@pytest.mark.parametrize("contact_m", [[], [0.01, 0.01], [0.01] * 6])
def test_contact_points_are_one_or_one_per_bellow(
    service: Service, ended: dict[str, Any], contact_m: list[float]
) -> None:
    """Two to four values were a 500 (contact_list's ValueError escaped the route)."""
    body = {"name": "x", "run_id": ended["id"], "contact_m": contact_m}
    _refused(service.client.post("/api/calibrations", json=body), ["body", "contact_m"])
    shape = _schema(service, "CalibrationFromRun")["properties"]["contact_m"]["anyOf"][1]
    assert shape["anyOf"] == [{"maxItems": 1}, {"minItems": 5}]


def test_a_method_no_route_takes_is_405_before_the_token_is_asked_for(
    service_factory: ServiceFactory,
) -> None:
    service = service_factory(env={"ANTRUM_API_TOKEN": "s3cret"})
    for method, path in (("PATCH", "/api/runs"), ("PUT", "/api/studies/1"), ("GET", "/api/estop")):
        response = service.client.request(method, path)
        assert response.status_code == 405, (method, path, response.text)
        assert method not in response.headers["allow"]
    assert service.client.get("/api/runs").status_code == 401
    document = service.client.get("/openapi.json").json()
    assert document["components"]["securitySchemes"]["bearer"]["scheme"] == "bearer"
    assert document["paths"]["/api/runs"]["get"]["security"] == [{"bearer": []}]
    assert "security" not in document["paths"]["/api/health"]["get"]
