"""Figure: model-4 calibration error against the roll spread of the views, from calibration_roll.csv
(:func:`study.output.calibration_figures.roll_figure`)."""
import sys

from study.output.calibration_figures import roll_figure
from study.output.figures import figure_from_tables

if __name__ == "__main__":
    sys.exit(figure_from_tables("calibration_roll", ["calibration_roll.csv"], roll_figure, __doc__))
