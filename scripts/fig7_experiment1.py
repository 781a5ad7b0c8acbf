"""Fig. 7 of Experiment 1 (:func:`study.output.experiment_figures.fig7_figures`), from results/tables/exp1_trajectory.csv."""
import argparse
from pathlib import Path

import pandas as pd

from study.experiments.visual_control import load_experiment
from study.output.experiment_figures import fig7_figures
from study.output.figures import save_figure


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/exp1_trajectory.csv")
    p.add_argument("--out-dir", default="results/figures")
    a = p.parse_args()
    for stem, fig in fig7_figures(pd.read_csv(a.table), load_experiment(1)).items():
        save_figure(fig, Path(a.out_dir) / stem)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
