"""The run queue in a real browser against the real service: runs added from the run form
(Add to queue), a refused one marked on its field and not queued, the Queue view listing them in
order, one moved up and one removed, the queue started and its runs played one after the other
(each ended item in the history with its run), one queued again from the history, the queue
cleared. Screenshots at 1440 and 1024 px go to test-output/screenshots/queue_*.png."""

from __future__ import annotations

import re
from typing import Any

import pytest
from e2e_support import shoot
from harness import Service
from playwright.sync_api import expect

# A browser test (make test runs them after the parallel part, two at a time beside each
# other only): the browser renders in software and the waits are bounded in wall time (a
# message within 5 s), which beside the CPU-bound parallel part (-n 3) failed twice on a fresh
# clone; nothing here measures time, so a second browser test beside it is not a fault.
pytestmark = pytest.mark.browser

#: The queued runs play as fast as the rig simulates (real time off): seconds each.
RUN_S = "2"


def queue_run(page: Any, name: str, duration: str = RUN_S) -> None:
    page.click("nav a[data-view='dashboard']")
    page.fill("#run-name", name)
    page.select_option("#run-object", "none")
    page.select_option("#run-mode", "fasting")
    page.fill("#run-duration", duration)
    page.uncheck("#run-realtime")
    page.click("#btn-queue-add")


def queued_names(server: Service) -> list[str]:
    return [item["name"] for item in server.get("/api/queue")["items"]]


def shoot_both(page: Any, name: str) -> None:
    for width in (1440, 1024):
        shoot(page, f"queue_{name}", width)


def test_runs_queued_from_the_form_are_ordered_played_and_queued_again(
    page: Any, server: Service, page_errors: Any
) -> None:
    page_errors.expect_http(422, r"/api/queue/items$")
    message = page.locator("#run-message")
    queue_run(page, "q first")
    expect(message).to_have_text(
        "Queued at position 1 of 1; the queue is stopped: start it in the Queue view."
    )
    expect(message.locator("a[href='#/queue']")).to_have_text("Queue")
    queue_run(page, "q second")
    expect(message).to_contain_text("Queued at position 2 of 2")
    queue_run(page, "q third")
    expect(message).to_contain_text("Queued at position 3 of 3")
    # a refused request is marked on its field and not queued
    queue_run(page, "q refused", duration="-1")
    expect(message).to_contain_text("Not queued: Duration (s):")
    expect(page.locator("#run-duration")).to_have_attribute("aria-invalid", "true")
    assert queued_names(server) == ["q first", "q second", "q third"]

    page.click("nav a[data-view='queue']")
    expect(page).to_have_url(re.compile(r"#/queue$"))
    state = page.locator("#queue-state")
    expect(state).to_have_text(re.compile(r"^Stopped.* 3 queued\.$"))
    rows = page.locator("#queue-table tbody tr")
    expect(rows.locator("td:nth-child(2)")).to_have_text(["q first", "q second", "q third"])
    expect(rows.nth(0).locator("td").nth(2)).to_have_text(
        "none · fasting · 2 s, as fast as possible"
    )
    expect(page.locator("button[aria-label='move q first up']")).to_be_disabled()
    expect(page.locator("button[aria-label='move q third down']")).to_be_disabled()
    page.click("button[aria-label='move q second up']")
    expect(rows.locator("td:nth-child(2)")).to_have_text(["q second", "q first", "q third"])
    page.click("button[aria-label='remove q third']")
    expect(rows.locator("td:nth-child(2)")).to_have_text(["q second", "q first"])
    assert queued_names(server) == ["q second", "q first"]  # the server's order, not the page's
    shoot_both(page, "queued")

    page.click("#btn-queue-start")
    # both play, one after the other, and the queue stops when it runs out
    ran_out = re.compile(r"^Stopped \(the queue ran out\)\. 0 queued\.$")
    expect(state).to_have_text(ran_out, timeout=60_000)
    expect(page.locator("#queue-empty")).to_be_visible()
    history = page.locator("#queue-history tbody tr")
    expect(history.locator("td:nth-child(1)")).to_have_text(["q first", "q second"])  # last first
    expect(history.locator("td:nth-child(3)")).to_have_text(["completed", "completed"])
    ended = server.get("/api/queue/history")["items"]
    run_ids = [item["run_id"] for item in ended]
    assert run_ids[0] > run_ids[1]  # q second ran first
    for item in ended:
        run = server.get(f"/api/runs/{item['run_id']}")
        assert run["status"] == "completed" and run["name"] == item["name"]
    expect(history.nth(0).locator("td").nth(1).locator("a")).to_have_attribute(
        "href", f"#/runs/{run_ids[0]}"
    )
    expect(page.locator("#queue-history-count")).to_have_text("2 ended")
    shoot_both(page, "played")

    # queued again from the history: the same request, at the end, and the queue left stopped
    page.click("button[aria-label='queue q first again']")
    expect(rows.locator("td:nth-child(2)")).to_have_text(["q first"])
    again = server.get("/api/queue")
    assert again["state"] == "idle" and again["items"][0]["request"] == ended[0]["request"]
    page.click("#btn-queue-clear")
    expect(page.locator("#queue-empty")).to_be_visible()
    assert server.get("/api/queue")["items"] == []


def test_a_suspended_run_is_shown_in_the_status_bar_and_paused_and_resumed_from_the_page(
    page: Any, server: Service
) -> None:
    run = server.start_run(
        object="none", mode="custom", duration_s=30.0, rate_hz=25.0, realtime=True,
        simulation={"faults": [{"kind": "link_lost", "at_s": 1.0, "duration_s": 2.0}]},
        suspension={"resume_after_s": 1.0},
    )  # fmt: skip
    row, text = page.locator("#st-hold-item"), page.locator("#st-hold")
    expect(row).to_be_visible(timeout=10_000)
    expect(text).to_contain_text("suspended: the link was lost")
    expect(text).to_contain_text(re.compile(r"held 0:0\d · vented$"))
    expect(page.locator("#st-resume")).to_be_hidden()  # it resumes by itself
    shoot_both(page, "suspended")
    expect(row).to_be_hidden(timeout=10_000)  # clear for resume_after_s: resumed

    page.click("#btn-pause")
    expect(text).to_contain_text("suspended: paused by", timeout=5_000)
    expect(text).to_contain_text("relaxed under control")
    expect(page.locator("#btn-pause")).to_be_disabled()
    page.click("#st-resume")
    expect(row).to_be_hidden(timeout=10_000)
    expect(page.locator("#btn-pause")).to_be_enabled()
    kinds = [e["kind"] for e in server.get(f"/api/runs/{run['id']}/events")]
    assert kinds.count("suspend") == 2 and kinds.count("resume") == 2, kinds
    server.stop_live()
