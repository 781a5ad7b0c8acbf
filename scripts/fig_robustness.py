"""Robustness figure (:func:`study.output.experiment_figures.robustness_figure`) from results/tables/robustness.csv."""
import argparse

import pandas as pd

from study.output.experiment_figures import robustness_figure
from study.output.figures import save_figure


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/robustness.csv")
    p.add_argument("--out", default="results/figures/robustness")
    a = p.parse_args()
    save_figure(robustness_figure(pd.read_csv(a.table)), a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
