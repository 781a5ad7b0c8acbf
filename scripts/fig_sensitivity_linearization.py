#!/usr/bin/env python
"""Figure sensitivity_linearization.{png,pdf} from results/tables/sensitivity_linearization_line.csv and
sensitivity_linearization_cross_ratio.csv (written by scripts/sensitivity_linearization.py)."""
from study.output.figures import figure_from_tables
from study.output.pose_figures import linearization_figure

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("sensitivity_linearization", ["sensitivity_linearization_line.csv", "sensitivity_linearization_cross_ratio.csv"],
                                        linearization_figure, __doc__))
