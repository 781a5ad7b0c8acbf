#!/usr/bin/env python
"""Figure pose_line_direction.{png,pdf} from results/tables/pose_line_direction_noise.csv and
pose_line_direction_plane_angle.csv (written by scripts/pose_line_direction.py)."""
from study.output.figures import figure_from_tables
from study.output.pose_figures import line_direction_figure

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("pose_line_direction", ["pose_line_direction_noise.csv", "pose_line_direction_plane_angle.csv"],
                                        line_direction_figure, __doc__))
