"""The dashboard's live plots in a real browser against the real service (a server of their own:
its first test sees a database without runs). Before any run they show their axes and units and
say so; after a reload during or after a run they show that run's stored samples; at 1440x900
they take the width beside the run controls, tell the five bellows apart (distinct colours and
widths, and how far apart the traces are), and their ticks step by 1, 2 or 5 with one count of
decimals. Screenshots go to test-output/screenshots/."""

from __future__ import annotations

import itertools
import math
import time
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

LIVE_TIMEOUT_MS = 30_000
CHARTS = ("disp_m", "force_n", "pressure_pa")
UNITS = {"disp_m": "mm", "force_n": "N", "pressure_pa": "kPa"}
NO_RUN = "No run yet — start one under Run"


def figure(chart: str) -> str:
    return f"#live-plots figure[data-chart='{chart}']"


# What a chart drew: its x range, its tick labels (uPlot keeps them per axis) and its series.
CHART_JS = """(sel) => {
  const u = document.querySelector(sel).uplot;
  return {
    x: [u.scales.x.min, u.scales.x.max],
    y: [u.scales.y.min, u.scales.y.max],
    ticks: u.axes.map((a) => a._values),
    labels: u.axes.map((a) => a.label),
    series: u.series.slice(1).map((s) => ({ stroke: s._stroke, width: s.width })),
  };
}"""


def is_nice_step(step: float) -> bool:
    """1, 2 or 5 times a power of ten."""
    mantissa = step / 10 ** math.floor(math.log10(step) + 1e-9)
    return any(math.isclose(mantissa, m, rel_tol=1e-6) for m in (1.0, 2.0, 5.0))


def assert_nice_ticks(labels: list[str], where: str) -> None:
    values = [float(t.replace("\u2212", "-")) for t in labels]
    decimals = {len(t.split(".")[1]) if "." in t else 0 for t in labels}
    assert len(decimals) == 1, (where, labels)  # 0.000, 0.002, 0.004: one count of decimals
    steps = {round(b - a, 12) for a, b in itertools.pairwise(values)}
    assert len(steps) == 1 and is_nice_step(steps.pop()), (where, labels)


def stored_time(server: Service, run_id: int) -> float:
    """The run time (s) of the run's newest stored sample (0 before its first)."""
    body = server.get(f"/api/runs/{run_id}/samples", points=1, fields="force_n")
    ends = body.get("t_end_s") or body.get("t_s") or [0.0]
    return float(ends[-1])


def wait_run_time(server: Service, run_id: int, t_s: float) -> float:
    """Wait until the live run has stored t_s seconds of samples; that time."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if (stored := stored_time(server, run_id)) > t_s:
            return stored
        time.sleep(0.3)
    raise AssertionError(f"run {run_id} did not reach {t_s} s")


def test_before_the_first_run_the_plots_show_axes_units_and_say_so(
    page: Any, server: Service
) -> None:
    assert server.get("/api/runs")["count"] == 0  # this module's own server: no run yet
    for chart in CHARTS:
        fig = page.locator(figure(chart))
        expect(fig).to_have_attribute("data-empty", NO_RUN)
        expect(fig).to_have_attribute("data-points", "0")
        drawn = page.evaluate(CHART_JS, figure(chart))
        assert drawn["x"] == [0, 30], drawn  # the 30 s window, before its first sample
        x_ticks, y_ticks = drawn["ticks"]
        assert x_ticks and x_ticks[0] == "0" and x_ticks[-1] == "30", x_ticks
        assert y_ticks, drawn
        assert drawn["labels"] == ["t (s)", UNITS[chart]], drawn["labels"]
    expect(page.locator("#live-note")).to_have_text("")
    page.locator("section.signals").screenshot(
        path=str(SCREENSHOTS / "live_plots_before_a_run.png")
    )


def test_a_reload_during_and_after_a_run_shows_that_runs_samples(
    page: Any, server: Service
) -> None:
    run = server.start_run(name="e2e reload", object="gelatin-round", duration_s=120)
    stored_s = wait_run_time(server, run["id"], 8.0)
    page.reload()
    page.wait_for_selector("body[data-ready='true']")
    # the run's stored seconds are drawn at once, not only what the stream brings from now on
    page.wait_for_function(
        # the stream's samples can arrive before the stored ones are read: wait for the latter
        "(sel) => (document.querySelector(sel)?.plotData?.[0] ?? [99])[0] < 1.0",
        arg=figure("force_n"),
        timeout=LIVE_TIMEOUT_MS,
    )
    t = page.evaluate("(sel) => document.querySelector(sel).plotData[0]", figure("force_n"))
    assert t[0] < 1.0 and t[-1] >= stored_s - 1.0, (t[0], t[-1], stored_s)
    assert all(b > a for a, b in itertools.pairwise(t)), "samples out of order"
    page.locator("section.signals").screenshot(
        path=str(SCREENSHOTS / "live_plots_reload_during.png")
    )

    server.post(f"/api/runs/{run['id']}/stop")
    ended = server.wait_run(run["id"])
    page.reload()
    page.wait_for_selector("body[data-ready='true']")
    note = page.locator("#live-note")
    expect(note).to_have_text(f"Run #{run['id']} (stopped): its last 30 s. No run is live.")
    fig = page.locator(figure("disp_m"))
    expect(fig).not_to_have_attribute("data-points", "0", timeout=LIVE_TIMEOUT_MS)
    drawn = page.evaluate("(sel) => document.querySelector(sel).plotData", figure("disp_m"))
    samples = server.get(f"/api/runs/{run['id']}/samples", raw=True, points=10000)
    last = ended["n_samples"] - 1
    assert drawn[0][-1] == samples["t_s"][last]
    for bellow in range(5):  # each bellow's own column, in mm
        expected = samples["disp_m"][last][bellow] * 1e3
        assert math.isclose(drawn[1 + bellow][-1], expected, rel_tol=1e-9), bellow
    page.locator("section.signals").screenshot(
        path=str(SCREENSHOTS / "live_plots_reload_after.png")
    )


def test_the_plots_take_the_width_tell_the_bellows_apart_and_tick_nicely(
    page: Any, server: Service
) -> None:
    page.set_viewport_size({"width": 1440, "height": 900})
    run = server.start_run(name="e2e width", object="gelatin-round", duration_s=120)
    wait_run_time(server, run["id"], 6.0)
    page.wait_for_function(
        "(sel) => Number(document.querySelector(sel)?.dataset.points || 0) > 60",
        arg=figure("force_n"),
        timeout=LIVE_TIMEOUT_MS,
    )
    # the width beside the run controls (a third column left them about 330 px)
    plots = page.locator("#live-plots").bounding_box()
    controls = page.locator("#run-form").bounding_box()
    assert plots and controls and plots["width"] > 900, plots
    assert plots["x"] > controls["x"] + controls["width"]
    # five colours, five widths: coinciding traces show as stripes around one another
    drawn = page.evaluate(CHART_JS, figure("disp_m"))
    strokes = [s["stroke"] for s in drawn["series"]]
    widths = [s["width"] for s in drawn["series"]]
    assert len(set(strokes)) == 5 and widths == sorted(widths, reverse=True), drawn["series"]
    assert len(set(widths)) == 5, widths
    # the traces are the five bellows' own data (no column drawn five times) and the caption
    # says how far apart they are at most
    data = page.evaluate("(sel) => document.querySelector(sel).plotData", figure("disp_m"))
    columns = data[1:6]
    assert len({tuple(c) for c in columns}) == 5, "two bellows drew the same column"
    spread = max(
        max(v) - min(v) for v in zip(*columns, strict=True) if all(x is not None for x in v)
    )
    caption = page.locator(f"{figure('disp_m')} .plot-note")
    expect(caption).to_contain_text("the five at most")
    shown = float(caption.inner_text().split("at most ")[1].split(" ")[0])
    assert math.isclose(shown, spread, rel_tol=0.06), (shown, spread)
    for chart in CHARTS:
        x_ticks, y_ticks = page.evaluate(CHART_JS, figure(chart))["ticks"]
        assert_nice_ticks(x_ticks, f"{chart} x")
        assert_nice_ticks(y_ticks, f"{chart} y")
    page.locator("section.signals").screenshot(path=str(SCREENSHOTS / "live_plots_1440x900.png"))


def test_a_force_axis_of_a_few_millinewtons_ticks_by_1_2_or_5(page: Any, server: Service) -> None:
    # the trial's force axis (idle noise, up to 8 mN) read 0, 0.003, 0.005, 0.008
    ticks = page.evaluate(
        """async () => {
          const { lineChart } = await import('/js/plots.js');
          const host = document.createElement('div');
          host.style.width = '900px';
          document.body.append(host);
          const chart = lineChart(host, { title: 'force', xLabel: 't (s)', yLabel: 'N',
            series: [{ label: 'force', color: '#1f77b4' }] });
          chart.setData([[0, 1, 2, 3], [0, 0.003, 0.008, 0.001]]);
          await new Promise((resolve) => requestAnimationFrame(() => resolve()));
          const values = chart.root.uplot.axes[1]._values;
          chart.destroy();
          host.remove();
          return values;
        }"""
    )
    # uPlot's own steps took 2.5 mN here, and its three-decimal labels hid that
    assert len(ticks) >= 2 and ticks[0] == "0.000", ticks
    assert_nice_ticks(ticks, "force")
