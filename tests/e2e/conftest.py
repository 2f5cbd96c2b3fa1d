"""Browser tests against the real service: `antrum serve` in a subprocess on free ports with a
temporary SQLite database and the viser 3D view, driven by Debian's Chromium through Playwright.

Fixtures: `server` (tests/support/harness.py's Service, with its 3D view), `browser_context`
(one Chromium for the module, a fresh user-data-dir), `other_browser` (a tab in a second Chromium
with its own profile), and `page` (a new tab per test that records console errors, page errors and
failed requests, saves a screenshot under test-output/screenshots/ and fails the test on any error
it was not told to expect).
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from e2e_support import SCREENSHOTS, PageErrors
from harness import Service

CHROMIUM = Path(os.environ.get("ANTRUM_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    # without these Chromium's own background connections are refused by a closed network
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
PAGE_TIMEOUT_MS = 20_000


# Module scope, not session: Playwright's sync API keeps an event loop running in this thread
# while it is open, which would break every later test in the session that calls asyncio.run().
@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """The real service with its 3D view, its live stream at 20 Hz."""
    folder = tmp_path_factory.mktemp("antrum-e2e")
    service = Service(folder / "antrum.db", env={"ANTRUM_STREAM_HZ": "20"}, viser=True)
    try:
        yield service.start()
    finally:
        service.close()


@pytest.fixture(scope="module")
def playwright_driver() -> Iterator[Any]:
    if not CHROMIUM.exists():
        pytest.fail(
            f"Chromium not found at {CHROMIUM}: the browser tests need Debian's Chromium. Install "
            "it with `sudo apt-get update && sudo apt-get install -y chromium` (or point "
            "ANTRUM_CHROMIUM at a Chromium binary)",
            pytrace=False,
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        yield playwright


@pytest.fixture(scope="module")
def browser_context(
    playwright_driver: Any, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Any]:
    context = playwright_driver.chromium.launch_persistent_context(
        str(tmp_path_factory.mktemp("chromium-profile")),
        executable_path=str(CHROMIUM),
        headless=True,
        args=CHROMIUM_ARGS,
        viewport={"width": 1440, "height": 900},
        accept_downloads=True,
    )
    context.set_default_timeout(PAGE_TIMEOUT_MS)
    try:
        yield context
    finally:
        context.close()


@pytest.fixture
def other_browser(playwright_driver: Any, server: Service) -> Iterator[Any]:
    """A second Chromium with its own profile (another operator's browser): a tab on the page."""
    browser = playwright_driver.chromium.launch(
        executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS
    )
    try:
        tab = browser.new_context(viewport={"width": 1440, "height": 900}).new_page()
        tab.set_default_timeout(PAGE_TIMEOUT_MS)
        tab.add_init_script(
            "if (window === window.top) window.localStorage.setItem('antrum.view3d', 'off')"
        )
        tab.goto(server.url + "/")
        tab.wait_for_selector("body[data-ready='true']")
        yield tab
    finally:
        browser.close()


def _request_failed(errors: PageErrors, request: Any) -> None:
    # ERR_ABORTED is a load cancelled by the page itself (closing the tab, a replaced iframe)
    if "ERR_ABORTED" not in str(request.failure):
        errors.page.append(f"request failed: {request.url} {request.failure}")


@pytest.fixture
def page_errors() -> PageErrors:
    return PageErrors()


@pytest.fixture
def page(
    browser_context: Any, server: Service, page_errors: PageErrors, request: pytest.FixtureRequest
) -> Iterator[Any]:
    tab = browser_context.new_page()

    def on_console(message: Any) -> None:
        if message.type == "error":
            where = message.location.get("url", "") if message.location else ""
            page_errors.console.append(f"{message.text} @ {where}")

    tab.on("console", on_console)
    tab.on("pageerror", lambda exc: page_errors.page.append(f"uncaught: {exc}"))
    tab.on("response", lambda r: r.status >= 400 and page_errors.http.append(f"{r.status} {r.url}"))
    tab.on("requestfailed", lambda r: _request_failed(page_errors, r))
    # the viser view renders in software here (no GPU) and slows everything down: hidden unless
    # a test shows it with the page's own toggle
    # (the page only: the view's own frame is another site, whose storage is not the page's)
    tab.add_init_script(
        "if (window === window.top) window.localStorage.setItem('antrum.view3d', 'off')"
    )
    tab.goto(server.url + "/")
    tab.wait_for_selector("body[data-ready='true']")
    try:
        yield tab
    finally:
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        name = re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name)
        with contextlib.suppress(Exception):
            tab.screenshot(path=str(SCREENSHOTS / f"{name}.png"), full_page=True)
        tab.close()
        server.stop_live()
    problems = page_errors.unexpected()
    assert not problems, "errors in the page:\n" + "\n".join(problems)
