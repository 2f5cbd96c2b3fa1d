"""What the browser tests share besides the server (tests/support/harness.py): the page's number
format, the page error record and screenshots at a width."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from harness import REPO

SCREENSHOTS = REPO / "test-output" / "screenshots"


def shoot(page: Any, stem: str, width: int, locator: str | None = None) -> None:
    """SCREENSHOTS/{stem}_{width}.png at `width` px wide (the whole page, or one element), the
    page back at 1440 px after."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.set_viewport_size({"width": width, "height": 900})
    page.wait_for_timeout(400)  # the plots follow their container's width
    path = str(SCREENSHOTS / f"{stem}_{width}.png")
    if locator is None:
        page.screenshot(path=path, full_page=True)
    else:
        page.locator(locator).screenshot(path=path)
    page.set_viewport_size({"width": 1440, "height": 900})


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
