"""State from the server, in a real browser against the real service: the tuning and mode
controls follow the live run's events (a change from a script included), the run message follows
the run to its end, one e-stop is one alarm, acknowledged once for every browser (stored with who
and when), the status bar's rig and speed say what they are."""

from __future__ import annotations

import re
from typing import Any

import pytest
from e2e_support import SCREENSHOTS, PageErrors
from harness import Service
from playwright.sync_api import expect

# A browser test (make test runs them after the parallel part, two at a time beside each
# other only): the browser renders in software and the waits are bounded in wall time (a
# message within 5 s), which beside the CPU-bound parallel part (-n 3) failed twice on a fresh
# clone; nothing here measures time, so a second browser test beside it is not a fault.
pytestmark = pytest.mark.browser

LIVE_TIMEOUT_MS = 30_000


def live_in_page(page: Any, run_id: int) -> None:
    expect(page.locator("#st-run")).to_contain_text(f"#{run_id}", timeout=LIVE_TIMEOUT_MS)


def test_tuning_shows_the_runs_real_state_after_every_change(page: Any, server: Service) -> None:
    run = server.start_run(
        name="e2e state", object="gelatin-round", mode="postprandial", duration_s=120, realtime=True
    )
    live_in_page(page, run["id"])
    live = page.locator("#tune-live")
    expect(live).to_contain_text(f"Run #{run['id']} now: admittance on · postprandial mode")
    expect(page.locator("#tune-enabled")).to_be_checked()
    expect(page.locator("#btn-mode-postprandial")).to_have_attribute("aria-pressed", "true")

    # fasting from a script, not from this page: the run turns admittance off and the page says so
    response = server.client.put(f"/api/runs/{run['id']}/mode", json={"mode": "fasting"})
    assert response.status_code == 200, response.text
    expect(live).to_contain_text("admittance off · fasting mode", timeout=LIVE_TIMEOUT_MS)
    expect(page.locator("#tune-enabled")).not_to_be_checked()
    expect(page.locator("#btn-mode-fasting")).to_have_attribute("aria-pressed", "true")
    expect(page.locator("#btn-mode-postprandial")).to_have_attribute("aria-pressed", "false")

    # Apply from the page with the form as shown keeps admittance off (it used to turn it on)
    page.fill("#tune-stiffness-num", "700")
    page.click("#btn-apply")
    expect(live).to_contain_text("K 700 N/m", timeout=LIVE_TIMEOUT_MS)
    expect(live).to_contain_text("admittance off")
    gains = [e for e in server.get(f"/api/runs/{run['id']}/events") if e["kind"] == "gains"]
    assert gains and gains[-1]["data"]["enabled"] is False, gains

    # another client changes the gains: the sliders and fields show the run's new values
    body = {"mass_kg": 12, "damping_n_s_per_m": 150, "stiffness_n_per_m": 800, "enabled": True}
    response = server.client.put(f"/api/runs/{run['id']}/admittance", json=body)
    assert response.status_code == 200, response.text
    expect(live).to_contain_text("admittance on · fasting mode", timeout=LIVE_TIMEOUT_MS)
    expect(page.locator("#tune-stiffness-num")).to_have_value("800")
    expect(page.locator("#tune-mass-num")).to_have_value("12")
    expect(page.locator("#tune-enabled")).to_be_checked()

    # a page opened now reads the same state from the run's stored events
    page.reload()
    live_in_page(page, run["id"])
    expect(live).to_contain_text("admittance on · fasting mode", timeout=LIVE_TIMEOUT_MS)
    expect(page.locator("#tune-stiffness-num")).to_have_value("800")
    # the plots mark the three changes (mode, gains, gains)
    force = page.locator("#live-plots figure[data-chart='force_n']")
    expect(force).to_have_attribute("data-marks", "3", timeout=LIVE_TIMEOUT_MS)
    # the Runs table shows how admittance went: on at the start, off with fasting, on again
    page.click("nav a[data-view='runs']")
    cell = page.locator(f"#runs-table tr[data-run='{run['id']}'] td[data-admittance]")
    expect(cell).to_have_text("on → off → on")


def test_run_message_follows_the_run_to_its_end(page: Any, server: Service) -> None:
    page.fill("#run-name", "e2e message")
    page.select_option("#run-object", "gelatin-round")
    page.fill("#run-duration", "5")
    page.check("#run-realtime")
    page.click("#btn-start")
    message = page.locator("#run-message")
    expect(message).to_have_text(re.compile(r"^Run #\d+ started\.$"))
    run_id = int(message.get_attribute("data-run") or 0)
    expect(message).to_have_text(f"Run #{run_id} completed.", timeout=LIVE_TIMEOUT_MS)
    expect(message).to_have_attribute("data-status", "completed")

    # a run this page found live and that an e-stop from elsewhere aborts: the message says so
    run = server.start_run(name="e2e aborted", object="gelatin-round", duration_s=120)
    live_in_page(page, run["id"])
    expect(message).to_contain_text(f"Run #{run['id']} is running (e2e aborted).")
    assert server.post("/api/estop").status_code == 200
    expect(message).to_contain_text(f"Run #{run['id']} aborted", timeout=LIVE_TIMEOUT_MS)
    expect(message).to_have_class(re.compile("error"))


def test_one_estop_is_one_alarm_acknowledged_for_every_browser(
    page: Any, other_browser: Any, server: Service, page_errors: PageErrors
) -> None:
    # earlier tests' alarms acknowledged first: this test counts its own
    active = [a["key"] for a in server.get("/api/alarms")["data"] if a["acked_at"] is None]
    if active:
        server.post("/api/alarms/ack", {"keys": active, "operator": "e2e setup"})
    expect(page.locator("#alarms")).to_be_hidden(timeout=LIVE_TIMEOUT_MS)
    run = server.start_run(name="e2e estop", object="gelatin-round", duration_s=120, realtime=True)
    live_in_page(page, run["id"])
    page.click("#estop")
    expect(page.locator("#estop-message")).to_contain_text("rig vented")
    assert server.wait_run(run["id"])["status"] == "aborted"
    alarms = page.locator("#alarm-list li")
    expect(alarms).to_have_count(1, timeout=LIVE_TIMEOUT_MS)
    page.wait_for_timeout(2500)  # several status polls and the run's end later: still one
    expect(alarms).to_have_count(1)
    text = alarms.first.locator("span").inner_text()
    assert re.search(rf"estop: run #{run['id']} at \d+\.\d s: emergency stop", text), text
    # the other browser shows the same alarm, at the same (server's) time; a reload too
    other = other_browser.locator("#alarm-list li")
    expect(other).to_have_count(1, timeout=LIVE_TIMEOUT_MS)
    expect(other.first.locator("span")).to_have_text(text)
    page.reload()
    expect(alarms).to_have_count(1, timeout=LIVE_TIMEOUT_MS)
    expect(alarms.first.locator("span")).to_have_text(text)

    # acknowledging needs a name: refused next to the field in plain words
    page_errors.expect_http(422, r"/api/alarms/ack$")
    page.fill("#alarms-operator", "")
    alarms.first.get_by_role("button", name="Acknowledge").click()
    expect(page.locator("#alarms-operator-error")).to_be_visible()
    expect(alarms).to_have_count(1)
    page.fill("#alarms-operator", "Dr Playwright")
    alarms.first.get_by_role("button", name="Acknowledge").click()
    expect(page.locator("#alarms")).to_be_hidden()
    expect(page.locator("#alarms-operator-error")).to_have_count(0)
    stored = [a for a in server.get("/api/alarms")["data"] if a["run_id"] == run["id"]]
    assert len(stored) == 1 and stored[0]["acked_by"] == "Dr Playwright", stored
    # gone in the other browser without a reload, and listed there with who acknowledged it
    expect(other_browser.locator("#alarms")).to_be_hidden(timeout=LIVE_TIMEOUT_MS)
    other_browser.click("nav a[data-view='runs']")
    other_browser.locator("#alarms-acked summary").click()
    acked = other_browser.locator(f"#alarms-acked-list li[data-alarm='{stored[0]['key']}']")
    expect(acked).to_contain_text("acknowledged by Dr Playwright")
    other_browser.reload()
    other_browser.wait_for_selector("body[data-ready='true']")
    other_browser.wait_for_timeout(1500)
    expect(other_browser.locator("#alarms")).to_be_hidden()

    # an e-stop with no run: nothing vented, no run time, and the page says so in words
    page.click("#estop")
    expect(page.locator("#estop-message")).to_contain_text("no rig was open, nothing to vent")
    expect(page.locator("#estop-message")).to_contain_text("no run was live")
    expect(alarms).to_have_count(1, timeout=LIVE_TIMEOUT_MS)
    expect(alarms.first.locator("span")).to_contain_text("estop: no run live: emergency stop")
    expect(page.locator("#live-events li[data-kind='estop']").first).to_contain_text("no run")
    page.locator("#alarms").screenshot(path=str(SCREENSHOTS / "estop_no_run_alarm.png"))
    alarms.first.get_by_role("button", name="Acknowledge").click()
    expect(page.locator("#alarms")).to_be_hidden()


def acknowledge_all_alarms(server: Service) -> None:
    """Earlier tests' alarms acknowledged, so a test counts and clears its own."""
    active = [a["key"] for a in server.get("/api/alarms")["data"] if a["acked_at"] is None]
    if active:
        server.post("/api/alarms/ack", {"keys": active, "operator": "e2e setup"})


def test_the_estop_banner_stays_until_its_alarm_is_acknowledged_in_any_browser(
    page: Any, other_browser: Any, server: Service
) -> None:
    acknowledge_all_alarms(server)
    expect(page.locator("#alarms")).to_be_hidden(timeout=LIVE_TIMEOUT_MS)
    banner = page.locator("#estop-message")
    # an idle e-stop: its banner outlasts the old 8 s timer while its alarm waits
    page.click("#estop")
    expect(banner).to_contain_text("no run was live")
    expect(banner).to_contain_text("Acknowledge its alarm below to clear this.")
    expect(page.locator("#alarm-list li[data-kind='estop']")).to_have_count(
        1, timeout=LIVE_TIMEOUT_MS
    )
    page.wait_for_timeout(9000)
    expect(banner).to_be_visible()
    page.screenshot(path=str(SCREENSHOTS / "estop_banner_waiting_for_its_alarm.png"))
    # acknowledged in this browser: the banner goes with the alarm
    page.fill("#alarms-operator", "Dr Playwright")
    page.click("#alarms-ack-all")
    expect(page.locator("#alarms")).to_be_hidden()
    expect(banner).to_be_hidden()

    # a run's e-stop, acknowledged in another browser: gone here too, without a reload
    run = server.start_run(name="e2e banner", object="gelatin-round", duration_s=120)
    live_in_page(page, run["id"])
    page.click("#estop")
    expect(banner).to_contain_text(f"run #{run['id']} aborted")
    other = other_browser.locator("#alarm-list li[data-kind='estop']")
    expect(other).to_have_count(1, timeout=LIVE_TIMEOUT_MS)
    other_browser.fill("#alarms-operator", "Dr Elsewhere")
    other.first.get_by_role("button", name="Acknowledge").click()
    expect(other_browser.locator("#alarms")).to_be_hidden()
    # well before the old timer's 8 s: the acknowledgement, not a timer, clears it
    expect(banner).to_be_hidden(timeout=4000)
    expect(page.locator("#alarms")).to_be_hidden()
    page.screenshot(path=str(SCREENSHOTS / "estop_banner_cleared_by_another_browser.png"))


def test_status_bar_shows_rig_port_firmware_and_speed(page: Any, server: Service) -> None:
    # as fast as the worker can go: the speed is a multiple of real time, not two rates
    run = server.start_run(name="e2e fast", object="gelatin-round", duration_s=600, realtime=False)
    live_in_page(page, run["id"])
    rate = page.locator("#st-rate")
    expect(rate).to_contain_text("× real time", timeout=LIVE_TIMEOUT_MS)
    shown = float(rate.inner_text().split("×")[0])
    assert shown > 1.0, rate.inner_text()
    # rig, port and firmware only: a simulated rig has no port (its RigInfo names the object)
    rig = page.locator("#st-rig").inner_text()
    info = server.get("/api/status")["rig"]
    assert rig.startswith("simulated"), rig
    assert "gelatin-round" not in rig, rig
    if info and info.get("firmware_version"):
        assert rig.endswith(f"fw {info['firmware_version']}"), (rig, info)
    server.stop_live()
    realtime = server.start_run(name="e2e rt", object="gelatin-round", duration_s=120)
    live_in_page(page, realtime["id"])
    expect(rate).to_contain_text(" Hz", timeout=LIVE_TIMEOUT_MS)
    expect(rate).not_to_contain_text("real time")
