"""What a new user found (issue 13 and 11 review): compare says when its two runs' metrics
cover windows of different length (a run stopped early keeps less of the cycle: a −35 % cycle
frequency was the window's, not the controller's), and an identify run too short to be
identified is refused when it is started."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from harness import ServiceFactory


def _run(service: Any, duration_s: float, enabled: bool) -> int:
    body = {"object": "gelatin-round", "duration_s": duration_s, "realtime": False,
            "admittance": {"enabled": enabled}}  # fmt: skip
    run = service.start_run(**body)
    assert service.wait_run(run["id"])["status"] == "completed"
    return int(run["id"])


def _window_warnings(service: Any, a: int, b: int) -> list[str]:
    body = service.client.get("/api/compare", params={"a": a, "b": b}).json()
    return [w for w in body["warnings"] if "windows of different length" in w]


def test_compare_warns_when_the_windows_differ(service_factory: ServiceFactory) -> None:
    service = service_factory()
    off = _run(service, 25.0, enabled=False)
    on_short = _run(service, 21.0, enabled=True)
    on_equal = _run(service, 25.0, enabled=True)
    (warning,) = _window_warnings(service, off, on_short)
    assert f"run #{off}" in warning and f"run #{on_short}" in warning
    assert "(10.0-24.9 s)" in warning and "(10.0-20.9 s)" in warning
    assert _window_warnings(service, off, on_equal) == []


def _study(service: Any, body: dict[str, Any]) -> dict[str, Any]:
    created = service.client.post("/api/studies", json=body)
    assert created.status_code == 201, created.text
    return dict(service.wait_study(created.json()["id"], timeout_s=120.0))


def test_a_study_none_of_whose_candidates_can_run_is_refused(
    service_factory: ServiceFactory,
) -> None:
    """At 1 Hz the Nyquist rate is π rad/s: ω_a = √(K/M) of K 300 and 1000 N/m (M 10 kg) is
    above it, of K 3 N/m below. The baseline runs admittance off, so its gains are not checked."""
    service = service_factory()
    base = {"rate_hz": 1, "duration_s": 25}
    none = {"space": {"stiffness_n_per_m": {"values": [300, 1000]}}, "base": base}
    refused = service.client.post("/api/studies", json=none)
    assert refused.status_code == 422, refused.text
    assert "no candidate of this study can run" in refused.text
    assert refused.json()["detail"][0]["loc"] == ["body", "space", "stiffness_n_per_m"]
    assert "Nyquist" in refused.text and "raise base.rate_hz" in refused.text
    assert service.client.get("/api/studies").json()["count"] == 0

    one = _study(service, {"space": {"stiffness_n_per_m": {"values": [3, 1000]}}, "base": base})
    assert one["status"] == "completed", one["reason"]
    points = service.client.get(f"/api/studies/{one['id']}/points").json()
    assert [(p["kind"], p["status"]) for p in points] == [
        ("baseline", "done"), ("candidate", "done"), ("candidate", "refused")
    ]  # fmt: skip
    assert one["summary"]["recommended"]["params"] == {"stiffness_n_per_m": 3.0}
