"""What the browser tests share: the running server's client and the page error record."""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

REPO_ROOT = Path(__file__).resolve().parents[2]
SCREENSHOTS = REPO_ROOT / "test-output" / "screenshots"


def page_number(value: float, digits: int = 4) -> str:
    """A number as the page prints it (web/js/units.js fmt, between 1e-6 and 1e15): `digits`
    significant figures in fixed notation with trailing zeros, an exact integer as itself, a
    magnitude of 10^digits or more to the unit, a true minus sign."""
    magnitude = abs(value)
    if magnitude == 0:
        return "0"
    if float(magnitude).is_integer():
        text = str(int(magnitude))
    else:
        rounded = float(f"{magnitude:.{digits - 1}e}")
        if rounded >= 10**digits:
            text = str(round(magnitude))
        else:
            places = max(0, digits - 1 - math.floor(math.log10(rounded)))
            text = f"{rounded:.{places}f}"
    return f"\u2212{text}" if value < 0 else text


def significant_figures(text: str) -> int:
    """How many significant figures a fixed-notation number shows ("0.3000": 4, "0.3": 1)."""
    digits = text.lstrip("\u2212-+").replace(".", "").lstrip("0")
    return len(digits)


@dataclass
class Server:
    """The running service: its base URL, the viser port, its log and a small JSON client."""

    base_url: str
    viser_port: int
    log_path: Path
    client: httpx.Client

    def get(self, path: str, **params: Any) -> Any:
        response = self.client.get(path, params=params or None)
        response.raise_for_status()
        return response.json()

    def post(self, path: str, body: dict[str, Any] | None = None) -> httpx.Response:
        return self.client.post(path, json=body or {})

    def start_run(self, **body: Any) -> dict[str, Any]:
        response = self.post("/api/runs", body)
        assert response.status_code == 201, response.text
        return dict(response.json())

    def wait_run(self, run_id: int, timeout_s: float = 60.0) -> dict[str, Any]:
        """Poll until the run has ended and its metrics are stored (the writer finalises it)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            run = self.get(f"/api/runs/{run_id}")
            if run["status"] not in ("pending", "running") and self.idle():
                return dict(run)
            time.sleep(0.2)
        raise AssertionError(f"run {run_id} still live after {timeout_s} s: {run}")

    def idle(self) -> bool:
        return self.get("/api/status")["live_run_id"] is None

    def stop_live(self) -> None:
        """Leave the server idle for the next test (stop whatever is live and wait)."""
        live = self.get("/api/status")["live_run_id"]
        if live is not None:
            self.post(f"/api/runs/{live}/stop")
            self.wait_run(live)


@dataclass
class PageErrors:
    """What went wrong in the page: console errors, uncaught exceptions, failed requests."""

    console: list[str] = field(default_factory=list)
    page: list[str] = field(default_factory=list)
    http: list[str] = field(default_factory=list)
    expected: list[tuple[int, str]] = field(default_factory=list)

    def expect_http(self, status: int, path_pattern: str) -> None:
        """Allow responses with this status on URLs matching path_pattern (a deliberate 4xx):
        Chromium also logs each one as a console error "Failed to load resource"."""
        self.expected.append((status, path_pattern))

    def _allowed(self, status: int, url: str) -> bool:
        return any(s == status and re.search(p, url) for s, p in self.expected)

    def unexpected(self) -> list[str]:
        http = [h for h in self.http if not self._allowed(*_status_url(h))]
        console = [c for c in self.console if not self._expected_console(c)]
        return self.page + http + console

    def _expected_console(self, text: str) -> bool:
        match = re.search(r"status of (\d+).*?@ (\S+)", text)
        return bool(match) and self._allowed(int(match.group(1)), match.group(2))


def _status_url(entry: str) -> tuple[int, str]:
    status, url = entry.split(" ", 1)
    return int(status), url
