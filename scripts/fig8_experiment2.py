"""Fig. 8 of Experiment 2 (:func:`study.output.experiment_figures.fig8_figures`), from results/tables/exp2_trajectory.csv."""
import argparse
from pathlib import Path

import pandas as pd

from study.experiments.visual_control import load_experiment
from study.output.experiment_figures import fig8_figures
from study.output.figures import save_figure


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/exp2_trajectory.csv")
    p.add_argument("--out-dir", default="results/figures")
    a = p.parse_args()
    for stem, fig in fig8_figures(pd.read_csv(a.table), load_experiment(2)).items():
        save_figure(fig, Path(a.out_dir) / stem)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
