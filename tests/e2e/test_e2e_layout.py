"""The page's layout during a live run with the 3D view shown, as a new user sees it: at
1440×900 the status bar is one row and the run controls and the force plot are on screen
without scrolling; at 1024×768 nothing overlaps and nothing is cut off on any view; the
emergency stop has a place of its own (the status bar) and covers no data. Screenshots of both
sizes go to test-output/screenshots/."""

from __future__ import annotations

import json
from typing import Any

import pytest
from e2e_support import SCREENSHOTS
from harness import Service
from playwright.sync_api import expect

# Alone (make test runs it after the parallel part): the browser renders in software and its
# waits are bounded in wall time (a frame settling, a message within 5 s); beside other
# workers two of them failed on a fresh clone (-n 3).
pytestmark = pytest.mark.alone
#: The server runs with its 3D view (tests/e2e/conftest.py's `server`).
VIEW_3D = True

VIEWS = ("dashboard", "runs", "compare", "protocols", "queue", "calibration", "profiles", "studies")

# Rectangles of the elements that must not overlap, and what sticks out of its own box.
LAYOUT_JS = """() => {
  const box = (e) => {
    const r = e.getBoundingClientRect();
    return [r.left, r.top, r.right, r.bottom];
  };
  const shown = (e) => e.offsetParent !== null && e.getBoundingClientRect().width > 0;
  const view = document.querySelector('main > .view:not([hidden])');
  const cards = [...view.querySelectorAll('.card')].filter(shown);
  const inner = 'input, select, textarea, button, .plot, iframe, table';
  const controls = [...view.querySelectorAll(inner)].filter((e) => shown(e) && e.closest('.card'));
  const outside = controls.filter((c) => {
    const card = c.closest('.card').getBoundingClientRect();
    const r = c.getBoundingClientRect();
    const scroller = c.closest('.scroll-x');
    return !scroller && (r.left < card.left - 1 || r.right > card.right + 1);
  }).map((c) => c.id || c.name || c.tagName);
  const bar = document.querySelector('.statusbar');
  return {
    cards: cards.map(box),
    cardNames: cards.map((c) => c.querySelector('h2')?.textContent),
    outside,
    overflowing: [...cards, bar]
      .filter((e) => e.scrollWidth > e.clientWidth + 1)
      .map((e) => e.className),
    pageOverflow: document.documentElement.scrollWidth - window.innerWidth,
    bar: box(bar),
    barItems: [...bar.children].filter(shown).map(box),
    estop: box(document.getElementById('estop')),
  };
}"""


def overlap(a: list[float], b: list[float]) -> bool:
    return min(a[2], b[2]) - max(a[0], b[0]) > 0.5 and min(a[3], b[3]) - max(a[1], b[1]) > 0.5


def assert_nothing_overlaps_or_is_cut_off(page: Any, where: str) -> dict[str, Any]:
    layout = page.evaluate(LAYOUT_JS)
    assert layout["pageOverflow"] <= 0, (where, layout["pageOverflow"])
    assert layout["overflowing"] == [], (where, layout["overflowing"])
    assert layout["outside"] == [], (where, layout["outside"])
    cards = layout["cards"]
    for i, a in enumerate(cards):
        for j in range(i + 1, len(cards)):
            assert not overlap(a, cards[j]), (where, layout["cardNames"][i], layout["cardNames"][j])
        assert not overlap(a, layout["estop"]), (where, "e-stop over", layout["cardNames"][i])
    items = layout["barItems"]
    for i, a in enumerate(items):
        assert all(not overlap(a, b) for b in items[i + 1 :]), (where, "status bar items overlap")
    return layout


def show_view_in_sight(page: Any) -> None:
    """Scroll to the 3D view (below the live plots up to 1919 px: out of sight it draws
    nothing) and wait until the page uncovers it (its client has started)."""
    page.locator("#view3d").scroll_into_view_if_needed()
    expect(page.locator("#view3d")).to_have_attribute("data-state", "shown", timeout=30_000)


def start_live_run_with_view(page: Any, server: Service) -> int:
    run = server.start_run(
        name="e2e layout", object="gelatin-round", duration_s=120, rate_hz=100, realtime=True
    )
    page.check("#view3d-toggle")
    expect(page.locator("#st-run")).to_contain_text(f"#{run['id']}", timeout=30_000)
    expect(page.frame_locator("#view3d").locator("canvas").first).to_be_visible(timeout=30_000)
    show_view_in_sight(page)
    page.evaluate("() => window.scrollTo(0, 0)")
    page.wait_for_function(
        "() => Number(document.querySelector(\"#live-plots figure[data-chart='force_n']\")"
        "?.dataset.points || 0) > 20",
        timeout=30_000,
    )
    return int(run["id"])


def test_at_1440_the_controls_one_row_status_bar_and_force_plot_fit(
    page: Any, server: Service
) -> None:
    start_live_run_with_view(page, server)
    page.set_viewport_size({"width": 1440, "height": 900})
    page.wait_for_timeout(500)
    layout = assert_nothing_overlaps_or_is_cut_off(page, "dashboard 1440")
    bar = layout["bar"]
    assert bar[3] - bar[1] < 64, f"status bar {bar[3] - bar[1]:.0f} px tall"
    tops = [item[1] for item in layout["barItems"]]
    bottoms = [item[3] for item in layout["barItems"]]
    assert max(tops) < min(bottoms), "the status bar wraps to a second row"
    for selector in (
        "#run-form",
        "#btn-start",
        "#btn-stop",
        "#live-plots figure[data-chart='force_n']",
    ):
        rect = page.locator(selector).bounding_box()
        assert rect is not None and rect["y"] >= 0 and rect["y"] + rect["height"] <= 900, selector
    estop = page.locator("#estop").bounding_box()
    assert estop is not None and estop["y"] + estop["height"] <= bar[3]  # inside the bar
    page.screenshot(path=str(SCREENSHOTS / "layout_dashboard_1440x900.png"))


def test_at_1024_nothing_overlaps_or_is_cut_off_on_any_view(page: Any, server: Service) -> None:
    start_live_run_with_view(page, server)
    page.set_viewport_size({"width": 1024, "height": 768})
    page.wait_for_timeout(500)
    for view in VIEWS:
        page.click(f"nav a[data-view='{view}']")
        page.wait_for_timeout(400)
        assert_nothing_overlaps_or_is_cut_off(page, f"{view} 1024")
        page.screenshot(path=str(SCREENSHOTS / f"layout_{view}_1024x768.png"), full_page=True)
    page.click("nav a[data-view='dashboard']")
    frame = page.locator("#view3d").bounding_box()
    # below 576 px viser switches to its phone layout, whose open panel covers the scene
    assert frame is not None and frame["width"] >= 577, frame
    panel = page.frame_locator("#view3d").locator("text=Control panel")
    expect(panel).to_be_visible()  # docked to the side as a strip, not over the scene
    page.set_viewport_size({"width": 1440, "height": 900})


# The page's event-loop lag: a 20 ms timer's lateness, sampled for `ms` milliseconds.
LAG_JS = """(ms) => new Promise((resolve) => {
  const period = 20, lags = [];
  let expected = performance.now() + period;
  const tick = () => {
    const now = performance.now();
    lags.push(Math.max(0, now - expected));
    expected = now + period;
    if (lags.length * period < ms) setTimeout(tick, period); else resolve(lags);
  };
  setTimeout(tick, period);
})"""


@pytest.mark.alone  # the page's lag under 50 ms at p95, the e-stop within 100 ms
def test_with_the_view_shown_the_page_stays_responsive(page: Any, server: Service) -> None:
    """During a 100 Hz run with the 3D view shown (software rendering): the page's event-loop
    lag stays under 50 ms at p95 and an e-stop click reaches the server within 100 ms."""
    run_id = start_live_run_with_view(page, server)
    show_view_in_sight(page)  # drawing: the lag measured is the page's beside a live view
    page.wait_for_timeout(2000)  # the view has drawn its first frames
    lags = sorted(page.evaluate(LAG_JS, 8000))
    p95 = lags[int(0.95 * (len(lags) - 1))]
    page.click("#estop")
    expect(page.locator("#estop-message")).to_contain_text("rig vented")
    reached_ms = float(page.locator("#estop").get_attribute("data-reached-server-ms") or "nan")
    assert server.wait_run(run_id)["status"] == "aborted"
    figures = {"lag_p95_ms": p95, "lag_max_ms": lags[-1], "estop_reached_server_ms": reached_ms}
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    (SCREENSHOTS.parent / "view3d_responsiveness.json").write_text(json.dumps(figures, indent=1))
    print("view shown, 100 Hz run:", figures)
    assert p95 < 50.0, figures
    assert 0.0 <= reached_ms < 100.0, figures
    page.wait_for_timeout(2000)  # the view draws the idle rig (at most 2 frames a second)
    page.locator("#view3d").screenshot(path=str(SCREENSHOTS / "view3d_after_estop.png"))
