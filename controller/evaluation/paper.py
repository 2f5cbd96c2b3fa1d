"""The paper's measured results on the rig (model.md §7), for side-by-side tables.

Table 3: mean contact force (N) without and with admittance; Table 4: percentage changes of the
RMS force, the time above the force threshold and the force cycle frequency. The time above the
threshold was reported as one range across all objects (−35 to −39 %); the rise of the force
cycle frequency (+110 to +121 %) for Objects 1 and 2 only, so the balloon has none.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PaperResult:
    mean_force_off_n: float
    mean_force_on_n: float
    mean_force_change_pct: float
    rms_force_change_pct: float
    time_above_change_pct: tuple[float, float] = (-39.0, -35.0)
    cycle_freq_change_pct: tuple[float, float] | None = (110.0, 121.0)

    def cycle_freq_text(self) -> str:
        """The paper's cycle-frequency change as printed, or that it reported none."""
        if self.cycle_freq_change_pct is None:
            return "not reported"
        low, high = self.cycle_freq_change_pct
        return f"+{low:.0f} to +{high:.0f}"


PAPER_RESULTS: dict[str, PaperResult] = {
    "gelatin-irregular": PaperResult(0.0277, 0.0246, -11.19, -9.0),
    "gelatin-round": PaperResult(0.2078, 0.1704, -17.99, -15.2),
    "balloon": PaperResult(0.1971, 0.1213, -38.46, -25.0, cycle_freq_change_pct=None),
}

#: The paper's control cycle on the rig (s): 54.5 ms without admittance, 55.8 ms with it.
PAPER_CYCLE_S = {"off": 54.53e-3, "on": 55.82e-3}
#: Time of the five Riccati solves per cycle on the paper's MATLAB host (s).
PAPER_RICCATI_S = {"off": 4.82e-3, "on": 6.18e-3}
