"""Round gelatin, admittance off and on: start both runs, wait with progress, print the paper's
table, and plot bellow 1's force from the samples' DataFrame.

    antrum serve &                                   # or make run
    python docs/examples/compare_admittance.py       # ANTRUM_URL / ANTRUM_API_TOKEN if not local

Options: --duration-s (60), --out (the plot's PNG, default compare_admittance.png). The plot needs
matplotlib; without it the script says so and skips it. The test suite runs this script against
a server it starts (tests/integration/test_client_example.py, MPLBACKEND=Agg).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from antrum.client import Client


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--out", type=Path, default=Path("compare_admittance.png"))
    args = parser.parse_args()

    with Client() as lab:
        runs = {}
        for admittance in ("off", "on"):
            run = lab.start(
                name=f"round gel, admittance {admittance}",
                object="gelatin-round",
                mode="custom",
                duration_s=args.duration_s,
                admittance=admittance,
                realtime=False,
            )
            run.wait(progress=True)  # a bar in a terminal, a widget in Jupyter
            runs[admittance] = run
            print(f"run {run.id}: admittance {admittance}, {run.info.status}")

        table = lab.compare(runs["off"], runs["on"])
        print(f"\nforce threshold {table.attrs['force_threshold_n']:.4f} N")
        print(table.to_string(float_format=lambda v: f"{v:.4g}"))
        for warning in table.attrs["warnings"]:
            print(f"warning: {warning}")

        samples = {name: run.samples() for name, run in runs.items()}
    for name, frame in samples.items():
        print(f"admittance {name}: mean force of bellow 1 {frame['force_n_0'].mean():.4f} N")
    plot(samples, args.out)
    return 0


def plot(samples: dict[str, Any], out: Path) -> None:
    """Bellow 1's force against time, admittance off and on."""
    try:
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot (pip install matplotlib to draw one)")
        return
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for name, frame in samples.items():
        ax.plot(frame["t_s"], frame["force_n_0"], label=f"admittance {name}", linewidth=1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force, bellow 1 (N)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"plot: {out}")


if __name__ == "__main__":
    raise SystemExit(main())
