"""Figure: model-4 calibration error against the roll spread of the views (from calibration_roll.csv)."""
from __future__ import annotations

import sys

import pandas as pd

from study.figures import plt, save_figure


def main() -> int:
    df = pd.read_csv("results/tables/calibration_roll.csv")
    fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.2))
    for method, style in (("closed_form", "o-"), ("crb", "s--")):
        d = df[df.method == method].sort_values("roll_range_deg")
        label = "closed form (16)-(17)+(15)" if method == "closed_form" else "Cramer-Rao bound"
        axes[0].plot(d.roll_range_deg, 100 * d.rms_rel_kx, style, label=label)
        axes[1].plot(d.roll_range_deg, d.rms_u0_px, style, label=label)
        axes[2].plot(d.roll_range_deg, d.rms_v0_px, style, label=label)
    for ax, yl in zip(axes, ("RMS kx error (%)", "RMS u0 error (px)", "RMS v0 error (px)")):
        ax.set_xlabel("roll range of the views (+- deg)")
        ax.set_ylabel(yl)
        ax.set_yscale("log")
    axes[0].legend(fontsize=7)
    fig.suptitle("C1, 12 views, 0.2 px: spreading the views' roll makes v0 observable", fontsize=9)
    fig.tight_layout()
    save_figure(fig, "results/figures/calibration_roll")
    return 0


if __name__ == "__main__":
    sys.exit(main())
