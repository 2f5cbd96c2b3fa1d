"""The 3D view in a real browser (software rendering, as on a machine without a GPU): viser's
"software rendering" notice never shows over it (the page covers the view while its client
starts, a frame loaded out of sight included), it shows the live rig only (after a run has
ended, the idle rig at rest, as before the run) and, during a run, the ring framed above the
space-time surface at 1440×900 and 1024×768. Screenshots go to test-output/screenshots/."""

from __future__ import annotations

from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest
from e2e_support import SCREENSHOTS
from harness import Service
from playwright.sync_api import expect

# Alone (make test runs it after the parallel part): the browser renders in software and its
# waits are bounded in wall time (a frame settling, a message within 5 s); beside other
# workers two of them failed on a fresh clone (-n 3).
pytestmark = pytest.mark.alone

NOTICE = "Software WebGL rendering detected"
#: The view draws at most 2 frames a second (backend/view/ring_view.py): wait a few of them.
SETTLE_MS = 2500


def show_view(page: Any) -> Any:
    """Show the view, in sight, and wait until the page uncovers it (its client has started)."""
    page.check("#view3d-toggle")
    page.locator("#view3d").scroll_into_view_if_needed()
    frame = page.frame_locator("#view3d")
    expect(frame.locator("canvas").first).to_be_visible(timeout=30_000)
    expect(page.locator("#view3d")).to_have_attribute("data-state", "shown", timeout=30_000)
    return frame


def notice_shown(page: Any) -> bool:
    """Whether viser's notice is on screen over the view: shown in the frame, not covered."""
    notice = page.frame_locator("#view3d").get_by_text(NOTICE)
    in_frame = any(notice.nth(i).is_visible() for i in range(notice.count()))
    return in_frame and page.locator("#view3d").get_attribute("data-state") != "starting"


def view_pixels(page: Any, name: str) -> np.ndarray:
    """A screenshot of the view's iframe (saved as name.png) as an RGB array."""
    path = SCREENSHOTS / f"{name}.png"
    view = page.locator("#view3d")
    view.scroll_into_view_if_needed()
    # an iframe out of sight draws nothing (Chromium pauses its frames): give it a few in sight
    page.wait_for_timeout(1000)
    view.screenshot(path=str(path))
    # without its edge rows: scrolled to below the plots, the frame can sit a fraction of a
    # pixel apart between two scrolls, and its border then blends into other rows
    return np.asarray(iio.imread(path))[3:-3, 3:-3, :3].astype(int)


def changed_fraction(a: np.ndarray, b: np.ndarray) -> float:
    """The share of pixels whose colour differs by more than 24 (of 255) in any channel."""
    return float((np.abs(a - b).max(axis=-1) > 24).mean())


def test_the_notice_stays_off_and_an_ended_run_leaves_the_idle_rig(
    page: Any, server: Service
) -> None:
    frame = show_view(page)
    page.wait_for_timeout(SETTLE_MS)
    # viser's client shows the notice as it starts; the view hides it as soon as it connects
    expect(frame.get_by_text(NOTICE)).to_have_count(0)
    idle = view_pixels(page, "view3d_idle_before_run")
    # a study point re-simulated is such a run: simulated faster than real time, then ended
    run = server.start_run(name="e2e view", object="gelatin-round", duration_s=20, rate_hz=100)
    assert server.wait_run(run["id"])["status"] == "completed"
    page.wait_for_timeout(SETTLE_MS)
    after = view_pixels(page, "view3d_idle_after_run")
    assert changed_fraction(idle, after) < 0.002, "the view still shows the ended run"
    expect(frame.get_by_text(NOTICE)).to_have_count(0)


def test_during_a_run_the_ring_and_the_surface_are_framed_at_1440_and_1024(
    page: Any, server: Service
) -> None:
    frame = show_view(page)
    page.wait_for_timeout(SETTLE_MS)
    idle = view_pixels(page, "view3d_idle")
    run = server.start_run(
        name="e2e view live", object="gelatin-round", duration_s=120, rate_hz=100, realtime=True
    )
    expect(page.locator("#st-run")).to_contain_text(f"#{run['id']}", timeout=30_000)
    page.wait_for_timeout(8000)  # a few surface updates (0.5 Hz) over an 8 s time axis
    for width, height in ((1440, 900), (1024, 768)):
        page.set_viewport_size({"width": width, "height": height})
        page.wait_for_timeout(SETTLE_MS)
        live = view_pixels(page, f"view3d_live_{width}x{height}")
        expect(frame.get_by_text(NOTICE)).to_have_count(0)
        if width == 1440:
            assert changed_fraction(idle, live) > 0.02, "the live run does not show"
    page.set_viewport_size({"width": 1440, "height": 900})
    server.stop_live()


def test_viser_s_notice_never_shows_over_the_view_after_a_reload(
    page: Any, server: Service
) -> None:
    """The trial's path: a reload with the view shown. At 1440x900 the view is below the live
    plots, so its frame loads out of sight, where viser's client keeps the notice (it applies
    the removal in a drawn frame) until the view is scrolled to."""
    page.set_viewport_size({"width": 1440, "height": 900})
    page.reload()
    page.wait_for_selector("body[data-ready='true']")
    page.check("#view3d-toggle")
    view = page.locator("#view3d")
    expect(view).to_have_attribute("data-state", "starting")
    samples: list[tuple[str | None, bool]] = []
    for _ in range(16):  # out of sight for 8 s: the notice is up in the frame, under the cover
        page.wait_for_timeout(500)
        samples.append((view.get_attribute("data-state"), notice_shown(page)))
    view.scroll_into_view_if_needed()
    page.wait_for_timeout(300)
    page.locator(".view3d").screenshot(path=str(SCREENSHOTS / "view3d_starting_cover.png"))
    for _ in range(30):  # in sight: the client removes the notice, then the page uncovers
        page.wait_for_timeout(250)
        samples.append((view.get_attribute("data-state"), notice_shown(page)))
    assert not any(shown for _, shown in samples), samples
    expect(view).to_have_attribute("data-state", "shown")
    expect(page.frame_locator("#view3d").get_by_text(NOTICE)).to_have_count(0)
    page.wait_for_timeout(1000)
    page.locator(".view3d").screenshot(path=str(SCREENSHOTS / "view3d_after_reload.png"))
