"""Fig. 9 (:func:`study.output.experiment_figures.fig9_end_scenes`): rendered scenes of Experiment 2 from the logged poses
of results/tables/exp2_trajectory.csv."""
import argparse

import pandas as pd

from study.experiments.visual_control import load_experiment
from study.output.experiment_figures import fig9_end_scenes
from study.output.figures import save_figure


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/exp2_trajectory.csv")
    p.add_argument("--out", default="results/figures/fig9_end_scenes")
    a = p.parse_args()
    save_figure(fig9_end_scenes(pd.read_csv(a.table), load_experiment(2)), a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
