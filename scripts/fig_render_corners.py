#!/usr/bin/env python
"""Figure render_corners.{png,pdf} from results/tables/render_corners.csv (written by scripts/render_corners.py)."""
from study.output.figures import figure_from_tables
from study.output.render_figures import corners_figure

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("render_corners", ["render_corners.csv"], corners_figure, __doc__))
