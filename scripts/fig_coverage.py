#!/usr/bin/env python
"""Figure coverage.{png,pdf} from results/tables/coverage.csv (written by scripts/coverage.py)."""
from study.output.coverage_figures import coverage_figure
from study.output.figures import figure_from_tables

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("coverage", ["coverage.csv"], coverage_figure, __doc__))
