"""Fig. 6 (:func:`study.output.experiment_figures.fig6_scenes`): rendered scenes of Experiment 1 from the logged poses
of results/tables/exp1_trajectory.csv."""
import argparse

import pandas as pd

from study.experiments.visual_control import load_experiment
from study.output.experiment_figures import fig6_scenes
from study.output.figures import save_figure


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/exp1_trajectory.csv")
    p.add_argument("--out", default="results/figures/fig6_scenes")
    a = p.parse_args()
    save_figure(fig6_scenes(pd.read_csv(a.table), load_experiment(1)), a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
