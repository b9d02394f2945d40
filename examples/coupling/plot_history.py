"""Plot the history written by two_layer_bed: porosity, fine fractions and bed level, surrogate porosity
against the constant-porosity answer.

    python examples/coupling/plot_history.py build/coupling/history.csv -o coupling_history.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from gravelbed.io.atomic import atomic_write  # noqa: E402

DAY = 86400.0


def plot(history: pd.DataFrame, output: Path) -> None:
    h = history
    t = h["t_s"] / DAY
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(7.0, 8.5), sharex=True, constrained_layout=True)
    for layer, colour, label in (("active", "C0", "active layer"), ("sub", "C1", "substrate")):
        phi, hw = h[f"poros_{layer}"], h[f"halfwidth_{layer}"]
        ax1.plot(t, phi, color=colour, label=f"{label}: surrogate")
        ax1.fill_between(t, (phi - hw).clip(0, 1), (phi + hw).clip(0, 1), color=colour, alpha=0.08, lw=0)
        ax1.axhline(phi.iloc[0], color=colour, ls="--", lw=1, label=f"{label}: constant")
        ax2.plot(t, h[f"fine_{layer}"], color=colour, label=label)
    ax1.set_ylabel("porosity")
    ax1.set_title("porosity (band: calibrated 90 % interval of the surrogate)", fontsize=9)
    ax1.legend(fontsize=8, ncol=2)
    ax2.set_ylabel("fine fraction (< 2 mm)")
    ax2.legend(fontsize=8)
    z0 = h["bed_level"].iloc[0]
    ax3.plot(t, 1e3 * (h["bed_level"] - z0), color="k", label="bed level, surrogate porosity")
    ax3.plot(t, 1e3 * (h["bed_level_const"] - z0), color="k", ls="--", label="bed level, constant porosity")
    a0 = h["thick_active"].iloc[0]
    ax3.plot(t, 1e3 * (h["thick_active"] - a0), color="C0", label="active layer thickness, surrogate")
    ax3.plot(t, 1e3 * (h["thick_active_const"] - a0), color="C0", ls="--", label="active layer, constant")
    ax3.axhline(0.0, color="0.5", ls=":", lw=1, label="ideal filling (fines only fill voids): no change")
    ax3.set_ylabel("change since t = 0 (mm)")
    ax3.set_xlabel("time (days)")
    ax3.legend(fontsize=8)
    atomic_write(output, lambda tmp: fig.savefig(tmp, dpi=120, format=output.suffix.lstrip(".") or "png"))
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description="Plot a two_layer_bed history.")
    ap.add_argument("history", type=Path, help="history.csv written by two_layer_bed")
    ap.add_argument("-o", "--output", type=Path, default=Path("coupling_history.png"))
    args = ap.parse_args()
    h = pd.read_csv(args.history, skipinitialspace=True)
    plot(h, args.output)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
