#!/usr/bin/env python
"""Figure pose_relative_rotation.{png,pdf} from results/tables/pose_relative_rotation.csv (written by
scripts/pose_relative_rotation.py)."""
from study.output.figures import figure_from_tables
from study.output.pose_figures import relative_rotation_figure

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("pose_relative_rotation", ["pose_relative_rotation.csv"],
                                        relative_rotation_figure, __doc__))
