"""Profiles and the twin in a real browser: identify a rig from a run with its progress, compare
profiles, lay a run's simulation on the profile over its measurement with the paper's four force
curves, and replay a run from its page."""

from __future__ import annotations

import re
from typing import Any

import pytest
from e2e_support import PageErrors
from harness import Service
from playwright.sync_api import expect

# A browser test (make test runs them after the parallel part, two at a time beside each
# other only): the browser renders in software and the waits are bounded in wall time (a
# message within 5 s), which beside the CPU-bound parallel part (-n 3) failed twice on a fresh
# clone; nothing here measures time, so a second browser test beside it is not a fault.
pytestmark = pytest.mark.browser

HIDDEN = {"seed": 21, "options": {"perturbation": 0.3}}


@pytest.fixture(scope="module")
def runs(server: Service) -> dict[str, dict[str, Any]]:
    """An identification run and an admittance off/on pair on the same hidden rig."""
    ident = server.start_run(
        mode="identify",
        object="none",
        rate_hz=100.0,
        duration_s=60.0,
        realtime=False,
        simulation=HIDDEN,
        name="identification",
    )
    ident = server.wait_run(ident["id"], timeout_s=300)
    pair = {}
    for label, enabled in (("off", False), ("on", True)):
        run = server.start_run(
            object="gelatin-round",
            mode="custom",
            duration_s=30.0,
            realtime=False,
            admittance={"enabled": enabled},
            simulation=HIDDEN,
            name=f"round gel, admittance {label}",
        )
        pair[label] = server.wait_run(run["id"], timeout_s=300)
    return {"identify": ident, **pair}


def test_identify_a_profile_from_the_page(
    page: Any, server: Service, runs: dict, page_errors: PageErrors
) -> None:
    page_errors.expect_http(422, r"/api/profiles$")
    page.click("nav a[data-view='profiles']")
    # a run too short to identify: the refusal beside the Run select, no job started
    page.select_option("#identify-run", str(runs["off"]["id"]))
    page.click("#btn-identify")
    expect(page.locator("#identify-run-error")).to_contain_text("stored steps")
    expect(page.locator("#identify-message")).to_contain_text("Not identified: Run: ")
    page.select_option("#identify-run", str(runs["identify"]["id"]))
    page.fill("#identify-name", "hidden rig")
    page.click("#btn-identify")
    message = page.locator("#identify-message")
    expect(message).to_contain_text("identified from run", timeout=60_000)
    profile_id = int(re.search(r"Profile #(\d+)", message.inner_text()).group(1))
    row = page.locator(f"#profiles-table tr[data-profile='{profile_id}']")
    expect(row).to_contain_text("hidden rig")
    # its parameters: 8 per bellow, stiffness from the data with its interval
    expect(page.locator("#profiles-compare tbody tr")).to_have_count(5 * 8)
    stiffness = page.locator("#profiles-compare tr[data-row='0-stiffness_n_per_m'] td.num").first
    expect(stiffness).to_contain_text("±")
    area = page.locator("#profiles-compare tr[data-row='0-area_m2'] td.num").first
    expect(area).to_contain_text("geometry")
    # the run form offers it as the controller's model and the simulated rig
    page.click("nav a[data-view='dashboard']")
    options = page.locator("#run-controller-profile option")
    expect(options).to_have_count(2)
    assert "hidden rig" in (options.nth(1).text_content() or "")


def test_the_twin_overlay_with_the_four_force_curves(
    page: Any, server: Service, runs: dict
) -> None:
    profiles = server.get("/api/profiles")
    assert profiles, "the previous test identifies a profile"
    profile = profiles[-1]
    off, on = runs["off"], runs["on"]
    page.goto(f"{server.url}/#/runs/{off['id']}")
    expect(page.locator("#twin-profile option")).to_have_count(1 + len(profiles))
    page.select_option("#twin-profile", str(profile["id"]))
    page.select_option("#twin-partner", str(on["id"]))
    page.click("#btn-twin")
    summary = page.locator("#twin-summary")
    expect(summary).to_contain_text(f"rig profile {profile['id']}", timeout=60_000)
    # the NRMSE the page shows is the API's, per signal
    twin = server.get(f"/api/runs/{off['id']}/twin", profile=profile["id"])
    worst = page.locator("#twin-nrmse tr[data-signal='disp_m'] td[data-worst]")
    assert float(worst.get_attribute("data-worst")) == twin["signals"]["disp_m"]["worst"]
    assert twin["signals"]["disp_m"]["worst"] < 0.05
    charts = page.locator("#twin-plots figure")
    expect(charts).to_have_count(4)
    fig5c = page.locator("#twin-plots figure[data-signal='fig5c']")
    expect(fig5c).to_contain_text("admittance off")
    assert int(fig5c.get_attribute("data-points")) >= len(twin["t_s"])


def test_replay_from_the_run_page(page: Any, server: Service, runs: dict) -> None:
    source = runs["on"]
    page.goto(f"{server.url}/#/runs/{source['id']}")
    page.click("#btn-replay")
    link = page.locator("#replay-message a")
    expect(link).to_contain_text("run #")
    replay_id = int(link.inner_text().split("#")[1])
    server.wait_run(replay_id, timeout_s=120)
    link.click()
    expect(page.locator("#replay-source")).to_contain_text("identical", timeout=20_000)
    expect(page.locator("#replay-source")).to_contain_text(f"#{source['id']}")
