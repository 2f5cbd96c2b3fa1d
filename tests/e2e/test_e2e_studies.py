"""The Studies tab in a real browser against the real service: start a study from the form,
watch it finish, the front drawn and checked against the API's, hover a candidate for its
gains, click one to open its point's run, and Apply its gains to the next run."""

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


def candidate_pixel(page: Any, candidate: int) -> tuple[float, float]:
    """Where the page draws a candidate (its own uPlot's scales), in viewport coordinates."""
    page.locator("#study-plot figure").scroll_into_view_if_needed()
    return tuple(
        page.evaluate(
            """(candidate) => {
                const root = document.querySelector('#study-plot figure');
                const u = root.uplot;
                const i = JSON.parse(root.dataset.candidates).indexOf(candidate);
                const box = u.over.getBoundingClientRect();
                return [box.left + u.valToPos(u.data[0][i], 'x'),
                        box.top + u.valToPos(u.data[1][i], 'y')];
            }""",
            candidate,
        )
    )


def refused_fields(page: Any, server: Service, page_errors: PageErrors) -> None:
    """Every value the server refuses is shown beside its field in plain words, not only the
    first one under Start study; the next request clears the marks."""
    page_errors.expect_http(422, r"/api/studies$")
    defaults = server.get("/api/config/defaults")["study_base"]
    for name, field in (("duration", "duration_s"), ("rate", "rate_hz")):  # greyed: the server's
        expect(page.locator(f"#study-{name}")).not_to_have_attribute("placeholder", "")
        shown = page.locator(f"#study-{name}").get_attribute("placeholder")
        assert float(shown) == defaults[field]["default"], name
    page.fill("#study-duration", "0")
    page.fill("#study-rate", "0")
    page.fill("#study-seeds", "-1")
    page.fill("#study-stiffness_n_per_m-steps", "0")
    page.click("#btn-study-start")
    expect(page.locator("#study-duration-error")).to_have_text("must be greater than 0 s")
    expect(page.locator("#study-seeds-error")).to_have_text("must be at least 0")
    expect(page.locator("#study-stiffness_n_per_m-steps-error")).to_have_text("must be at least 1")
    # the slowest rate the service takes (MIN_RATE_HZ), not only a positive one
    expect(page.locator("#study-rate-error")).to_have_text("must be at least 1 Hz")
    expect(page.locator("#study-form .field-error")).to_have_count(4)
    message = page.locator("#study-message")
    expect(message).to_contain_text("Not started: ")
    expect(message).to_contain_text("K steps: must be at least 1")
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.locator("#study-form").screenshot(path=str(SCREENSHOTS / "studies_refused_fields.png"))
    page.fill("#study-seeds", "1")  # a field changed: its note no longer describes it
    page.fill("#study-rate", "20")
    expect(page.locator("#study-seeds-error")).to_have_count(0)
    expect(page.locator("#study-seeds")).not_to_have_attribute("aria-invalid", "true")
    expect(page.locator("#study-duration-error")).to_be_visible()
    page.fill("#study-duration", "5")  # refused by the plan (one cycle is 20 s), not a limit
    page.fill("#study-stiffness_n_per_m-steps", "4")
    page.click("#btn-study-start")
    expect(page.locator("#study-duration-error")).to_contain_text("less than one full cycle")
    expect(page.locator("#study-form .field-error")).to_have_count(1)


def test_a_study_from_the_page_to_a_run_and_applied_gains(
    page: Any, server: Service, page_errors: PageErrors
) -> None:
    page.click("nav a[data-view='studies']")
    page.fill("#study-name", "e2e study")
    page.uncheck("tr[data-param='damping_n_s_per_m'] input[name='vary']")
    refused_fields(page, server, page_errors)
    page.fill("tr[data-param='stiffness_n_per_m'] input[name='steps']", "4")
    page.fill("#study-duration", "20")
    page.click("#btn-study-start")
    expect(page.locator("#study-form .field-error")).to_have_count(0)
    expect(page.locator("#study-message")).to_contain_text("started: 10 points")
    study_id = int(re.search(r"#(\d+)", page.locator("#study-message").inner_text()).group(1))
    expect(page).to_have_url(re.compile(rf"#/studies/{study_id}$"))
    study = server.wait_study(study_id)
    assert study["status"] == "completed", study["reason"]
    assert study["spec"]["base"]["rate_hz"] == 20.0  # the form's rate, every point at it
    expect(page.locator("#study-setup")).to_have_text("Each point: 20 s at 20 Hz, simulated")
    expect(page.locator("#study-progress-text")).to_contain_text("completed: 10/10 points")
    # the start message follows the study to its end rather than stay "started"
    expect(page.locator("#study-message")).to_have_text(
        f"Study #{study_id} completed: 10/10 points."
    )

    # the front the page draws is the API's
    across = study["summary"]["groups"]["all objects"]
    plot = page.locator("#study-plot figure")
    expect(plot).to_have_attribute("data-points", "4")
    expect(plot).to_have_attribute("data-front", str(len(across["front"])))
    recommended = study["summary"]["recommended"]
    expect(page.locator("#study-recommended")).to_contain_text(
        f"candidate {recommended['candidate']}"
    )
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SCREENSHOTS / "studies_front.png"), full_page=True)

    # hover: the candidate's gains and figures
    x, y = candidate_pixel(page, recommended["candidate"])
    page.mouse.move(x, y)
    tip = page.locator("#study-tooltip")
    expect(tip).to_be_visible()
    expect(tip).to_have_attribute("data-candidate", str(recommended["candidate"]))
    expect(tip).to_contain_text("K (N/m)")

    # click on one object's front: its point opens as a run
    page.select_option("#study-group", "gelatin-round")
    expect(plot).to_have_attribute("data-group", "gelatin-round")
    round_front = study["summary"]["groups"]["gelatin-round"]["front"]
    x, y = candidate_pixel(page, round_front[0])
    page.mouse.click(x, y)
    expect(page).to_have_url(re.compile(r"#/runs/\d+$"), timeout=60_000)
    run_id = int(page.url.rsplit("/", 1)[1])
    run = server.get(f"/api/runs/{run_id}")
    # one numbering: the run is named by the candidate the plot showed, and where it ran
    name = f"study {study_id} candidate {round_front[0]} · gelatin-round, custom, base, seed 1"
    assert run["name"] == name
    expect(page.locator("#run-title")).to_have_text(f"Run #{run_id}: {name}")

    # Apply the clicked candidate with no run live: the next run from the dashboard uses it
    page.go_back()
    expect(page.locator("#study-candidate")).to_have_attribute(
        "data-candidate", str(round_front[0])
    )
    expect(page.locator("#study-apply-message")).to_have_text("")  # not "Simulating ..."
    # across objects a candidate has two points: a click selects it (a K inside the log grid,
    # 493.2424... or 1216.6..., not an end)
    page.select_option("#study-group", "all objects")
    inside = [c for c in across["candidates"] if 201 < c["params"]["stiffness_n_per_m"] < 2999]
    chosen = inside[0]
    x, y = candidate_pixel(page, chosen["candidate"])
    page.mouse.click(x, y)
    expect(page.locator("#study-candidate")).to_have_attribute(
        "data-candidate", str(chosen["candidate"])
    )
    page.click("#btn-study-apply")
    message = page.locator("#study-apply-message")
    expect(message).to_contain_text("No run is live: the next run started from the Dashboard")
    expect(message).to_contain_text(f"uses the gains of candidate {chosen['candidate']}")
    page.click("nav a[data-view='dashboard']")
    expect(page.locator("#run-study-gains")).to_contain_text(f"study #{study_id}")
    stiffness = chosen["gains"]["stiffness_n_per_m"]
    # shown rounded like the other fields (a log grid's K is 493.2424...), sent exact
    shown = page.locator("#tune-stiffness-num").input_value()
    assert float(shown) == float(f"{stiffness:.4g}") and len(shown.replace(".", "")) <= 4, shown
    page.fill("#run-duration", "5")
    page.uncheck("#run-realtime")
    page.click("#btn-start")
    # the message follows the run: started, then (a fast 5 s run) how it ended
    expect(page.locator("#run-message")).to_have_text(
        re.compile(r"^Run #\d+ (started|completed)"), timeout=20_000
    )  # the start's pre-run check, on a loaded machine
    started = int(page.locator("#run-message").get_attribute("data-run") or 0)
    config = server.wait_run(started)["config"]
    assert config["admittance"]["gains"]["stiffness_n_per_m"] == stiffness
    expect(page.locator("#run-study-gains")).to_be_hidden()
    # the next run has the gains: "the next run ... uses the gains of ..." is past
    expect(page.locator("#study-apply-message")).to_have_text("")
