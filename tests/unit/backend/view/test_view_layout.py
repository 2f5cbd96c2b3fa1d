"""The ring view's layout: the camera frames everything in the square panel, no label overlaps
another in that view (with the longest texts), bellows are numbered 1..5 at their own angles,
and the colour range follows the run in readable steps."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from backend.view import layout as lay
from backend.view.colormap import MIN_RANGE_N, nice_range
from backend.view.geometry import BASE_RADIUS_M, bellow_angles_rad
from backend.view.scene import framing_points_m
from backend.view.spacetime import SurfaceLayout, surface_axes, time_axis, time_tick_s

PANEL_PX = 600.0


def all_labels(object_name: str, vmax_n: float, span_s: float) -> list[lay.Label]:
    """Every label with text (the time axis's unused ticks have none) for a time axis span."""
    layout = SurfaceLayout()
    labels = [*lay.ring_labels(object_name), *lay.legend_ticks(vmax_n), *surface_axes(layout)[1]]
    return [*labels, *(label for label in time_axis(layout, span_s)[1] if label.text)]


def test_the_camera_frames_every_point_and_fills_the_panel() -> None:
    points = framing_points_m(SurfaceLayout())
    look_at, distance = lay.frame_points(points, lay.PANEL_ASPECT)
    ndc, depth = lay.project(points, look_at, distance, lay.PANEL_ASPECT)
    assert (depth > 0).all()
    assert np.abs(ndc).max() == pytest.approx(lay.FILL, abs=1e-3)  # as close as it may be
    extent = ndc.max(axis=0) - ndc.min(axis=0)
    assert extent.min() > 1.4  # both ways the view spans most of the panel
    np.testing.assert_allclose(ndc.max(axis=0) + ndc.min(axis=0), 0.0, atol=1e-3)  # centred


@pytest.mark.parametrize("span_s", SurfaceLayout().spans_s)
@pytest.mark.parametrize(
    "object_name", ["gelatin-irregular", "calibration:123456", "idle · vented"]
)
@pytest.mark.parametrize("vmax_n", [0.05, 0.25, 2.5, 50.0])
def test_no_label_overlaps_another_in_the_framed_view(
    object_name: str, vmax_n: float, span_s: float
) -> None:
    labels = all_labels(object_name, vmax_n, span_s)
    look_at, distance = lay.frame_points(framing_points_m(SurfaceLayout()), lay.PANEL_ASPECT)
    boxes = lay.label_boxes_px(labels, look_at, distance, PANEL_PX)
    gap_px = 2.0
    for (i, a), (j, b) in itertools.combinations(enumerate(boxes), 2):
        apart = (
            a[2] + gap_px <= b[0] or b[2] + gap_px <= a[0]
            or a[3] + gap_px <= b[1] or b[3] + gap_px <= a[1]
        )  # fmt: skip
        assert apart, (labels[i].text, labels[j].text, a.round(1), b.round(1))
    assert (boxes[:, [0, 1]] >= 0).all() and (boxes[:, [2, 3]] <= PANEL_PX).all()
    heights = boxes[:, 3] - boxes[:, 1]
    assert heights.min() > 9.0  # readable at 600 px


def test_bellows_are_numbered_one_to_five_at_their_angles() -> None:
    labels = {label.name: label for label in lay.ring_labels("balloon")}
    for i, angle in enumerate(bellow_angles_rad()):
        label = labels[f"bellow/{i}"]
        assert label.text == str(i + 1)
        x, y, _ = np.subtract(label.position_m, lay.RING_CENTRE_M)
        assert math.atan2(y, x) % (2 * math.pi) == pytest.approx(angle)
        assert math.hypot(x, y) > BASE_RADIUS_M  # outside the ring, clear of the bellows
    assert labels["object"].text == "balloon"
    ticks = [t for t in surface_axes(SurfaceLayout())[1] if t.name.startswith("surface/bellow/")]
    assert [t.text for t in ticks] == ["1", "2", "3", "4", "5", "1"]  # the seam is bellow 1


def test_time_and_height_axes_have_ticks() -> None:
    layout = SurfaceLayout()
    segments, labels = surface_axes(layout)
    texts = [label.text for label in labels]
    assert {"0", "10", "20", "30", "x (mm)", "bellow"} <= set(texts)
    assert segments.shape[1:] == (2, 3) and np.isfinite(segments).all()
    expected = {
        5.0: ["now", "−1 s", "−2 s", "−3 s", "−4 s", "−5 s"],
        10.0: ["now", "−2 s", "−4 s", "−6 s", "−8 s", "−10 s"],
        20.0: ["now", "−5 s", "−10 s", "−15 s", "−20 s", ""],
        30.0: ["now", "−10 s", "−20 s", "−30 s", "", ""],
    }
    assert layout.spans_s == pytest.approx(tuple(expected))
    for span, ticks in expected.items():
        segments, labels = time_axis(layout, span)
        assert [label.text for label in labels] == ticks
        # "now" at the front edge, the span's end at the back edge; unused ticks there too
        ys = segments[:, 0, 1]
        assert ys[0] == pytest.approx(layout.origin_m[1])
        assert ys.max() == pytest.approx(layout.origin_m[1] + layout.depth_m)
        assert (np.diff(ys) >= -1e-12).all() and segments.shape == (6, 2, 3)
        assert time_tick_s(span) * (len([t for t in ticks if t]) - 1) == pytest.approx(span)


def test_the_time_axis_covers_the_data() -> None:
    layout = SurfaceLayout()
    assert layout.span_for(0.0) == layout.span_for(5.0) == 5.0
    assert layout.span_for(5.01) == 10.0 and layout.span_for(19.0) == 20.0
    assert layout.span_for(29.9) == layout.span_for(300.0) == 30.0


def test_the_colour_range_follows_the_run_in_readable_steps() -> None:
    assert nice_range(0.0) == nice_range(0.01) == MIN_RANGE_N
    cases = ((0.19, 0.2), (0.21, 0.25), (0.3, 0.3), (0.627, 0.8), (1.1, 1.2), (1.2, 1.2), (7, 8))
    for peak, top in cases:
        assert nice_range(peak) == pytest.approx(top)
    peaks = np.geomspace(0.05, 20.0, 300)
    tops = np.array([nice_range(p) for p in peaks])
    # the widest gap between steps is 3 -> 4 and 6 -> 8: at most a third of the scale unused
    assert (tops >= peaks * (1 - 1e-12)).all() and (tops <= 4 / 3 * peaks * (1 + 1e-9)).all()
    assert (np.diff(tops) >= 0).all()
    ticks = [label.text for label in lay.legend_ticks(0.25)]
    assert ticks == ["0", "0.125", "0.25", "force (N)"]
