"""The space-time surface of a run (bellow angle × time, height = displacement, colour = force).

Like the paper's Figure 7: a sliding window of the last `window_s` seconds of the pushed samples,
downsampled to `history_hz`, interpolated periodically in angle between the five bellows. The
mesh topology is fixed (n_rows × n_cols vertices), so the view only reassigns vertex positions;
rows not filled yet collapse onto the oldest one (zero-area strips).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.view.geometry import N_BELLOWS, FloatArray, periodic_weights


@dataclass(frozen=True)
class SurfaceLayout:
    """Where the surface sits in the ring frame (m) and how it is sampled.

    x spans the angle 0..2π over width_m, y spans the window (oldest at origin, newest at
    origin + depth_m), z = height_per_m · displacement.
    """

    window_s: float = 30.0
    history_hz: float = 10.0
    cols_per_bellow: int = 8
    origin_m: tuple[float, float, float] = (0.06, -0.06, 0.0)
    width_m: float = 0.08
    depth_m: float = 0.12
    height_per_m: float = 1.0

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
        """Rows of the window: one per history sample."""
        return round(self.window_s * self.history_hz)

    @property
    def n_cols(self) -> int:
        """Angular columns from 0 to 2π inclusive (the seam column is duplicated)."""
        return self.cols_per_bellow * N_BELLOWS + 1

    @property
    def col_angles_rad(self) -> FloatArray:
        return np.linspace(0.0, 2.0 * math.pi, self.n_cols)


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


def surface_geometry(
    layout: SurfaceLayout, t_s: ArrayLike, disp_m: ArrayLike, force_n: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Vertices (n_rows·n_cols, 3) (m) and the force at each vertex (N) for the history rows.

    Row k is the k-th of the last n_rows history rows, oldest first (the oldest repeated in front
    when fewer), placed at y = origin + depth·(1 + (t_k − t_newest)/window), clipped to the window.
    Height and force are interpolated periodically between the bellows (periodic_weights).
    """
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        raise ValueError("surface_geometry needs at least one history row")
    rows = _pad_to_window(layout.n_rows, t, np.asarray(disp_m), np.asarray(force_n))
    t_rows, disp_rows, force_rows = rows
    W = periodic_weights(N_BELLOWS, layout.col_angles_rad)
    height = disp_rows @ W.T
    force = np.maximum(force_rows @ W.T, 0.0)
    age = np.clip((t_rows - t[-1]) / layout.window_s, -1.0, 0.0)
    x0, y0, z0 = layout.origin_m
    x = x0 + layout.width_m * layout.col_angles_rad / (2.0 * math.pi)
    y = y0 + layout.depth_m * (1.0 + age)
    grid_x, grid_y = np.meshgrid(x, y)
    vertices = np.stack([grid_x, grid_y, z0 + layout.height_per_m * height], axis=-1)
    return vertices.reshape(-1, 3), force.ravel()


def _pad_to_window(
    n_rows: int, t: FloatArray, disp: FloatArray, force: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The last n_rows rows, oldest first, repeating the oldest row in front when fewer."""
    t, disp, force = t[-n_rows:], disp[-n_rows:], force[-n_rows:]
    missing = n_rows - t.size
    if missing > 0:
        t = np.concatenate([np.full(missing, t[0]), t])
        disp = np.concatenate([np.repeat(disp[:1], missing, axis=0), disp])
        force = np.concatenate([np.repeat(force[:1], missing, axis=0), force])
    return t, disp, force
