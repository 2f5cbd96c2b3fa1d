"""The README's walk-through, clicked as written (the runs simulated as fast as possible, the one
liberty taken): it ends in a clean comparison, no warning, the paper's Table 3/4 for two runs."""

from __future__ import annotations

import re
from typing import Any

import pytest
from e2e_support import SCREENSHOTS
from harness import Service
from playwright.sync_api import expect

# A browser test (make test runs them after the parallel part, two at a time beside each
# other only): the browser renders in software and the waits are bounded in wall time (a
# message within 5 s), which beside the CPU-bound parallel part (-n 3) failed twice on a fresh
# clone; nothing here measures time, so a second browser test beside it is not a fault.
pytestmark = pytest.mark.browser

#: The first start of a server runs its first pre-run check; a 60 s run then simulates in seconds.
RUN_TIMEOUT_MS = 90_000


def _start_and_finish(page: Any) -> int:
    page.click("#btn-start")
    message = page.locator("#run-message")
    expect(message).to_contain_text("started", timeout=RUN_TIMEOUT_MS)
    run_id = int(re.search(r"#(\d+)", message.inner_text()).group(1))
    expect(message).to_contain_text(f"Run #{run_id} completed", timeout=RUN_TIMEOUT_MS)
    return run_id


def test_the_readme_walk_through_ends_in_a_clean_comparison(page: Any, server: Service) -> None:
    # "keep the defaults (round gelatin, custom mode, 60 s) and press Start run"
    expect(page.locator("#run-object")).to_have_value("gelatin-round")
    expect(page.locator("#run-mode")).to_have_value("custom")
    expect(page.locator("#run-duration")).to_have_value("60")
    page.uncheck("#run-realtime")
    on = _start_and_finish(page)
    # "set Admittance to off and press Start run again"
    page.select_option("#run-admittance", "off")
    off = _start_and_finish(page)
    # "under Runs, tick both and press Compare selected"
    page.click("nav a[data-view='runs']")
    for run_id in (on, off):
        page.locator(f"#runs-table tr[data-run='{run_id}'] input[type='checkbox']").check()
    page.click("#runs-compare")
    expect(page).to_have_url(re.compile(rf"#/compare\?a={on}&b={off}$"))
    expect(page.locator("#compare-col-base")).to_contain_text("admittance off")
    expect(page.locator("#compare-col-other")).to_contain_text("admittance on")
    expect(page.locator("#compare-table tbody tr").first).to_be_visible()
    expect(page.locator("#compare-warnings li")).to_have_count(0)
    compared = server.get("/api/compare", a=on, b=off)
    assert compared["baseline"] == off and not compared["warnings"], compared["warnings"]
    mean_force = compared["metrics"]["mean_force_n"]
    assert mean_force["change_pct"] < 0, mean_force  # the admittance yields to the gel
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SCREENSHOTS / "walk_through_compare.png"), full_page=True)
