"""Calibration-accuracy figures from the cached tables (:func:`study.output.calibration_figures.calibration_figures`):
results/figures/calibration_noise.{png,pdf}, calibration_views.{png,pdf}, calibration_tilt.{png,pdf}."""
from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from study.output.calibration_figures import calibration_figures
from study.output.figures import save_figure


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", default="results/tables")
    ap.add_argument("--out", default="results/figures")
    args = ap.parse_args(argv)
    t = Path(args.tables)
    figs = calibration_figures(pd.read_csv(t / "calibration_accuracy.csv"), pd.read_csv(t / "calibration_tilt.csv"))
    for stem, fig in figs.items():
        save_figure(fig, Path(args.out) / stem)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
