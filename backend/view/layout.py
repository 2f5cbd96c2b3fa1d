"""Where everything of the ring view sits (world metres, z up) and the camera that frames it.

The panel on the dashboard is square. Its upper half holds the ring (seen from the front and
above) with the force colour bar beside it; its lower half the space-time surface, like the
paper's Fig. 7: bellow (angle) across, time from the front edge (now) to the back (-window),
displacement as height, force as colour, each axis with ticks. Labels have a size in the
scene (not on the screen), so their layout scales with the view and `label_boxes_px` can check
that none overlaps another in the framed view (tests/unit/backend/view/test_view_layout.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from backend.view.geometry import BASE_RADIUS_M, N_BELLOWS, bellow_angles_rad

FloatArray = NDArray[np.float64]

#: Where the ring's centre (the lumen's axis) sits in the world (m): behind the surface (+y),
#: so it is seen above it, clear of the surface's height axis, and right of the colour bar.
RING_CENTRE_M = (0.010, 0.05, 0.0)
#: Bellow numbers sit this far out from the bellow bases (m).
BELLOW_LABEL_GAP_M = 0.008
#: The force colour bar: x from..to, y from..to (m), left of the ring at its height.
LEGEND_X_M = (-0.062, -0.056)
LEGEND_Y_M = (0.022, 0.068)
LEGEND_STEPS = 16
#: Font heights in the scene (m): tick labels and titles.
TICK_FONT_M = 0.0046
TITLE_FONT_M = 0.0052
#: The camera: its elevation above the horizon, looking along +y; vertical field of view.
CAMERA_ELEVATION_RAD = math.radians(56.0)
CAMERA_FOV_RAD = math.radians(20.0)
#: How much of the panel (each half-extent, in normalised device coordinates) the view fills.
FILL = 0.92
#: The panel's width over its height: square, less viser's panel strip at its right edge.
PANEL_ASPECT = 0.93


@dataclass(frozen=True)
class Label:
    """A text in the scene: name (under /labels), text, position (m), font height (m), anchor."""

    name: str
    text: str
    position_m: tuple[float, float, float]
    font_m: float = TICK_FONT_M
    anchor: str = "center-center"


def ring_point_m(radius_m: float, angle_rad: float, z_m: float = 0.0) -> tuple[float, float, float]:
    """A point at radius_m along the ray at angle_rad from the ring's centre (world, m)."""
    cx, cy, cz = RING_CENTRE_M
    return (cx + radius_m * math.cos(angle_rad), cy + radius_m * math.sin(angle_rad), cz + z_m)


def ring_labels(object_name: str) -> list[Label]:
    """Bellows numbered 1..5 (bellow i at angle 2πi/5, as the rest of the page numbers them),
    and the object's name above the ring."""
    radius = BASE_RADIUS_M + BELLOW_LABEL_GAP_M
    labels = [
        Label(f"bellow/{i}", str(i + 1), ring_point_m(radius, float(a)), TITLE_FONT_M)
        for i, a in enumerate(bellow_angles_rad(N_BELLOWS))
    ]
    top = ring_point_m(radius + 0.011, math.pi / 2)
    labels.append(Label("object", object_name, top, TITLE_FONT_M))
    return labels


def legend_ticks(vmax_n: float) -> list[Label]:
    """The colour bar's ticks (0, half, top of the range, in N) and its title."""
    x = LEGEND_X_M[1] + 0.003
    y0, y1 = LEGEND_Y_M
    ticks = [
        Label(
            f"legend/tick/{k}",
            f"{vmax_n * k / 2:.3g}",
            (x, y0 + (y1 - y0) * k / 2, 0.0),
            anchor="center-left",
        )
        for k in range(3)
    ]
    title = Label("legend/title", "force (N)", (sum(LEGEND_X_M) / 2, y1 + 0.014, 0.0), TITLE_FONT_M)
    return [*ticks, title]


def legend_cells_m() -> tuple[FloatArray, float]:
    """Centres (LEGEND_STEPS, 3) of the colour bar's cells, bottom (0 N) first, and their
    height (m); cell k shows the colour of (k + ½)/LEGEND_STEPS of the range."""
    y0, y1 = LEGEND_Y_M
    height = (y1 - y0) / LEGEND_STEPS
    y = y0 + height * (np.arange(LEGEND_STEPS) + 0.5)
    x = np.full(LEGEND_STEPS, sum(LEGEND_X_M) / 2)
    return np.stack([x, y, np.zeros(LEGEND_STEPS)], axis=1), height


def camera_direction() -> FloatArray:
    """Unit vector from the look-at point to the camera: in front (−y) and above."""
    e = CAMERA_ELEVATION_RAD
    return np.array([0.0, -math.cos(e), math.sin(e)])


def project(
    points_m: FloatArray, look_at_m: FloatArray, distance_m: float, aspect: float = 1.0
) -> tuple[FloatArray, FloatArray]:
    """Normalised device coordinates (N, 2) in [−1, 1] of points seen by the camera at
    look_at + distance·camera_direction(), and their depth along the view (N,) (m)."""
    back = camera_direction()
    right = np.array([1.0, 0.0, 0.0])
    up = np.cross(back, right)
    rel = np.asarray(points_m, dtype=float) - (look_at_m + distance_m * back)
    depth = -(rel @ back)
    f = 1.0 / math.tan(CAMERA_FOV_RAD / 2)
    ndc = np.stack([f / aspect * (rel @ right) / depth, f * (rel @ up) / depth], axis=1)
    return ndc, depth


def frame_points(points_m: FloatArray, aspect: float = 1.0) -> tuple[FloatArray, float]:
    """(look_at (3,), distance) of the camera that frames the points: the look-at point moved
    (a few rounds) until the projected extents are centred in the panel, then the closest
    distance that keeps every point inside ±FILL (perspective enlarges what is near, so the
    middle of the box is not the middle of the picture)."""
    look_at = 0.5 * (points_m.min(axis=0) + points_m.max(axis=0))
    back = camera_direction()
    right = np.array([1.0, 0.0, 0.0])
    up = np.cross(back, right)
    t = math.tan(CAMERA_FOV_RAD / 2)
    for _ in range(12):
        distance = fit_distance(points_m, look_at, aspect)
        ndc, _ = project(points_m, look_at, distance, aspect)
        centre = 0.5 * (ndc.min(axis=0) + ndc.max(axis=0))
        look_at = look_at + distance * t * (centre[0] * aspect * right + centre[1] * up)
    return look_at, fit_distance(points_m, look_at, aspect)


def fit_distance(points_m: FloatArray, look_at_m: FloatArray, aspect: float = 1.0) -> float:
    """The camera distance (m) at which every point falls inside ±FILL of the panel: the
    smallest such distance, by bisection (projected extents shrink as the camera backs off)."""
    lo, hi = 0.01, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        ndc, depth = project(points_m, look_at_m, mid, aspect)
        inside = bool((depth > 0).all() and (np.abs(ndc) <= FILL).all())
        lo, hi = (lo, mid) if inside else (mid, hi)
    return hi


def label_boxes_px(
    labels: list[Label], look_at_m: FloatArray, distance_m: float, panel_px: float
) -> FloatArray:
    """Screen rectangles (N, 4: x0, y0, x1, y1 in px) of labels in a square panel of panel_px,
    estimating a glyph as 0.6 of the font height wide (system sans-serif digits and letters)."""
    positions = np.array([label.position_m for label in labels])
    ndc, depth = project(positions, look_at_m, distance_m)
    px_per_ndc = panel_px / 2
    f = 1.0 / math.tan(CAMERA_FOV_RAD / 2)
    boxes = []
    for label, (x, y), d in zip(labels, ndc, depth, strict=True):
        h = label.font_m * f / d * px_per_ndc
        w = 0.6 * h * len(label.text)
        cx, cy = (x + 1) * px_per_ndc, (1 - y) * px_per_ndc
        left = (
            cx
            if label.anchor == "center-left"
            else cx - w
            if label.anchor == "center-right"
            else cx - w / 2
        )
        boxes.append((left, cy - h / 2, left + w, cy + h / 2))
    return np.array(boxes)
