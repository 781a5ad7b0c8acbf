#!/usr/bin/env python
"""Figure calibration_vs_opencv.{png,pdf} from results/tables/calibration_vs_opencv.csv (written by
scripts/calibration_vs_opencv.py)."""
from study.output.figures import figure_from_tables
from study.output.real_figures import opencv_peer_figure

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("calibration_vs_opencv", ["calibration_vs_opencv.csv"], opencv_peer_figure, __doc__))
