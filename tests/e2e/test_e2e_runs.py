"""Run history, the page of one run with its CSV download, and the comparison of two runs, in a
real browser against the real service (simulated runs as fast as the worker can go)."""

from __future__ import annotations

import csv
import datetime as dt
import math
import re
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from e2e_support import SCREENSHOTS, page_number, significant_figures
from harness import Service
from playwright.sync_api import expect

from controller.evaluation.metrics import METRIC_NAMES
from loop.closed_loop import SAMPLE_FIELDS

# A browser test (make test runs them after the parallel part, two at a time beside each
# other only): the browser renders in software and the waits are bounded in wall time (a
# message within 5 s), which beside the CPU-bound parallel part (-n 3) failed twice on a fresh
# clone; nothing here measures time, so a second browser test beside it is not a fault.
pytestmark = pytest.mark.browser

#: What the page shows for a metric: SI value times this (mm for lengths).
DISPLAY_SCALE = {"tracking_rms_m": 1e3, "tracking_max_m": 1e3}
DISPLAY_SCALE |= {"tracking_rms_xr_m": 1e3, "tracking_max_xr_m": 1e3}


def shown_number(text: str) -> float:
    return float(text.replace("−", "-").replace("%", "").strip())


def assert_shown(text: str, value: float) -> None:
    """The page rounds to 4 significant figures."""
    assert math.isclose(shown_number(text), value, rel_tol=1e-3, abs_tol=1e-12), (text, value)


def fast_run(server: Service, **overrides: Any) -> dict[str, Any]:
    body = {"object": "gelatin-round", "mode": "custom", "duration_s": 20, "realtime": False}
    run = server.start_run(**(body | overrides))
    return server.wait_run(run["id"])


def test_run_in_history_with_metrics_page_and_csv(
    page: Any, server: Service, tmp_path: Path
) -> None:
    # start it from the page, as fast as the worker can go
    page.fill("#run-name", "e2e history")
    page.fill("#run-duration", "20")
    expect(page.locator("#run-rate")).to_have_attribute("placeholder", re.compile(r"^\d"))
    page.fill("#run-rate", "50")  # the control rate the run form sets (blank: the service's)
    page.uncheck("#run-realtime")
    page.click("#btn-start")
    # the message follows the run: started, then (fast) how it ended
    message = page.locator("#run-message")
    # the first start of a fresh server runs its first pre-run check: seconds on a loaded machine
    expect(message).to_have_text(re.compile(r"^Run #\d+ (started|completed)\.$"), timeout=30_000)
    run_id = int(message.get_attribute("data-run") or 0)
    run = server.wait_run(run_id)
    expect(message).to_have_text(f"Run #{run_id} completed.")
    assert run["status"] == "completed" and run["metrics"]
    assert run["config"]["rate_hz"] == 50 and abs(run["n_samples"] - 20 * 50) <= 1

    page.click("nav a[data-view='runs']")
    row = page.locator(f"#runs-table tr[data-run='{run_id}']")
    expect(row).to_contain_text("e2e history")
    expect(row).to_contain_text("completed")
    mean_force = row.locator("td[data-metric='mean_force_n']").inner_text()
    assert_shown(mean_force, run["metrics"]["mean_force_n"])

    # filters: status, mode, object and date each keep or drop the run
    today = dt.date.today()
    checks = [
        ("select[name='status']", "completed", True),
        ("select[name='status']", "aborted", False),
        ("select[name='mode']", "fasting", False),
        ("input[name='object']", "balloon", False),
        ("input[name='from']", (today + dt.timedelta(days=1)).isoformat(), False),
        ("input[name='to']", (today + dt.timedelta(days=1)).isoformat(), True),
    ]
    for selector, value, kept in checks:
        page.click("#runs-filter button[type='reset']")
        field = page.locator(f"#runs-filter {selector}")
        if selector.startswith("select"):
            field.select_option(value)
        else:
            field.fill(value)
        page.click("#runs-filter button[type='submit']")
        expect(page.locator(f"#runs-table tr[data-run='{run_id}']")).to_have_count(int(kept))
    page.click("#runs-filter button[type='reset']")
    page.click("#runs-filter button[type='submit']")

    # the run page: metrics as stored, events, plots of the stored samples
    page.locator(f"#runs-table tr[data-run='{run_id}'] a").first.click()
    expect(page).to_have_url(re.compile(f"#/runs/{run_id}$"))
    expect(page.locator("#run-status")).to_have_text("completed")
    for name in (*METRIC_NAMES, "force_threshold_n"):
        cell = page.locator(f"#run-metrics tr[data-metric='{name}'] td.num")
        assert_shown(cell.inner_text(), run["metrics"][name] * DISPLAY_SCALE.get(name, 1.0))
    expect(page.locator("#run-events tr[data-kind='start']")).to_have_count(1)
    force_plot = page.locator("#run-plots figure[data-chart='force_n']")
    expect(force_plot).to_have_attribute("data-points", str(run["n_samples"]))
    # drawn in display units: displacement in mm, force in N, pressure in kPa (bellow 1, last step)
    samples = server.get(f"/api/runs/{run_id}/samples")
    for field, scale in (("disp_m", 1e3), ("force_n", 1.0), ("pressure_pa", 1e-3)):
        drawn = page.evaluate(
            "(f) => document.querySelector(`#run-plots figure[data-chart='${f}']`).plotData",
            field,
        )
        assert drawn[0] == samples["t_s"]
        assert math.isclose(drawn[1][-1], samples[field][-1][0] * scale, rel_tol=1e-9)

    # the CSV download: every stored step, the same values as the samples API
    with page.expect_download() as info:
        page.click("#run-csv")
    path = tmp_path / "run.csv"
    info.value.save_as(path)
    with path.open() as handle:
        rows = list(csv.reader(handle))
    header = ["step", "t_s"] + [f"{f}_{i}" for f in SAMPLE_FIELDS for i in range(5)]
    assert rows[0] == header
    assert len(rows) - 1 == run["n_samples"]
    last = rows[-1]
    assert math.isclose(float(last[1]), samples["t_s"][-1], abs_tol=1e-6)
    for b in range(5):
        force = float(last[header.index(f"force_n_{b}")])
        assert math.isclose(force, samples["force_n"][-1][b], rel_tol=1e-8, abs_tol=1e-12)

    # the Parquet download beside it: the same steps, columns and values as the CSV
    with page.expect_download() as info:
        page.click("#run-parquet")
    assert info.value.suggested_filename == f"run-{run_id}.parquet"
    parquet = tmp_path / "run.parquet"
    info.value.save_as(parquet)
    table = pq.read_table(parquet)
    assert table.column_names == header and table.num_rows == run["n_samples"]
    for name, text in zip(header, last, strict=True):
        assert math.isclose(table.column(name)[-1].as_py(), float(text), rel_tol=1e-12)


def test_compare_two_runs_shows_tables_and_force_traces(page: Any, server: Service) -> None:
    # the admittance-on run first: the baseline is still the run with admittance off
    on = fast_run(server, name="e2e on", admittance={"enabled": True})
    off = fast_run(server, name="e2e off", admittance={"enabled": False})
    expected = server.get("/api/compare", a=on["id"], b=off["id"])
    assert expected["baseline"] == off["id"]

    page.click("nav a[data-view='runs']")
    # the table says which run had admittance on, which the comparison turns on
    header = page.locator("#runs-table thead th").all_inner_texts()
    for run, enabled in ((on, "on"), (off, "off")):
        row = page.locator(f"#runs-table tr[data-run='{run['id']}']")
        cell = row.locator("td").nth(header.index("Admittance"))
        expect(cell).to_have_text(enabled)
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.locator("#runs-table").screenshot(path=str(SCREENSHOTS / "runs_admittance_column.png"))
    for run in (on, off):
        page.locator(f"#runs-table tr[data-run='{run['id']}'] input[type='checkbox']").check()
    page.click("#runs-compare")
    expect(page).to_have_url(re.compile(rf"#/compare\?a={on['id']}&b={off['id']}$"))
    table = page.locator("#compare-table")
    expect(table.locator("tbody tr")).to_have_count(len(expected["metrics"]))
    # columns labelled by what differs, the baseline first
    expect(page.locator("#compare-col-base")).to_contain_text("admittance off")
    expect(page.locator("#compare-col-base")).to_contain_text(f"baseline · run #{off['id']}")
    expect(page.locator("#compare-col-other")).to_contain_text("admittance on")
    expect(page.locator("#compare-col-paper")).to_be_visible()
    for name, metric in expected["metrics"].items():
        row = table.locator(f"tr[data-metric='{name}']")
        cells = row.locator("td")
        scale = DISPLAY_SCALE.get(name, 1.0)
        if metric["baseline"] is not None:
            assert_shown(cells.nth(0).inner_text(), metric["baseline"] * scale)
        if metric["other"] is not None:
            assert_shown(cells.nth(1).inner_text(), metric["other"] * scale)
        change = cells.nth(2).inner_text()
        if metric["change_pct"] is None:
            assert change == "–"
        else:
            assert change.endswith("%")
            assert math.isclose(shown_number(change), metric["change_pct"], abs_tol=0.06)
    # the paper's headline: the admittance loop lowers the mean force on the round gelatin,
    # shown as a fall from the baseline (the issue's +29.6 % was the change the wrong way round)
    mean = expected["metrics"]["mean_force_n"]
    assert mean["change_pct"] < 0
    paper = expected["paper"]["metrics"]["mean_force_n"]
    paper_cell = table.locator("tr[data-metric='mean_force_n'] td[data-role='paper']")
    expect(paper_cell).to_contain_text(f"−{abs(paper['change_pct']):.1f} %")
    cycle_cell = table.locator("tr[data-metric='cycle_freq_hz'] td[data-role='paper']")
    expect(cycle_cell).not_to_have_text("–")
    # one shared threshold, stated, and every threshold metric says it uses it
    threshold = f"{page_number(expected['force_threshold_n'])} N"
    expect(page.locator("#compare-threshold")).to_contain_text(f"run #{off['id']}")
    expect(page.locator("#compare-threshold")).to_contain_text(threshold)
    for name in ("time_above_s", "cycle_freq_hz"):
        label = table.locator(f"tr[data-metric='{name}'] th")
        expect(label).to_contain_text(f"the shared threshold, {threshold}")
    expect(page.locator("#compare-warnings li")).to_have_count(0)
    plot = page.locator("#compare-plot figure")
    expect(plot).to_have_count(1)
    assert int(plot.get_attribute("data-points")) >= min(off["n_samples"], on["n_samples"])
    expect(plot.locator(".u-legend")).to_contain_text(f"admittance off (run #{off['id']})")
    expect(plot.locator(".u-legend")).to_contain_text(f"admittance on (run #{on['id']})")

    # the user marks the other run as the baseline: the change is computed from it instead
    page.select_option("#compare-baseline", "a")
    page.click("#btn-compare")
    expect(page.locator("#compare-col-base")).to_contain_text(f"run #{on['id']}")
    marked = server.get("/api/compare", a=on["id"], b=off["id"], baseline=on["id"])
    row = table.locator("tr[data-metric='mean_force_n'] td")
    expect(row.nth(2)).to_have_text(f"+{marked['metrics']['mean_force_n']['change_pct']:.1f} %")
    # the pair is no longer the paper's experiment (off -> on): no paper column, a note says why
    expect(page.locator("#compare-col-paper")).to_be_hidden()
    expect(page.locator("#compare-paper-note")).to_contain_text("admittance off (baseline)")


def test_a_short_run_is_compared_with_a_warning_not_a_number(page: Any, server: Service) -> None:
    """A run stopped before its second cycle: its metrics cannot be computed from one
    consistent window, and the page says so instead of showing a number."""
    short = fast_run(server, name="e2e short", duration_s=12, admittance={"enabled": True})
    full = fast_run(server, name="e2e full", admittance={"enabled": False})
    assert short["metrics"].get("unavailable")
    page.goto(f"{server.url}/#/compare?a={full['id']}&b={short['id']}")
    warnings = page.locator("#compare-warnings li")
    expect(warnings.first).to_contain_text(f"run #{short['id']}")
    row = page.locator("#compare-table tr[data-metric='mean_force_n'] td")
    expect(row.nth(1)).to_have_text("–")
    expect(row.nth(2)).to_have_text("–")
    # in Runs its mean force is "n/a" with the reason, not a number from another window
    page.click("nav a[data-view='runs']")
    cell = page.locator(f"#runs-table tr[data-run='{short['id']}'] td[data-metric='mean_force_n']")
    expect(cell).to_have_text("n/a")
    assert "cycle" in (cell.get_attribute("title") or "")
    page.goto(f"{server.url}/#/runs/{short['id']}")
    expect(page.locator("#run-metrics tr[data-metric='unavailable']")).to_contain_text("cycle")


def test_a_long_runs_plots_show_every_peak_and_zoom_to_full_resolution(
    page: Any, server: Service
) -> None:
    run = fast_run(server, name="e2e long", duration_s=60, rate_hz=100)  # 6000 steps
    page.goto(f"{server.url}/#/runs/{run['id']}")
    force_plot = page.locator("#run-plots figure[data-chart='force_n']")
    expect(force_plot).to_have_attribute("data-kind", "envelope")
    pages: list[float] = []  # every stored force of bellow 1, in raw pages
    params: dict[str, Any] = {"raw": True, "points": 2500, "fields": "force_n"}
    while True:
        body = server.get(f"/api/runs/{run['id']}/samples", **params)
        pages.extend(row[0] for row in body["force_n"])
        if body.get("next_cursor") is None:
            break
        params["cursor"] = body["next_cursor"]
    assert len(pages) == run["n_samples"] == 6000
    drawn = page.evaluate(
        "() => document.querySelector(\"#run-plots figure[data-chart='force_n']\").plotData"
    )
    assert int(force_plot.get_attribute("data-points")) <= 1000  # one x a bucket
    assert max(drawn[1]) == max(pages)  # bellow 1's bucket maxima reach the true peak, exactly
    assert min(drawn[2]) == min(pages)  # ... and its minima the true trough

    # drag across an eighth of the force plot: that window comes back sample by sample
    box = force_plot.locator(".u-over").bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + 0.44 * box["width"], y)
    page.mouse.down()
    page.mouse.move(box["x"] + 0.56 * box["width"], y, steps=8)
    page.mouse.up()
    expect(force_plot).to_have_attribute("data-kind", "raw")
    expect(page.locator("#run-window-text")).to_contain_text("Zoomed")
    zoomed = page.evaluate(
        "() => document.querySelector(\"#run-plots figure[data-chart='force_n']\").plotData"
    )
    t0, t1 = zoomed[0][0], zoomed[0][-1]
    assert 60 * 0.35 < t0 < t1 < 60 * 0.65 and len(zoomed[0]) > 400
    window = server.get(f"/api/runs/{run['id']}/samples", t0=t0, t1=t1, points=1000)
    assert window["kind"] == "raw" and zoomed[0] == window["t_s"]
    assert zoomed[1] == [row[0] for row in window["force_n"]]
    page.click("#run-zoom-out")
    expect(force_plot).to_have_attribute("data-kind", "envelope")
    expect(page.locator("#run-window-text")).to_contain_text("Whole run")


#: fmt's rule, case by case (web/js/units.js): 4 significant figures, fixed, trailing zeros kept
FMT_CASES = [
    (7.964e-4, 4, "0.0007964"),
    (0.3, 4, "0.3000"),
    (0.1 + 0.2, 4, "0.3000"),
    (0.4101, 4, "0.4101"),
    (600, 4, "600"),
    (12345.6, 4, "12346"),
    (9.99996, 4, "10.00"),
    (-0.0123, 4, "\u22120.01230"),
    (-0.00001, 2, "\u22120.000010"),
    (0.99912, 5, "0.99912"),
]


def test_one_rule_for_numbers_in_the_runs_list_and_compare(page: Any, server: Service) -> None:
    for value, digits, text in FMT_CASES:
        shown = page.evaluate(
            "([v, d]) => import('/js/units.js').then((units) => units.fmt(v, d))",
            [value, digits],
        )
        assert shown == text, (value, digits, shown)
    # an empty ring's mean force (below a mN) beside a gel's: both fixed, both 4 figures
    empty = fast_run(server, name="e2e empty ring", object="none")
    off = fast_run(server, name="e2e numbers off", admittance={"enabled": False})
    on = fast_run(server, name="e2e numbers on", admittance={"enabled": True})
    assert empty["metrics"]["mean_force_n"] < 1e-3 < off["metrics"]["mean_force_n"]
    page.click("nav a[data-view='runs']")
    for run in (empty, off, on):
        cell = page.locator(
            f"#runs-table tr[data-run='{run['id']}'] td[data-metric='mean_force_n']"
        )
        expect(cell).to_have_text(page_number(run["metrics"]["mean_force_n"]))
        text = cell.inner_text()
        assert "e" not in text and significant_figures(text) == 4, text
    page.locator("#runs-table").screenshot(path=str(SCREENSHOTS / "numbers_runs_list.png"))

    page.goto(f"{server.url}/#/compare?a={off['id']}&b={on['id']}")
    table = page.locator("#compare-table")
    expect(table.locator("tbody tr").first).to_be_visible()
    compared = server.get("/api/compare", a=off["id"], b=on["id"])
    for name, metric in compared["metrics"].items():
        cells = table.locator(f"tr[data-metric='{name}'] td")
        scale = DISPLAY_SCALE.get(name, 1.0)
        for i, role in enumerate(("baseline", "other")):
            if metric[role] is None:
                continue
            value = metric[role] * scale
            text = cells.nth(i).inner_text()
            assert text == page_number(value), (name, role, text, value)
            # every measured value to 4 figures (an exact integer such as 0 as itself)
            assert float(value).is_integer() or significant_figures(text) == 4, (name, text)
        change = cells.nth(2).inner_text()
        if metric["change_pct"] is not None:
            assert re.fullmatch(r"[+\u2212]?\d+\.\d %", change), (name, change)
    page.locator("#compare-table").screenshot(path=str(SCREENSHOTS / "numbers_compare_table.png"))
