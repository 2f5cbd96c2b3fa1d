"""What one stored sample step is: the packed batch's columns, and each signal's precision.

A packed batch (k, BATCH_COLUMNS) holds t_s, then each SAMPLE_FIELDS name for bellows 0..4
(field-major), as the worker sends it. The store keeps one signal per blob: `t_s` (k, 1) and each
field (k, 5).

Precision (what `codec` guarantees per signal). A reading that lies on a decimal grid
q = 10^e that the signal's `exact_exponents` lists (tried coarse to fine; the simulated rig
quantises displacement to 10 µm, force to 1 mN and pressure to 100 Pa) is stored as that decimal
number itself, k · 10^e, read back as the float64 nearest to it: within one ulp of the rig's own
float (k × lsb, which may be an ulp off), and printed as the short decimal it is. t_s = step · dt
(the loop's clock) is stored bit for bit. Any other finite value is rounded to the signal's floor
grid, so |stored − value| <= tolerance = 10^floor / 2 (plus the float rounding of the decimal,
|value| · 2⁻⁵²). The floors sit at 1 % or less of the finest sensor resolution we know of (the
serial rig's counts: about 1 µm, 0.2 mN, 10 Pa, and 10 Pa per command count), so every reading a
sensor can distinguish stays distinct and its device count is recovered exactly; the computed
signals (references, the velocity estimate, the commanded pressure) get the same margin against
what the loop can act on. Non-finite values and values beyond the grid's integer range are
stored as raw float64.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from loop.closed_loop import SAMPLE_FIELDS

N_BELLOWS: Final = 5
#: Steps a block row holds at most (10 s at 100 Hz; see backend/storage/blocks.py).
BLOCK_STEPS: Final = 1024
#: The stored signals, one blob each per block: t_s, then every SAMPLE_FIELDS name.
SIGNALS: Final = ("t_s", *SAMPLE_FIELDS)
#: Columns of a packed batch: t_s, then each SAMPLE_FIELDS name for bellows 0..4 (field-major).
BATCH_COLUMNS: Final = 1 + len(SAMPLE_FIELDS) * N_BELLOWS


def signal_columns(name: str) -> slice:
    """The columns of signal `name` in a packed batch (t_s: one column, a field: five)."""
    if name == "t_s":
        return slice(0, 1)
    i = SAMPLE_FIELDS.index(name)
    return slice(1 + i * N_BELLOWS, 1 + (i + 1) * N_BELLOWS)


def quantum(exponent: int) -> float:
    """10^exponent as the float a decimal literal denotes (what a rig's `lsb = 1e-3` holds)."""
    return float(f"1e{exponent}")


@dataclass(frozen=True)
class Precision:
    """Decimal grids 10^e tried for exact storage (coarse to fine), then the floor grid."""

    unit: str
    floor_exponent: int
    exact_exponents: tuple[int, ...] = ()
    time_grid: bool = False  # also try t = step · dt exactly (the loop's own clock)

    @property
    def tolerance(self) -> float:
        """The largest |stored − value| of a finite value (half the floor grid), in `unit`."""
        return 0.5 * quantum(self.floor_exponent)


PRECISION: Final = {
    "t_s": Precision("s", -9, (-2, -3, -4, -5, -6), time_grid=True),
    "ref_m": Precision("m", -9),
    "admit_ref_m": Precision("m", -9),
    "disp_m": Precision("m", -8, (-5, -6, -7)),
    "vel_m_s": Precision("m/s", -6),
    "force_n": Precision("N", -6, (-3, -4, -5)),
    "pressure_cmd_pa": Precision("Pa", -1, (1, 0)),
    "pressure_pa": Precision("Pa", -1, (2, 1, 0)),
}
