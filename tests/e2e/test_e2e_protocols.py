"""Digestion protocols in a real browser against the real service: the Protocols view lists the
presets, previews one (the reference of every bellow over its whole length, its steps marked and
named), marks a refused stroke on its own cell and saves a protocol as version 1 then 2; a run
started from the run form with a short saved protocol shows its step in the status bar, offers
Continue only while a hold waits for the operator, continues, and its page marks the steps on
its plots and lists a row of metrics per step. Screenshots at 1440 and 1024 px wide go to
test-output/screenshots/protocols_*.png."""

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

PRESETS = ("mmc", "mmc-demo", "fed", "fasting-to-fed", "fasting", "postprandial", "custom")
#: A protocol of seconds: two waves of 7 s at 0.5 Hz (two full cycles kept after the first, so
#: each has metrics of its own) around a hold that waits for the operator to load the meal.
MEAL_STEPS: list[dict[str, Any]] = [
    {
        "kind": "wave",
        "name": "warm-up",
        "duration_s": 7.0,
        "amplitude_m": 0.01,
        "frequency_hz": 0.5,
        "admittance": True,
    },
    {
        "kind": "hold",
        "name": "load the meal",
        "until_continue": True,
        "timeout_s": 60.0,
        "expected_s": 5.0,
        "note": "load the meal, then continue",
    },
    {
        "kind": "wave",
        "name": "after meal",
        "duration_s": 7.0,
        "amplitude_m": 0.01,
        "frequency_hz": 0.5,
        "admittance": False,
    },
]
#: What the page's preview chart draws and marks (its uPlot and marks, for the tests).
PREVIEW_JS = """() => {
  const root = document.querySelector("#protocol-plot figure[data-chart='protocol-preview']");
  const u = root.uplot;
  return {
    points: Number(root.dataset.points),
    unit: root.dataset.unit,
    marks: root.marks.map((m) => [m.label, m.kind, m.t_s]),
    xMax: u.scales.x.max,
    ticks: u.axes[0]._values,
    series: u.series.length,
    bellow1Max: Math.max(...root.plotData[1].filter((v) => v !== null)),
  };
}"""


def open_protocol(page: Any, key: str) -> None:
    page.click("nav a[data-view='protocols']")
    page.click(f"#protocols-table tr[data-protocol='{key}'] button[data-open]")
    expect(page.locator("#protocol-plot figure[data-chart='protocol-preview']")).to_be_visible()


def test_the_view_lists_the_presets_and_previews_mmc_demo(page: Any, server: Service) -> None:
    page.click("nav a[data-view='protocols']")
    expect(page).to_have_url(re.compile(r"#/protocols$"))
    for name in PRESETS:
        row = page.locator(f"#protocols-table tr[data-protocol='{name}']")
        expect(row).to_contain_text(name)
        expect(row.locator("td").nth(1)).to_have_text("preset")
    # a compressed preset says so where it is listed, one that waits for the operator too
    expect(page.locator("tr[data-protocol='mmc-demo'] .badge")).to_have_text("compressed")
    expect(page.locator("tr[data-protocol='mmc'] .badge")).to_have_count(0)
    expect(page.locator("tr[data-protocol='fasting-to-fed'] .badge")).to_have_text("operator")
    expect(page.locator("tr[data-protocol='mmc-demo'] td").nth(3)).to_have_text("20 min")

    open_protocol(page, "mmc-demo")
    expect(page.locator("#protocol-preview-name")).to_have_text("(mmc-demo, compressed)")
    expect(page.locator("#protocol-summary")).to_have_text("3 steps · 20 min")
    expect(page.locator("#protocol-preview-note")).to_contain_text("Compressed")
    drawn = page.evaluate(PREVIEW_JS)
    # its 20 min on a minute axis, five bands (max and min of each bellow), the steps marked
    assert drawn["unit"] == "min" and drawn["points"] > 500, drawn
    assert drawn["xMax"] == pytest.approx(20.0), drawn
    assert drawn["series"] == 1 + 2 * 5, drawn
    assert 20.0 <= drawn["bellow1Max"] <= 21.0, drawn  # phase III's full stroke, 20.8 mm
    assert drawn["marks"] == [
        ["1. phase I", "step", 0.0],
        ["2. phase II", "step", pytest.approx(8.0)],
        ["3. phase III", "step", pytest.approx(16.0)],
    ], drawn
    assert drawn["ticks"] == [str(m) for m in range(0, 21, 2)], drawn  # whole minutes
    spans = page.locator("#protocol-spans li")
    expect(spans).to_have_text(
        [
            re.compile(r"^phase I hold · 0–8 min"),
            re.compile(r"^phase II irregular · 8–16 min"),
            re.compile(r"^phase III wave · 16–20 min"),
        ]
    )
    # its steps in the table, in the page's units
    steps = page.locator("#protocol-steps tbody tr")
    expect(steps).to_have_count(3)
    expect(page.locator("#proto-step-0-kind")).to_have_value("hold")
    expect(page.locator("#proto-step-2-name")).to_have_value("phase III")
    expect(page.locator("#proto-step-2-duration")).to_have_value("4")
    expect(page.locator("#proto-step-2-stroke")).to_have_value("20.8")
    expect(page.locator("#proto-step-2-frequency")).to_have_value("3")  # 0.05 Hz, 3 a minute
    expect(page.locator("#proto-step-1-stroke-min")).to_have_value("6.24")
    expect(page.locator("#proto-step-0-admittance")).to_have_value("off")
    shoot(page, "protocols_mmc_demo", 1440)
    shoot(page, "protocols_mmc_demo", 1024)

    # an hours-long one with holds for the operator: hours on the axis, admittance-on shaded
    open_protocol(page, "fasting-to-fed")
    expect(page.locator("#protocol-summary")).to_contain_text("9 steps · 2.35 h")
    figure = page.locator("#protocol-plot figure[data-chart='protocol-preview']")
    expect(figure).to_have_attribute("data-unit", "h")
    expect(figure).to_have_attribute("data-admittance-spans", "1")
    expect(page.locator("#protocol-spans li").nth(1)).to_contain_text("waits for the operator")
    shoot(page, "protocols_fasting_to_fed_preview", 1440, "#protocol-plot")


def test_a_refused_stroke_is_marked_on_its_cell_and_saves_get_versions(
    page: Any, server: Service, page_errors: Any
) -> None:
    page_errors.expect_http(422, r"/api/protocols$")
    open_protocol(page, "mmc-demo")
    page.fill("#proto-step-2-stroke", "500")
    page.fill("#proto-name", "e2e mmc, shorter III")
    page.click("#btn-protocol-save")
    note = page.locator("#proto-step-2-stroke-error")
    expect(note).to_have_text("must be above 0 mm and at most 31.20 mm (you gave 500 mm)")
    expect(page.locator("#proto-step-2-stroke")).to_have_attribute("aria-invalid", "true")
    message = page.locator("#protocol-message")
    expect(message).to_contain_text("Not saved: Step 3 stroke (mm): must be above 0 mm")
    expect(message).not_to_contain_text("needs at least 1 item")  # pydantic's echo, left out
    assert page.locator(".field-error").count() == 1
    shoot(page, "protocols_refused_stroke", 1440, "#protocol-form")
    shoot(page, "protocols_refused_stroke", 1024, "#protocol-form")
    names = [p["name"] for p in server.get("/api/protocols")["saved"]]
    assert "e2e mmc, shorter III" not in names

    # corrected (the note goes as the field changes), phase III shortened, previewed unsaved
    page.fill("#proto-step-2-stroke", "20")
    expect(note).to_have_count(0)
    page.fill("#proto-step-2-duration", "2")
    page.click("#btn-protocol-preview")
    expect(page.locator("#protocol-summary")).to_have_text("3 steps · 18 min")
    page.click("#btn-protocol-save")
    expect(message).to_have_text(re.compile(r"^Saved “e2e mmc, shorter III” as version 1 \(#\d+\)"))
    expect(page.locator("#protocol-source")).to_contain_text("version 1")
    saved = [
        p for p in server.get("/api/protocols")["saved"] if p["name"] == "e2e mmc, shorter III"
    ]
    assert len(saved) == 1 and saved[0]["version"] == 1
    phase_iii = saved[0]["steps"][2]
    assert phase_iii["duration_s"] == pytest.approx(120.0)
    assert phase_iii["amplitude_m"] == pytest.approx(0.020)
    assert saved[0]["compressed"] is True  # kept from the preset it started from

    page.click("#btn-protocol-save")
    expect(message).to_have_text(re.compile(r"^Saved “e2e mmc, shorter III” as version 2 \(#\d+\)"))
    rows = page.locator("#protocols-table tbody tr", has_text="e2e mmc, shorter III")
    expect(rows).to_have_count(2)
    expect(rows.nth(0).locator("td").nth(1)).to_have_text(re.compile(r"^saved #\d+ v2$"))
    expect(rows.nth(1).locator("td").nth(1)).to_have_text(re.compile(r"^saved #\d+ v1$"))
    # the run form offers both versions
    options = page.locator("#run-protocol option", has_text="e2e mmc, shorter III")
    expect(options).to_have_count(2)


def test_a_protocol_run_waits_for_continue_and_its_page_marks_the_steps(
    page: Any, server: Service, page_errors: Any
) -> None:
    page_errors.expect_http(409, r"/api/runs/\d+/continue$")
    answer = server.post("/api/protocols", {"name": "e2e meal", "steps": MEAL_STEPS})
    assert answer.status_code == 201, answer.text
    protocol = answer.json()
    page.reload()
    page.wait_for_selector("body[data-ready='true']")

    page.select_option("#run-protocol", str(protocol["id"]))
    # the fields a protocol sets are off, and the form says what it plays
    expect(page.locator("#run-mode")).to_be_disabled()
    expect(page.locator("#run-duration")).to_be_disabled()
    expect(page.locator("#traj-panel")).to_be_hidden()
    expect(page.locator("#run-protocol-note")).to_contain_text("e2e meal: 3 steps, 19 s")
    page.fill("#run-name", "e2e protocol run")
    page.fill("#run-operator", "e2e operator")
    page.fill("#run-rate", "25")
    expect(page.locator("#run-realtime")).to_be_checked()
    with page.expect_request(lambda r: r.url.endswith("/api/runs") and r.method == "POST") as sent:
        page.click("#btn-start")
    body = sent.value.post_data_json
    assert body["protocol"] == protocol["id"], body
    assert not {"mode", "duration_s", "trajectory"} & set(body), body
    message = page.locator("#run-message")
    # the first start of a fresh server runs its first pre-run check: seconds on a loaded machine
    expect(message).to_have_text(re.compile(r"^Run #\d+ (started|is running)"), timeout=30_000)
    run_id = int(message.get_attribute("data-run") or 0)
    run = server.get(f"/api/runs/{run_id}")
    assert run["mode"] == "protocol" and run["config"]["protocol"]["protocol_id"] == protocol["id"]

    step = page.locator("#st-step")
    expect(step).to_have_text(re.compile(r"^step 1/3 · warm-up · 0:0\d left$"), timeout=30_000)
    expect(page.locator("#st-continue")).to_be_hidden()
    expect(page.locator("#st-step-item")).to_have_class(re.compile(r"^st-step$"))
    # the hold waits: Continue shows, with what the operator is to do
    expect(step).to_have_text("step 2/3 · load the meal · waiting for the operator", timeout=20_000)
    button = page.locator("#st-continue")
    expect(button).to_be_visible()
    expect(page.locator("#wait-note")).to_have_text("load the meal, then continue")
    expect(page.locator("#st-step-item")).to_have_class(re.compile(r"\bwaiting\b"))
    shoot(page, "protocols_waiting", 1440)
    shoot(page, "protocols_waiting", 1024)
    expect(button).to_be_visible()  # still waiting: it waits for the operator, not a time

    button.click()
    answered = page.locator("#continue-message")
    expect(answered).to_have_text(
        f"Continued “load the meal” (step 2) of run #{run_id} as e2e operator: "
        "the next step starts."
    )
    expect(step).to_have_text(re.compile(r"^step 3/3 · after meal · 0:0\d left$"))
    expect(button).to_be_hidden()
    expect(page.locator("#wait-note")).to_have_text("")
    continued = server.events(run_id, "continue", at_least=1)
    assert continued[0]["data"]["operator"] == "e2e operator", continued
    shoot(page, "protocols_continued", 1440, "header")
    # a Continue the server refuses (409: no hold waits) is said, not thrown
    page.evaluate("() => document.getElementById('st-continue').click()")
    expect(answered).to_have_text(
        re.compile(r"^Not continued: 409: run \d+ is not waiting for an operator to continue")
    )
    expect(answered).to_have_class(re.compile(r"\berror\b"))

    ended = server.wait_run(run_id, timeout_s=30.0)
    assert ended["status"] == "completed", ended
    expect(page.locator("#st-step-item")).to_be_hidden()

    # the run's page: a metrics row per step (a hold has none, and says why), steps marked
    page.evaluate("(hash) => { window.location.hash = hash; }", f"#/runs/{run_id}")
    rows = page.locator("#run-step-metrics tbody tr")
    expect(rows).to_have_count(3)
    expect(rows.locator("th")).to_have_text(["warm-up", "load the meal", "after meal"])
    for index in (0, 2):
        mean = rows.nth(index).locator("td[data-metric='mean_force_n']")
        expect(mean).to_have_text(re.compile(r"^\d+\.\d+$"))
    expect(rows.nth(1).locator("td[data-unavailable]")).to_contain_text(
        "metrics cannot be computed"
    )
    expect(page.locator("#run-steps-protocol")).to_contain_text(
        f"Protocol e2e meal (saved #{protocol['id']} v1), 3 steps."
    )
    expect(page.locator("#run-summary")).to_contain_text("protocol e2e meal")
    force = page.locator("#run-plots figure[data-chart='force_n']")
    expect(force).to_have_attribute("data-marks", "3")
    marks = page.evaluate(
        "() => document.querySelector(\"#run-plots figure[data-chart='disp_m']\").marks"
        ".map((m) => [m.label, m.kind])"
    )
    assert marks == [
        ["1. warm-up", "step"],
        ["2. load the meal", "step"],
        ["3. after meal", "step"],
    ], marks
    page.wait_for_timeout(300)
    shoot(page, "protocols_run_page", 1440)
    shoot(page, "protocols_run_page", 1024)


def test_compare_chooses_a_protocol_step_of_two_protocol_runs(page: Any, server: Service) -> None:
    waves = [MEAL_STEPS[0], MEAL_STEPS[2]]  # the meal protocol without its hold
    body = {"object": "gelatin-round", "rate_hz": 25, "realtime": False}
    ids = []
    for stroke in (0.016, 0.0208):  # the second presses into the gel, the first barely
        steps = [{**waves[0], "amplitude_m": stroke}, waves[1]]
        run = server.start_run(protocol={"name": "e2e two waves", "steps": steps}, **body)
        ids.append(server.wait_run(run["id"])["id"])
    a, b = ids
    page.evaluate("(hash) => { window.location.hash = hash; }", f"#/compare?a={a}&b={b}")
    expect(page.locator("#compare-message")).to_contain_text(f"run #{a}")
    label = page.locator("#compare-step-label")
    expect(label).to_be_visible()  # both runs played a protocol
    expect(page.locator("#compare-step option")).to_have_text(
        ["whole runs", "1. warm-up", "2. after meal"]
    )
    page.select_option("#compare-step", "0")
    page.click("#btn-compare")
    expect(page).to_have_url(re.compile(rf"#/compare\?a={a}&b={b}&step=0$"))
    table = page.locator("#compare-table")
    expect(table).to_have_attribute("data-step", "0")
    expect(page.locator("#compare-table-title")).to_have_text(
        "Metrics of protocol step 1. warm-up (bellow average), change from the baseline"
    )
    expected = server.get("/api/compare", a=a, b=b, step=0)
    assert expected["step"] == 0
    change = expected["metrics"]["peak_force_n"]["change_pct"]
    assert change is not None and change > 10.0, expected  # the deeper stroke presses harder
    cell = table.locator("tr[data-metric='peak_force_n'] td[data-change]")
    assert float(cell.get_attribute("data-change") or "nan") == pytest.approx(change)
    # the traces over the step, each run from its start: 7 s of warm-up
    figure = page.locator("#compare-plot figure")
    expect(figure).to_contain_text("over the step")
    last_t = page.evaluate(
        "() => document.querySelector('#compare-plot figure').plotData[0].at(-1)"
    )
    assert 6.5 <= last_t <= 7.05, last_t
    shoot(page, "protocols_compare_step", 1440)
    # back to the whole runs
    page.select_option("#compare-step", "")
    page.click("#btn-compare")
    expect(page).to_have_url(re.compile(rf"#/compare\?a={a}&b={b}$"))
    expect(table).to_have_attribute("data-step", "")
