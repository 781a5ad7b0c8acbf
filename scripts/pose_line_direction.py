"""Line-direction error (deg) of Sec. IV-B against pixel noise and the interpretation-plane angle
(:func:`study.experiments.pose.line_direction_results`).

Writes results/tables/pose_line_direction_noise.csv, results/tables/pose_line_direction_plane_angle.csv and pose
values (results/values/pose.json); scripts/fig_pose_line_direction.py draws the figure from them.
"""
import argparse

from study.experiments.pose import line_direction_results, load_rig
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--lines", type=int, default=None, help="number of sampled lines (default: the spec's)")
    args = ap.parse_args()
    by_noise, by_angle, values = line_direction_results(load_rig(args.spec), args.trials, args.lines)
    write_csv("results/tables/pose_line_direction_noise.csv", by_noise)
    write_csv("results/tables/pose_line_direction_plane_angle.csv", by_angle)
    write_values("pose", values)


if __name__ == "__main__":
    main()
