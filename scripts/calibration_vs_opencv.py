"""OpenCV's calibrateCamera as a peer on the synthetic views of scenes/calibration_c1.toml: given the metric
rectangle, and given a unit square instead, against our closed form and refinement (no metric size)
(:func:`study.experiments.real_study.opencv_peer_study`).

Writes results/tables/calibration_vs_opencv.csv (accuracy per cell and method; the times are make bench's) and the
peer_* values of area "real"; scripts/fig_calibration_vs_opencv.py draws the figure.
"""
import argparse

from study.experiments.engine import add_engine_arguments, engine_from_args
from study.experiments.real_study import PEER_OTHER_TRIALS, opencv_peer_study
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/calibration_c1.toml")
    ap.add_argument("--trials", type=int, default=40, help="trials of the values' cell (12 views, 0.5 px)")
    ap.add_argument("--other-trials", type=int, default=PEER_OTHER_TRIALS, help="trials of every other cell")
    ap.add_argument("--seed", type=int, default=20061001)
    add_engine_arguments(ap)
    args = ap.parse_args()
    with engine_from_args(args) as engine:
        df, values = opencv_peer_study(args.spec, trials=args.trials, seed=args.seed, engine=engine,
                                       other_trials=args.other_trials)
    write_csv("results/tables/calibration_vs_opencv.csv", df)
    write_values("real", values)


if __name__ == "__main__":
    main()
