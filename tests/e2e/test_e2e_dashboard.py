"""The dashboard in a real browser against the real service: status bar, a live run with its
plots and 3D view, live tuning, the server's refusal of invalid gains, and the emergency stop."""

from __future__ import annotations

import math
import os
import re
import time
from typing import Any
from urllib.parse import urlsplit

import pytest
from e2e_support import SCREENSHOTS, PageErrors
from harness import REPO, Service
from playwright.sync_api import expect

# Alone (make test runs it after the parallel part): the browser renders in software and its
# waits are bounded in wall time (a frame settling, a message within 5 s); beside other
# workers two of them failed on a fresh clone (-n 3).
pytestmark = pytest.mark.alone

FORCE_PLOT = "#live-plots figure[data-chart='force_n']"
LIVE_TIMEOUT_MS = 30_000


def plotted_points(page: Any, selector: str = FORCE_PLOT) -> int:
    return int(page.locator(selector).get_attribute("data-points") or 0)


def wait_points_above(page: Any, n: int, selector: str = FORCE_PLOT) -> int:
    page.wait_for_function(
        "([sel, n]) => Number(document.querySelector(sel)?.dataset.points || 0) > n",
        arg=[selector, n],
        timeout=LIVE_TIMEOUT_MS,
    )
    return plotted_points(page, selector)


def live_run_in_page(page: Any, run_id: int) -> None:
    expect(page.locator("#st-run")).to_contain_text(f"#{run_id}", timeout=LIVE_TIMEOUT_MS)


def wait_running(server: Service, run_id: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while (status := server.get(f"/api/runs/{run_id}")["status"]) == "pending":
        assert time.monotonic() < deadline, f"run {run_id} still pending after {timeout_s} s"
        time.sleep(0.1)
    assert status == "running", status


def server_message(server: Service, method: str, path: str, body: dict[str, Any]) -> str:
    """The server's own words for a refused request (what the page must show)."""
    response = server.client.request(method, path, json=body)
    assert response.status_code == 422, response.text
    detail = response.json()["detail"]
    if isinstance(detail, str):
        return detail
    return "; ".join(item["msg"] for item in detail)


def save_docs_screenshot(page: Any) -> None:
    """docs/screenshot-dashboard.png for the README (only with ANTRUM_DOCS_SCREENSHOT=1):
    the dashboard with a few seconds more of the run (the view hides viser's software-GL notice
    itself: backend/view/ring_view.py)."""
    page.set_viewport_size({"width": 1440, "height": 1400})
    page.evaluate("() => window.scrollTo(0, 0)")
    page.wait_for_timeout(8000)
    page.screenshot(path=str(REPO / "docs" / "screenshot-dashboard.png"))
    page.set_viewport_size({"width": 1440, "height": 900})


def test_page_loads_with_its_assets_and_labelled_controls(page: Any, server: Service) -> None:
    expect(page.locator("#st-rig")).to_contain_text("simulated")
    expect(page.locator("#st-stream")).to_have_text("live")
    # the worker process of a fresh server imports for seconds on a loaded machine
    expect(page.locator("#st-loop")).to_have_text("idle", timeout=LIVE_TIMEOUT_MS)
    expect(page.locator("#estop")).to_be_visible()
    # every asset from the app itself (no CDN; the iframe is the service's own viser port)
    origins = page.evaluate(
        "() => performance.getEntriesByType('resource').map((e) => new URL(e.name).origin)"
    )
    viser_origin = f"http://127.0.0.1:{server.viser_port}"
    assert server.url in origins
    assert set(origins) <= {server.url, viser_origin}, origins
    icon = page.locator("link[rel='icon']").get_attribute("href")
    assert server.client.get("/" + icon).status_code == 200
    # keyboard and screen readers: every field has a label
    unlabelled = page.evaluate(
        """() => [...document.querySelectorAll('input, select, textarea')]
            .filter((e) => !e.labels?.length && !e.getAttribute('aria-label'))
            .map((e) => e.id || e.name)"""
    )
    assert unlabelled == []
    page.keyboard.press("Tab")
    assert page.evaluate("() => document.activeElement.className") == "skip-link"
    page.locator("#estop").focus()
    assert page.evaluate("() => document.activeElement.id") == "estop"
    # laptop to lab monitor: no sideways scrolling on any view
    for width, height in ((1280, 720), (1920, 1080), (2560, 1440)):
        page.set_viewport_size({"width": width, "height": height})
        for view in ("dashboard", "runs", "compare", "calibration"):
            page.click(f"nav a[data-view='{view}']")
            overflow = page.evaluate("() => document.documentElement.scrollWidth - innerWidth")
            assert overflow <= 0, (width, view, overflow)
    page.set_viewport_size({"width": 1440, "height": 900})


def test_live_run_updates_plots_and_view_and_takes_a_stiffness_change(
    page: Any, server: Service
) -> None:
    page.fill("#run-name", "e2e live")
    page.fill("#run-operator", "playwright")
    page.select_option("#run-object", "gelatin-round")
    page.select_option("#run-mode", "custom")
    # long enough for a slow machine; the test stops it
    page.fill("#run-duration", "120")
    page.check("#run-realtime")
    page.click("#btn-start")
    # the first start of a server runs its first pre-run check: seconds on a loaded machine
    expect(page.locator("#run-message")).to_contain_text("started", timeout=LIVE_TIMEOUT_MS)
    run_id = int(re.search(r"#(\d+)", page.locator("#run-message").inner_text()).group(1))
    live_run_in_page(page, run_id)
    expect(page.locator("#btn-start")).to_be_enabled()

    # the live plots grow, fed at >= 10 samples per second of run time
    first = wait_points_above(page, 5)
    wait_points_above(page, first + 10)
    # one read of what a single redraw wrote: point count and the time span it covers
    points, span_s = page.evaluate(
        """() => {
            const plots = document.querySelector('#live-plots');
            const n = Number(plots.querySelector("figure[data-chart='force_n']").dataset.points);
            return [n, Number(plots.dataset.tLast) - Number(plots.dataset.tFirst)];
        }"""
    )
    assert (points - 1) / span_s >= 10.0, (points, span_s)

    # the live displacement is drawn in mm (the stroke is 20.8 mm), never in m
    disp = page.evaluate(
        "() => document.querySelector(\"#live-plots figure[data-chart='disp_m']\").plotData"
    )
    peak_mm = max(v for series in disp[1:] for v in series if v is not None)
    assert 1.0 < peak_mm < 32.0, peak_mm

    # a stiffness change during the run: ω and ζ follow, the event comes back from the worker
    page.fill("#tune-mass-num", "10")
    page.fill("#tune-damping-num", "140")
    page.fill("#tune-stiffness-num", "600")
    expect(page.locator("#tune-omega")).to_have_text(f"{math.sqrt(600 / 10):.4g} rad/s")
    expect(page.locator("#tune-zeta")).to_have_text(f"{140 / (2 * math.sqrt(600 * 10)):.3g}")
    page.click("#btn-apply")
    expect(page.locator("#tune-message")).to_contain_text(f"Sent to run #{run_id}")
    expect(page.locator("#tune-live")).to_contain_text("K 600 N/m", timeout=LIVE_TIMEOUT_MS)
    event = page.locator("#live-events li[data-kind='gains']")
    expect(event).to_contain_text("K 600 N/m", timeout=LIVE_TIMEOUT_MS)
    stored = server.get(f"/api/runs/{run_id}/events")
    gains = [e for e in stored if e["kind"] == "gains"]
    assert gains and gains[-1]["data"]["stiffness_n_per_m"] == 600

    # the motility mode switch of the live run
    page.click("#btn-mode-postprandial")
    expect(page.locator("#live-events li[data-kind='mode']")).to_contain_text("postprandial")
    expect(page.locator("#btn-mode-postprandial")).to_have_attribute("aria-pressed", "true")

    # the 3D view is the viser page from /api/status, and it changes while the run moves
    viser_url = server.get("/api/status")["viser_url"]
    assert viser_url and viser_url.endswith(f":{server.viser_port}")
    frame = page.locator("#view3d")
    expect(frame).to_be_hidden()
    page.check("#view3d-toggle")
    expect(frame).to_be_visible()
    # the view from the other loopback name (another site: its own renderer process), and in
    # software rendering at three quarters of the resolution
    src = urlsplit(frame.get_attribute("src") or "")
    assert src.hostname == "localhost" and src.port == server.viser_port, src
    assert "fixedDpr=0.75" in src.query, src
    expect(page.frame_locator("#view3d").locator("canvas").first).to_be_visible(
        timeout=LIVE_TIMEOUT_MS
    )
    # in sight (below the plots at 1440 px), and uncovered once its client has started
    frame.scroll_into_view_if_needed()
    expect(frame).to_have_attribute("data-state", "shown", timeout=LIVE_TIMEOUT_MS)
    before = frame.screenshot()
    wait_points_above(page, plotted_points(page) + 20)
    assert frame.screenshot() != before, "the 3D view did not change during the run"

    if os.environ.get("ANTRUM_DOCS_SCREENSHOT"):
        save_docs_screenshot(page)
    page.uncheck("#view3d-toggle")
    expect(frame).to_be_hidden()
    assert frame.get_attribute("src") is None

    page.click("#btn-stop")
    expect(page.locator("#run-message")).to_contain_text(f"Run #{run_id} stopped")
    assert server.wait_run(run_id)["status"] == "stopped"
    # the operator's Stop is an event like the others: who, at which run time
    stop_event = page.locator("#live-events li[data-kind='stop']")
    expect(stop_event).to_contain_text("stopped by playwright")
    expect(stop_event.locator(".when")).to_have_text(re.compile(rf"^#{run_id} · \d+\.\d\d s$"))
    expect(page.locator("#st-run")).to_have_text("none", timeout=LIVE_TIMEOUT_MS)


#: Where the page shows a refused value, for each field of a request.
FIELD_INPUT = {
    "mass_kg": "#tune-mass-num",
    "damping_n_s_per_m": "#tune-damping-num",
    "stiffness_n_per_m": "#tune-stiffness-num",
}


def test_identify_mode_empties_the_lumen_and_a_rate_that_is_no_number_is_refused(
    page: Any, server: Service
) -> None:
    page.select_option("#run-object", "gelatin-round")
    page.select_option("#run-mode", "identify")
    expect(page.locator("#run-object")).to_have_value("none")
    expect(page.locator("#run-message")).to_contain_text("Object set to none (was gelatin-round)")
    page.select_option("#run-mode", "custom")
    page.select_option("#run-object", "gelatin-round")
    page.locator("#run-rate").press_sequentially("1e")  # the browser's bad input: value ""
    page.click("#btn-start")
    expect(page.locator("#run-message")).to_have_text("Control rate (Hz): expected a number")
    assert server.idle()
    page.fill("#run-rate", "")


def test_invalid_values_show_the_servers_message(
    page: Any, server: Service, page_errors: PageErrors
) -> None:
    page_errors.expect_http(422, r"/api/runs$")
    page_errors.expect_http(422, r"/api/runs/\d+/admittance$")
    # a run refused at start: duration 0, shown next to its field in plain words and units
    page.fill("#run-duration", "0")
    page.click("#btn-start")
    body = {"object": "gelatin-round", "mode": "custom", "duration_s": 0}
    expected = server_message(server, "POST", "/api/runs", body)
    assert expected == "Input should be greater than 0"
    expect(page.locator("#run-duration-error")).to_have_text("must be greater than 0 s")
    expect(page.locator("#run-duration")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#run-message")).to_have_text(
        "Not started: Duration (s): must be greater than 0 s"
    )
    assert server.idle()
    # the next request clears the mark
    page.fill("#run-duration", "120")
    page.click("#btn-start")
    expect(page.locator("#run-duration-error")).to_have_count(0)
    # the first start of a server (this test alone) runs the first pre-run check: seconds
    expect(page.locator("#run-message")).to_have_text(
        re.compile(r"^Run #\d+ started\.$"), timeout=LIVE_TIMEOUT_MS
    )
    run_id = int(page.locator("#run-message").get_attribute("data-run") or 0)
    live_run_in_page(page, run_id)
    # The run is live from its start request (pending) and running once the worker says so;
    # on a cold server (this test alone) that comes seconds later: wait for it, so the check
    # below that no refused value ended the run compares like with like.
    wait_running(server, run_id)
    path = f"/api/runs/{run_id}/admittance"
    good = {"mass_kg": 10, "damping_n_s_per_m": 140, "stiffness_n_per_m": 1000}
    # field limits (pydantic's list of errors) and a domain check (ω_a above the Nyquist rate)
    for field, value in (("mass_kg", 0), ("damping_n_s_per_m", -5), ("stiffness_n_per_m", 1e5)):
        values = {**good, field: value}
        page.fill("#tune-mass-num", str(values["mass_kg"]))
        page.fill("#tune-damping-num", str(values["damping_n_s_per_m"]))
        page.fill("#tune-stiffness-num", str(values["stiffness_n_per_m"]))
        page.click("#btn-apply")
        expected = server_message(server, "PUT", path, {**values, "force_setpoint_n": 0})
        note = page.locator(f"{FIELD_INPUT[field]}-error")
        expect(note).to_be_visible()
        # plain words, not pydantic's ("Input should be ...") nor a bare field path
        assert "Input should" not in note.inner_text() and field not in note.inner_text()
        expect(page.locator(FIELD_INPUT[field])).to_have_attribute("aria-invalid", "true")
        message = page.locator("#tune-message")
        expect(message).to_contain_text("Not applied: ")
        expect(message).to_have_class(re.compile("error"))
        assert expected in (message.get_attribute("title") or "")  # the server's own words
        expect(page.locator("#btn-apply")).to_be_enabled()
        expect(page.locator(".field-error")).to_have_count(1)
    expect(page.locator("#tune-zeta")).to_have_text(re.compile(r"^\d"))
    page.fill("#tune-mass-num", "0")
    expect(page.locator("#tune-omega")).to_have_text("needs M > 0")
    expect(page.locator("#tune-zeta")).to_have_text("needs M > 0")
    page.fill("#tune-stiffness-num", "0")
    expect(page.locator("#tune-omega")).to_have_text("needs M > 0 and K > 0")
    page.fill("#tune-mass-num", "10")
    expect(page.locator("#tune-zeta")).to_have_text("needs K > 0")
    # nothing refused reached the run
    events = server.get(f"/api/runs/{run_id}/events")
    assert [e for e in events if e["kind"] == "gains"] == []
    assert server.get(f"/api/runs/{run_id}")["status"] == "running"
    # the run ends: "Not applied: ..." and the marks were about it, so they go
    page.fill("#tune-mass-num", "10")
    page.fill("#tune-stiffness-num", "1e5")
    page.click("#btn-apply")
    expect(page.locator("#tune-message")).to_contain_text("Not applied: ")
    expect(page.locator(".field-error")).to_have_count(1)
    server.post(f"/api/runs/{run_id}/stop")
    expect(page.locator("#st-run")).to_have_text("none", timeout=LIVE_TIMEOUT_MS)
    expect(page.locator("#tune-message")).to_have_text("")
    expect(page.locator("#tuning-form .field-error")).to_have_count(0)
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.locator("#tuning-form").screenshot(path=str(SCREENSHOTS / "tuning_after_run_end.png"))
