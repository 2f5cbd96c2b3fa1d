"""A perceptual colour map for forces: viridis, as 17 anchors interpolated linearly.

The anchors are matplotlib's viridis at 17 evenly spaced points of its 256-entry table (the same
table trimesh ships); linear interpolation between them stays within 6/255 of the full table, far
below what the eye sees, and needs no plotting library at run time.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: viridis(s) for s = 0, 1/16, …, 1 (RGB in [0, 1]): dark blue → green → yellow, lightness rising.
VIRIDIS_ANCHORS = np.array(
    [
        (0.2670, 0.0049, 0.3294),
        (0.2823, 0.0950, 0.4173),
        (0.2788, 0.1755, 0.4834),
        (0.2590, 0.2515, 0.5247),
        (0.2297, 0.3224, 0.5457),
        (0.1994, 0.3876, 0.5546),
        (0.1727, 0.4488, 0.5579),
        (0.1490, 0.5081, 0.5573),
        (0.1276, 0.5669, 0.5506),
        (0.1201, 0.6222, 0.5349),
        (0.1539, 0.6802, 0.5042),
        (0.2394, 0.7356, 0.4557),
        (0.3607, 0.7860, 0.3878),
        (0.5063, 0.8288, 0.3004),
        (0.6681, 0.8620, 0.1963),
        (0.8353, 0.8860, 0.1026),
        (0.9932, 0.9062, 0.1439),
    ]
)
_ANCHOR_S = np.linspace(0.0, 1.0, VIRIDIS_ANCHORS.shape[0])


def viridis_rgb(value: ArrayLike, vmax: float, vmin: float = 0.0) -> NDArray[np.uint8]:
    """RGB (uint8, shape value.shape + (3,)) of viridis((value − vmin)/(vmax − vmin)).

    Values outside [vmin, vmax] take the end colours, NaN takes the low end; vmax > vmin.
    """
    if not vmax > vmin:
        raise ValueError(f"vmax must be > vmin, got vmin {vmin}, vmax {vmax}")
    v = np.asarray(value, dtype=float)
    s = np.clip(np.nan_to_num((v - vmin) / (vmax - vmin), nan=0.0), 0.0, 1.0)
    rgb = np.stack([np.interp(s, _ANCHOR_S, VIRIDIS_ANCHORS[:, k]) for k in range(3)], axis=-1)
    return np.round(rgb * 255.0).astype(np.uint8)


#: The force colour range never shrinks below this (N): sensor noise is a few mN.
MIN_RANGE_N = 0.05
#: Tops of the colour range, × 10^k: at most a third above the peak (1, 2, 2.5, 5 drew 0-2 N
#: for peaks of 1.1 N, half the scale unused), each halving to a readable middle tick.
_NICE = (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)


def nice_range(peak_n: float) -> float:
    """The top of the force colour range (N) for a run whose largest force so far is peak_n:
    the smallest _NICE × 10^k at or above it, and at least MIN_RANGE_N, so the scale follows
    the run (a run with admittance on spans its colours too) in readable steps."""
    peak = max(float(peak_n), MIN_RANGE_N) if np.isfinite(peak_n) else MIN_RANGE_N
    decade = 10.0 ** np.floor(np.log10(peak))
    for step in _NICE:
        if step * decade >= peak * (1 - 1e-12):
            return float(step * decade)
    return float(10.0 * decade)  # pragma: no cover - _NICE ends at 10
