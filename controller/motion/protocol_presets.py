"""The protocols a lab starts from, built from the physiology's figures.

Fasting, the migrating motor complex (MMC), one cycle 90–120 min [Deloose et al., Nat. Rev.
Gastroenterol. Hepatol. 9 (2012) 271; Takahashi, J. Smooth Muscle Res. 49 (2013) 99]:
    phase I    quiescence, about half the cycle (55 ± 23 % of the antral cycle)
    phase II   irregular contractions below 3 per minute, weaker than phase III, ~30 min
    phase III  5–12 min of regular contractions at 3 per minute, maximal: on this ring the full
               symmetric stroke (20.8 mm, 80 % occlusion), admittance off as today's `fasting`
Fed [Marciani et al., Am. J. Physiol. 280 (2001) G1227; Kwiatek et al., Neurogastroenterol.
Motil. 21 (2009) 1060; Schulze, Neurogastroenterol. Motil. 18 (2006) 172]:
    antral contraction waves every ~20 s (17.9–29.6 s), 47–68 % occlusion: stroke = occlusion ·
    26 mm on this ring (20.8 mm is 80 %), so 12.2–17.7 mm, decaying over the meal's residence,
    ~25 min (water) to ~4.5 h (a high-fat meal); admittance on (the contents yield) as today's
    `postprandial`
Sampling [Minekus et al., Food Funct. 5 (2014) 1113 (INFOGEST)]: digesta taken at set times
    (15, 30, 60, 120 min), the ring relaxed while the operator samples.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from typing import Final

from controller.motion.protocol import HoldStep, IrregularStep, RunProtocol, Step, WaveStep
from controller.motion.trajectory import (
    MODE_ADMITTANCE_DEFAULT,
    MOTILITY_FREQUENCY_HZ,
    SYMMETRIC_STROKE_M,
    custom,
    fasting,
    postprandial,
)

#: Stroke per unit occlusion on this ring (m): 20.8 mm is 80 %.
STROKE_PER_OCCLUSION_M: Final = SYMMETRIC_STROKE_M / 0.8
FED_OCCLUSION: Final = (0.68, 0.47)  # at the meal's start and end of residence
FED_PERIOD_S: Final = 20.0
#: Phase shares of one MMC cycle: I 55 %, II 35 %, III 10 % (of 100 min: 55, 35, 10 min).
MMC_SHARES: Final = (0.55, 0.35, 0.10)
MINUTE: Final = 60.0


def stroke_for_occlusion(occlusion: float) -> float:
    """The symmetric stroke (m) that occludes the lumen by `occlusion` (0..1) on this ring."""
    return occlusion * STROKE_PER_OCCLUSION_M


def _phase_i(minutes: float) -> HoldStep:
    return HoldStep(
        name="phase I",
        duration_s=minutes * MINUTE,
        admittance=False,
        note="MMC phase I: quiescence, the ring relaxed under control",
    )


def _phase_ii(minutes: float) -> IrregularStep:
    return IrregularStep(
        name="phase II",
        duration_s=minutes * MINUTE,
        rate_per_min=1.5,
        amplitude_min_m=0.3 * SYMMETRIC_STROKE_M,
        amplitude_max_m=0.7 * SYMMETRIC_STROKE_M,
        admittance=False,
        note="MMC phase II: irregular contractions, 1.5 per minute on average, 30-70 % stroke",
    )


def _phase_iii(minutes: float) -> WaveStep:
    return WaveStep(
        name="phase III",
        duration_s=minutes * MINUTE,
        amplitude_m=SYMMETRIC_STROKE_M,
        frequency_hz=MOTILITY_FREQUENCY_HZ,
        admittance=False,
        note="MMC phase III: regular contractions at 3 per minute, the full symmetric stroke",
    )


def mmc(cycle_min: float = 100.0) -> RunProtocol:
    """One fasting cycle: phases I, II, III at MMC_SHARES of cycle_min (90-120 min)."""
    if not 90.0 <= cycle_min <= 120.0:
        raise ValueError(f"cycle_min: an MMC cycle is 90-120 min, got {cycle_min!r}")
    one, two, three = (share * cycle_min for share in MMC_SHARES)
    return RunProtocol(
        name="mmc",
        steps=(_phase_i(one), _phase_ii(two), _phase_iii(three)),
        notes=f"one migrating motor complex of {cycle_min:g} min",
    )


def mmc_demo() -> RunProtocol:
    """The MMC compressed to 20 min (I 8, II 8, III 4 min), contractions still at 3/min."""
    return RunProtocol(
        name="mmc-demo",
        steps=(_phase_i(8.0), _phase_ii(8.0), _phase_iii(4.0)),
        notes="COMPRESSED: one MMC with its phases shortened to 20 min for a demonstration",
        compressed=True,
    )


def _fed_segment(name: str, start_s: float, end_s: float, total_s: float) -> WaveStep:
    """The fed waves from start_s to end_s of a meal of total_s, the stroke on one linear
    decay from 68 % to 47 % occlusion across the whole meal."""
    first, last = (stroke_for_occlusion(o) for o in FED_OCCLUSION)

    def stroke(t_s: float) -> float:
        return first + (last - first) * t_s / total_s

    return WaveStep(
        name=name,
        duration_s=end_s - start_s,
        amplitude_m=stroke(start_s),
        end_amplitude_m=stroke(end_s),
        frequency_hz=1.0 / FED_PERIOD_S,
        admittance=True,
        note="fed state: antral waves every 20 s, occlusion decaying 68 % to 47 %",
    )


def _fed_steps(duration_min: float, sample_at_min: Sequence[float]) -> list[Step]:
    if not 25.0 <= duration_min <= 270.0:
        raise ValueError(
            f"duration_min: a meal stays 25 min (water) to 270 min (high fat), got {duration_min!r}"
        )
    total_s = duration_min * MINUTE
    times = sorted({float(t) * MINUTE for t in sample_at_min})
    if any(not 0 < t < total_s for t in times):
        raise ValueError(
            f"sample_at_min: every sampling time must fall inside the {duration_min:g} min meal"
        )
    edges = [0.0, *times, total_s]
    steps: list[Step] = []
    for i, (a, b) in enumerate(itertools.pairwise(edges)):
        steps.append(_fed_segment(f"fed {i + 1}" if times else "fed", a, b, total_s))
        if i < len(times):
            steps.append(
                HoldStep(
                    name=f"sample at {b / MINUTE:g} min",
                    until_continue=True,
                    timeout_s=15 * MINUTE,
                    expected_s=2 * MINUTE,
                    note=f"take the {b / MINUTE:g} min sample of digesta, then continue",
                )
            )
    return steps


def fed(duration_min: float = 120.0) -> RunProtocol:
    """A meal: fed waves with admittance on, their stroke decaying over duration_min."""
    return RunProtocol(
        name="fed",
        steps=tuple(_fed_steps(duration_min, ())),
        notes=f"a meal of {duration_min:g} min gastric residence",
    )


def fasting_to_fed(
    fed_min: float = 120.0, sample_at_min: Sequence[float] = (15.0, 30.0, 60.0)
) -> RunProtocol:
    """Phase III, a hold to load the meal until the operator continues, then the meal with a
    sampling hold at each of sample_at_min (minutes after the meal was loaded)."""
    load = HoldStep(
        name="load the meal",
        until_continue=True,
        timeout_s=30 * MINUTE,
        expected_s=5 * MINUTE,
        vent=True,
        note="load the meal into the lumen, then continue",
    )
    return RunProtocol(
        name="fasting-to-fed",
        steps=(_phase_iii(10.0), load, *_fed_steps(fed_min, sample_at_min)),
        notes="the fasting-to-fed transition: MMC phase III, a meal, samples of digesta",
    )


def _one_step(name: str) -> Callable[[], RunProtocol]:
    """Today's modes as one-step protocols of a minute (the run's duration_s sets theirs)."""
    waves = {"fasting": fasting, "postprandial": postprandial, "custom": custom}

    def build() -> RunProtocol:
        wave = waves[name]()
        step = WaveStep(
            name=name,
            duration_s=60.0,
            amplitude_m=wave.amplitude_m,
            frequency_hz=wave.frequency_hz,
            admittance=MODE_ADMITTANCE_DEFAULT.get(name, True),
        )
        return RunProtocol(name=name, steps=(step,), notes=f"today's {name} mode as one step")

    return build


PRESETS: Final[dict[str, Callable[[], RunProtocol]]] = {
    "mmc": mmc,
    "mmc-demo": mmc_demo,
    "fed": fed,
    "fasting-to-fed": fasting_to_fed,
    "fasting": _one_step("fasting"),
    "postprandial": _one_step("postprandial"),
    "custom": _one_step("custom"),
}
PRESET_NAMES: Final = tuple(PRESETS)


def preset_protocol(name: str) -> RunProtocol:
    """A preset by name; ValueError naming the presets otherwise."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(
            f"protocol: no preset {name!r}; presets: {', '.join(PRESET_NAMES)}"
        ) from None
