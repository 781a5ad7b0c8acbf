"""Relative-rotation error of Sec. IV-A against pixel noise and lines per group, SVD vs the paper's (28)-(29)
(:func:`study.experiments.pose.relative_rotation_results`).

Writes results/tables/pose_relative_rotation.csv and pose values; the figure is drawn from the table by
scripts/fig_pose_relative_rotation.py.
"""
import argparse

from study.experiments.pose import load_rig, relative_rotation_results
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--trials", type=int, default=400)
    args = ap.parse_args()
    df, values = relative_rotation_results(load_rig(args.spec), args.trials)
    write_csv("results/tables/pose_relative_rotation.csv", df)
    write_values("pose", values)


if __name__ == "__main__":
    main()
