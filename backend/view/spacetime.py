"""The space-time surface of a run (bellow angle × time, height = displacement, colour = force).

Like the paper's Fig. 7: a sliding window of the last `window_s` seconds of the pushed samples,
kept at `history_hz` rows a second (of run time), interpolated periodically in angle between
the five bellows. Across (x) is the angle 0..2π, bellow 1 at both edges; from the front edge
(y = origin, now) to the back (y = origin + depth, span_s ago) is time; height (z) is the
displacement. The time axis covers the data: its span is the shortest of window_s · (1/6, 1/3,
2/3, 1) that holds the rows there are (5, 10, 20, 30 s for a 30 s window), so early in a run
the surface fills the base instead of being a strip at its front edge. Only the rows there are
are drawn (no padding, no collapsed strips), each at its own time, so a run simulated faster
than real time shows the same surface, without gaps. `surface_axes` gives the fixed axes
(angle, height) and `time_axis` the time axis of a span, its ticks and their labels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.view.geometry import N_BELLOWS, FloatArray, periodic_weights
from backend.view.layout import TICK_FONT_M, TITLE_FONT_M, Label

#: The travel a height axis covers (m): one bellow may close the lumen.
TRAVEL_M = 31.2e-3
#: The time axis spans these fractions of the window, the shortest that holds the data.
SPAN_FRACTIONS = (1 / 6, 1 / 3, 2 / 3, 1.0)
#: At most this many time ticks (now included) on any span.
MAX_TIME_TICKS = 6
Segment = tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class SurfaceLayout:
    """Where the surface sits in the world (m) and how it is sampled.

    x spans the angle 0..2π over width_m from origin; y spans the time axis from origin (now)
    to origin + depth_m (span_s ago, at most window_s); z = origin + height_per_m · displacement.
    """

    window_s: float = 30.0
    history_hz: float = 4.0
    cols_per_bellow: int = 8
    origin_m: tuple[float, float, float] = (-0.058, -0.07, 0.0)
    width_m: float = 0.116
    depth_m: float = 0.052
    height_per_m: float = 1.1

    def __post_init__(self) -> None:
        for name in ("window_s", "history_hz", "width_m", "depth_m", "height_per_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.cols_per_bellow < 1:
            raise ValueError(f"cols_per_bellow must be >= 1, got {self.cols_per_bellow}")
        if self.n_rows < 2:
            raise ValueError("window_s · history_hz must give at least 2 rows")

    @property
    def n_rows(self) -> int:
        """Rows of a full window: one per history interval, and the one a window ago."""
        return round(self.window_s * self.history_hz) + 1

    @property
    def n_cols(self) -> int:
        """Angular columns from 0 to 2π inclusive (the seam column is duplicated)."""
        return self.cols_per_bellow * N_BELLOWS + 1

    @property
    def col_angles_rad(self) -> FloatArray:
        return np.linspace(0.0, 2.0 * math.pi, self.n_cols)

    def x_of_angle(self, angle_rad: float) -> float:
        return self.origin_m[0] + self.width_m * angle_rad / (2.0 * math.pi)

    def y_of_age(self, age_s: float, span_s: float) -> float:
        return self.origin_m[1] + self.depth_m * age_s / span_s

    @property
    def spans_s(self) -> tuple[float, ...]:
        """The spans the time axis may take (s), shortest first, the last the whole window."""
        return tuple(self.window_s * f for f in SPAN_FRACTIONS)

    def span_for(self, age_s: float) -> float:
        """The time axis's span (s) for rows reaching age_s back: the shortest that holds them."""
        for span in self.spans_s:
            if age_s <= span * (1 + 1e-9):
                return span
        return self.window_s

    def z_of_disp(self, disp_m: float) -> float:
        return self.origin_m[2] + self.height_per_m * disp_m


class SampleHistory:
    """A fixed-capacity ring buffer of (t, disp, force) that keeps at most one row per interval.

    offer() is O(1) and allocation-free; not thread-safe on its own (the view holds a lock).
    """

    def __init__(self, capacity: int, min_interval_s: float) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.min_interval_s = min_interval_s
        self._t = np.zeros(capacity)
        self._disp = np.zeros((capacity, N_BELLOWS))
        self._force = np.zeros((capacity, N_BELLOWS))
        #: Bumped by every change (kept row or clear), never reset: readers compare it.
        self.version = 0
        self.clear()

    def clear(self) -> None:
        self._next = 0
        self._count = 0
        self._last_t = -math.inf
        self.version += 1

    def __len__(self) -> int:
        return self._count

    def offer(self, t_s: float, disp_m: ArrayLike, force_n: ArrayLike) -> bool:
        """Keep the row if min_interval_s has passed since the last kept one; True if kept.

        A time earlier than the last kept row means a restarted clock: the history starts over.
        """
        if t_s < self._last_t:
            self.clear()
        # 1 ns of slack: rows exactly one interval apart must not be lost to rounding of t.
        if t_s - self._last_t < self.min_interval_s - 1e-9:
            return False
        k = self._next
        self._t[k] = t_s
        self._disp[k] = disp_m
        self._force[k] = force_n
        self._next = (k + 1) % self.capacity
        self._count = min(self._count + 1, self.capacity)
        self._last_t = t_s
        self.version += 1
        return True

    def snapshot(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Copies of t (n,), disp (n, 5), force (n, 5), oldest first."""
        order = (self._next - self._count + np.arange(self._count)) % self.capacity
        return self._t[order], self._disp[order], self._force[order]


def surface_faces(n_rows: int, n_cols: int) -> NDArray[np.uint32]:
    """Two triangles per grid cell of a row-major (n_rows, n_cols) vertex grid, (F, 3)."""
    r, c = np.meshgrid(np.arange(n_rows - 1), np.arange(n_cols - 1), indexing="ij")
    a = (r * n_cols + c).ravel()
    b, d = a + 1, a + n_cols
    return np.concatenate([np.stack([a, b, d + 1], 1), np.stack([a, d + 1, d], 1)]).astype(
        np.uint32
    )


def data_span_s(layout: SurfaceLayout, t_s: ArrayLike) -> float:
    """The time axis's span (s) for the history times t_s (oldest first): span_for their age
    (the whole window for rows older than it)."""
    t = np.asarray(t_s, dtype=float)
    return layout.span_for(float(t[-1] - t[0]) if t.size else 0.0)


def surface_geometry(
    layout: SurfaceLayout,
    t_s: ArrayLike,
    disp_m: ArrayLike,
    force_n: ArrayLike,
    span_s: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Vertices (rows·n_cols, 3) (m) and the force at each vertex (N) of the history rows
    within the window (oldest first; the newest always): row k at y = origin + depth·age_k /
    span, age_k = t_newest − t_k, span the time axis's (data_span_s by default). Height and
    force are interpolated periodically between the bellows (periodic_weights); a negative
    force reads as none."""
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        raise ValueError("surface_geometry needs at least one history row")
    keep = t >= t[-1] - layout.window_s * (1 + 1e-9)
    span = data_span_s(layout, t[keep]) if span_s is None else span_s
    disp_rows = np.asarray(disp_m, dtype=float)[keep]
    force_rows = np.asarray(force_n, dtype=float)[keep]
    W = periodic_weights(N_BELLOWS, layout.col_angles_rad)
    height = disp_rows @ W.T
    force = np.maximum(force_rows @ W.T, 0.0)
    x0, y0, z0 = layout.origin_m
    x = x0 + layout.width_m * layout.col_angles_rad / (2.0 * math.pi)
    y = y0 + layout.depth_m * (t[-1] - t[keep]) / span
    grid_x, grid_y = np.meshgrid(x, y)
    vertices = np.stack([grid_x, grid_y, z0 + layout.height_per_m * height], axis=-1)
    return vertices.reshape(-1, 3), force.ravel()


def front_wall(layout: SurfaceLayout, vertices_m: FloatArray) -> FloatArray:
    """The surface's front wall: its newest row (the front edge) and the same row down on the
    base (z = origin), vertices (2·n_cols, 3) (m), a grid of surface_faces(2, n_cols). A surface
    lifted by the displacement then reads as a solid standing on its base (the "now" line)
    rather than floating over an empty strip of the time axis. The wall is no measurement:
    the scene draws it in one neutral colour."""
    top = vertices_m[-layout.n_cols :]
    base = top.copy()
    base[:, 2] = layout.origin_m[2]
    return np.vstack([top, base])


def surface_axes(layout: SurfaceLayout) -> tuple[FloatArray, list[Label]]:
    """The surface's fixed axes: line segments (S, 2, 3) (m) and labels. Bellow numbers 1..5
    (and 1 again at 2π) along the front edge, with faint lines on the base at each bellow; the
    height axis (0..30 mm) at the back-left corner. The time axis moves: time_axis."""
    segments: list[Segment] = []
    angle = _angle_axis(layout, segments)
    height = _height_axis(layout, segments)
    return np.array(segments, dtype=float), [*angle, *height]


def _angle_axis(lay: SurfaceLayout, segments: list[Segment]) -> list[Label]:
    _, y0, z0 = lay.origin_m
    y1 = y0 + lay.depth_m
    labels = []
    for k in range(N_BELLOWS + 1):
        x = lay.x_of_angle(2.0 * math.pi * k / N_BELLOWS)
        segments.append(((x, y0, z0), (x, y1, z0)))
        labels.append(Label(f"surface/bellow/{k}", str(k % N_BELLOWS + 1), (x, y0 - 0.007, z0)))
    middle = lay.x_of_angle(math.pi)
    labels.append(Label("surface/bellow_title", "bellow", (middle, y0 - 0.017, z0), TITLE_FONT_M))
    return labels


def time_tick_s(span_s: float) -> float:
    """The time axis's tick step (s): the smallest of 1, 2, 5 × 10^k giving at most
    MAX_TIME_TICKS ticks (now included) over span_s."""
    least = span_s / (MAX_TIME_TICKS - 1)
    decade = 10.0 ** math.floor(math.log10(least))
    for step in (1.0, 2.0, 5.0, 10.0):
        if step * decade >= least * (1 - 1e-9):
            return step * decade
    return 10.0 * decade  # pragma: no cover - the steps end at 10


def time_axis(lay: SurfaceLayout, span_s: float) -> tuple[FloatArray, list[Label]]:
    """The time axis of a span (s): a line across the base at each tick, from "now" at the
    front edge back to span_s ago, each labelled at the right edge. Always MAX_TIME_TICKS
    segments and labels (surface/time/k), the ones past the span at its back edge with empty
    text, so the scene keeps its nodes and only moves them."""
    x0, _, z0 = lay.origin_m
    x1 = x0 + lay.width_m
    step = time_tick_s(span_s)
    segments: list[Segment] = []
    labels = []
    for k in range(MAX_TIME_TICKS):
        age = k * step
        shown = age <= span_s * (1 + 1e-9)
        y = lay.y_of_age(min(age, span_s), span_s)
        segments.append(((x0, y, z0), (x1, y, z0)))
        text = ("now" if k == 0 else f"−{age:g} s") if shown else ""
        position = (x1 + 0.004, y, z0)
        labels.append(Label(f"surface/time/{k}", text, position, TICK_FONT_M, "center-left"))
    return np.array(segments, dtype=float), labels


def _height_axis(lay: SurfaceLayout, segments: list[Segment]) -> list[Label]:
    x0, y0, z0 = lay.origin_m
    y1 = y0 + lay.depth_m
    z_top = lay.z_of_disp(TRAVEL_M)
    segments.append(((x0, y1, z0), (x0, y1, z_top)))
    labels = []
    for mm in range(0, int(TRAVEL_M * 1e3) + 1, 10):
        z = lay.z_of_disp(mm * 1e-3)
        segments.append(((x0 - 0.002, y1, z), (x0, y1, z)))
        position = (x0 - 0.004, y1, z)
        labels.append(Label(f"surface/height/{mm}", str(mm), position, TICK_FONT_M, "center-right"))
    top = (x0, y1, z_top + 0.011)
    labels.append(Label("surface/height_title", "x (mm)", top, TITLE_FONT_M))
    return labels
