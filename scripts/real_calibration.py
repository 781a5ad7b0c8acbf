"""Self-calibration on OpenCV's 14 chessboard photographs (PyPI mvtb-data) against OpenCV's metric calibration of
the same photographs (:func:`study.experiments.real_study.real_calibration_study`).

Writes results/tables/real_calibration.csv (per image set, method and stage: intrinsics, errors against OpenCV),
results/tables/real_detection.csv (per photograph: what was found, straightness of the card's edges),
results/tables/real_rotation.csv (rotations from the parallels (27)-(29) and 1R2 against OpenCV's board poses)
and the values of area "real"; scripts/fig_real_calibration.py draws the figure from the first table. Also
results/figures/real_overlays.{png,pdf}: three photographs with the card's and the chessboard's fitted lines drawn
back through the estimated distortion (:func:`study.output.real_figures.overlays_figure`), drawn here from the
study's own detections and calibrations, which no table holds (a separate figure script detected and calibrated
all 14 photographs a second time).
"""
import argparse

from study.experiments.engine import add_engine_arguments, engine_from_args
from study.experiments.real_study import overlay_examples, real_calibration_study
from study.io import write_csv
from study.output.figures import save_figure
from study.output.real_figures import overlays_figure
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", default=None, help="folder of left01.jpg..left14.jpg (default: the mvtb-data package)")
    add_engine_arguments(ap)
    args = ap.parse_args()
    with engine_from_args(args) as engine:
        out = real_calibration_study(args.images, engine=engine)
    write_csv("results/tables/real_calibration.csv", out["calibration"])
    write_csv("results/tables/real_detection.csv", out["detection"])
    write_csv("results/tables/real_rotation.csv", out["rotation"])
    write_values("real", out["values"])
    save_figure(overlays_figure(*overlay_examples(out, directory=args.images)), "results/figures/real_overlays")


if __name__ == "__main__":
    main()
