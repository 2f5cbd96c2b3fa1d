"""A block's share of a run's threshold-free metrics, kept with the block as it is written.

The metrics of controller/evaluation/metrics.py integrate the piecewise-linear interpolant of the
samples. Over a block's own segments (sample i to i + 1 inside the block) these are sums, so a run's
totals are the blocks' sums plus the segments that join consecutive blocks (from each block's
last sample to the next one's first, both kept here). Per bellow:

    force_int   Σ Δt (a + b)/2              ∫ F dt
    force_sq    Σ Δt (a² + ab + b²)/3       ∫ F² dt        (same for e_d = disp − x_d and
    err_d_sq, err_r_sq                                      e_r = disp − x_r, in m² s)
    force_max, err_d_max, err_r_max         max F, max |e_d|, max |e_r| over the block's samples

and per block: the largest bellow-averaged force (the default threshold's peak), whether every
value is finite and t_s strictly increases, and the first and last sample's t_s, F, e_d, e_r.
The sums use controller.evaluation.metrics' own segment integrals, so no formula is written twice.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from backend.storage.layout import N_BELLOWS
from controller.evaluation.metrics import _integral, _integral_sq

FloatArray = NDArray[np.float64]

_PER_BELLOW: Final = (
    "force_int",
    "force_sq",
    "err_d_sq",
    "err_r_sq",
    "force_max",
    "err_d_max",
    "err_r_max",
)
#: The signals a summary is made of, in `summarise`'s argument order.
SUMMARY_SIGNALS: Final = ("t_s", "force_n", "ref_m", "admit_ref_m", "disp_m")
_EDGE: Final = 1 + 3 * N_BELLOWS  # t_s, F, e_d, e_r of one sample
_SIZE: Final = len(_PER_BELLOW) * N_BELLOWS + 3 + 2 * _EDGE


@dataclass(frozen=True)
class BlockSummary:
    """The sums of one block (arrays (5,) per bellow; edges: t_s, F (5), e_d (5), e_r (5))."""

    sums: dict[str, FloatArray]
    mean_force_max: float
    valid: bool  # every value finite and t_s strictly increasing inside the block
    first: FloatArray
    last: FloatArray

    def to_bytes(self) -> bytes:
        parts = [self.sums[name] for name in _PER_BELLOW]
        head = [self.mean_force_max, float(self.valid), 0.0]
        return np.concatenate([*parts, head, self.first, self.last]).astype("<f8").tobytes()

    @classmethod
    def from_bytes(cls, blob: bytes) -> BlockSummary:
        v = np.frombuffer(blob, "<f8")
        if v.size != _SIZE:
            raise ValueError(f"block summary of {v.size} values, expected {_SIZE}")
        n = len(_PER_BELLOW) * N_BELLOWS
        sums = {name: v[i * N_BELLOWS : (i + 1) * N_BELLOWS] for i, name in enumerate(_PER_BELLOW)}
        return cls(sums, float(v[n]), bool(v[n + 1]), v[n + 3 : n + 3 + _EDGE], v[n + 3 + _EDGE :])


def edge(t_s: float, force: FloatArray, err_d: FloatArray, err_r: FloatArray) -> FloatArray:
    """One sample's edge vector: t_s, F (5), e_d (5), e_r (5)."""
    return np.concatenate([[t_s], force, err_d, err_r])


def segment_sums(
    dt: FloatArray, force: FloatArray, err_d: FloatArray, err_r: FloatArray
) -> dict[str, FloatArray]:
    """The integrals over the segments between consecutive rows (each (n, 5)) of lengths dt
    (n − 1,) (s); a segment of dt = 0 adds nothing."""
    return {
        "force_int": _integral(force, dt),
        "force_sq": _integral_sq(force, dt),
        "err_d_sq": _integral_sq(err_d, dt),
        "err_r_sq": _integral_sq(err_r, dt),
    }


def summarise(
    t_s: FloatArray, force: FloatArray, ref_m: FloatArray, admit_ref_m: FloatArray, disp: FloatArray
) -> BlockSummary:
    """The summary of a block's samples (t_s (n,), the others (n, 5), as stored). A full block's
    is stored with it; one still being filled is summarised when read."""
    err_d, err_r = disp - ref_m, disp - admit_ref_m
    sums = segment_sums(np.diff(t_s), force, err_d, err_r)
    sums["force_max"] = force.max(axis=0)
    sums["err_d_max"] = np.abs(err_d).max(axis=0)
    sums["err_r_max"] = np.abs(err_r).max(axis=0)
    finite = all(np.isfinite(a).all() for a in (t_s, force, ref_m, admit_ref_m, disp))
    increasing = bool((np.diff(t_s) > 0).all())
    return BlockSummary(
        sums=sums,
        mean_force_max=float(force.mean(axis=1).max()),
        valid=finite and increasing,
        first=edge(t_s[0], force[0], err_d[0], err_r[0]),
        last=edge(t_s[-1], force[-1], err_d[-1], err_r[-1]),
    )
