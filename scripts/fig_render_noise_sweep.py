#!/usr/bin/env python
"""Figure render_noise_sweep.{png,pdf} from results/tables/render_noise_sweep.csv (written by
scripts/render_noise_sweep.py)."""
from study.output.figures import figure_from_tables
from study.output.render_figures import noise_sweep_figure

if __name__ == "__main__":
    raise SystemExit(figure_from_tables("render_noise_sweep", ["render_noise_sweep.csv"],
                                        noise_sweep_figure, __doc__))
