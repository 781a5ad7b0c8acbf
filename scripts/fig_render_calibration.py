#!/usr/bin/env python
"""Figure render_calibration.{png,pdf} from results/tables/render_calibration.csv and render_rotation.csv
(written by scripts/render_calibration.py)."""
from study.output.figures import figure_from_tables
from study.output.render_figures import calibration_figure

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("render_calibration", ["render_calibration.csv", "render_rotation.csv"],
                                        calibration_figure, __doc__))
