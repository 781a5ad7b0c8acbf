"""Self-calibration (models 1, 3, 4) and the relative rotation 1R2 from rendered views
(:func:`study.experiments.render.calibration_study`), from the corners of results/tables/render_corners.csv.

Writes results/tables/render_calibration.csv, results/tables/render_rotation.csv and render values;
scripts/fig_render_calibration.py draws the figure from the two tables.
"""
import argparse

import pandas as pd

from study.experiments.render import calibration_study
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corners", default="results/tables/render_corners.csv")
    ap.add_argument("--rig-spec", default="scenes/render_rig.toml")
    ap.add_argument("--trials", type=int, default=500)
    ap.add_argument("--seed", type=int, default=20060504)
    args = ap.parse_args()
    cal, rot, values = calibration_study(pd.read_csv(args.corners), args.rig_spec, args.trials, args.seed)
    write_csv("results/tables/render_calibration.csv", cal)
    write_csv("results/tables/render_rotation.csv", rot)
    write_values("render", values)


if __name__ == "__main__":
    main()
