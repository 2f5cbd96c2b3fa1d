"""What a new user found (issue 13 and 11 review): compare says when its two runs' metrics
cover windows of different length (a run stopped early keeps less of the cycle: a −35 % cycle
frequency was the window's, not the controller's), and an identify run too short to be
identified is refused when it is started."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from service_fixtures import ServiceFactory

pytest_plugins = ["service_fixtures"]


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
