"""Check the first-order models of Sec. VI against Monte Carlo: line pose (51)+(57) and cross ratio (67)/(69)
(:func:`study.experiments.sensitivity.linearization`).

Writes results/tables/sensitivity_linearization_line.csv, results/tables/sensitivity_linearization_cross_ratio.csv
and sensitivity values; scripts/fig_sensitivity_linearization.py draws the figure from the tables.
"""
import argparse

from study.experiments.pose import load_rig
from study.experiments.sensitivity import linearization
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--trials", type=int, default=60, help="noise draws per line")
    ap.add_argument("--cr-trials", type=int, default=2000, help="noise draws per cross-ratio geometry")
    args = ap.parse_args()
    line, cr, values = linearization(load_rig(args.spec), args.trials, args.cr_trials)
    write_csv("results/tables/sensitivity_linearization_line.csv", line)
    write_csv("results/tables/sensitivity_linearization_cross_ratio.csv", cr)
    write_values("sensitivity", values)


if __name__ == "__main__":
    main()
