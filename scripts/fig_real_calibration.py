#!/usr/bin/env python
"""Figure real_calibration.{png,pdf} from results/tables/real_calibration.csv (written by
scripts/real_calibration.py)."""
from study.output.figures import figure_from_tables
from study.output.real_figures import real_calibration_figure

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("real_calibration", ["real_calibration.csv"], real_calibration_figure, __doc__))
