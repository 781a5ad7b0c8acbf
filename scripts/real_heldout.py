"""The real-photograph study on held-out photographs: OpenCV's right camera (right01..right14 without right10, the
same board; never used in developing the package) against OpenCV's metric calibration of the same photographs
(:func:`study.experiments.real_study.real_calibration_study` with
:data:`study.experiments.real_study.HELDOUT_PHOTOS`).

Writes results/tables/real_heldout_calibration.csv, real_heldout_detection.csv, real_heldout_rotation.csv (the
columns of real_calibration.csv and its companions; the plumb-line k1 k2 chain and, for contrast, no distortion
correction) and the values of area "heldout". The photographs come from
Debian's opencv-doc (scripts/fetch_heldout_photos.sh; make fetches them into .venv/share/opencv-right).
"""
import argparse

from study.experiments.engine import add_engine_arguments, engine_from_args
from study.experiments.real_study import HELDOUT_PHOTOS, real_calibration_study
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", default=".venv/share/opencv-right", help="folder of right01.jpg..right14.jpg")
    add_engine_arguments(ap)
    args = ap.parse_args()
    with engine_from_args(args) as engine:
        out = real_calibration_study(args.images, engine=engine, names=HELDOUT_PHOTOS,
                                     source="Debian's opencv-doc, held out",
                                     methods=("no distortion", "plumb-line k1 k2"))
    write_csv("results/tables/real_heldout_calibration.csv", out["calibration"])
    write_csv("results/tables/real_heldout_detection.csv", out["detection"])
    write_csv("results/tables/real_heldout_rotation.csv", out["rotation"])
    write_values("heldout", out["values"], replace=True)


if __name__ == "__main__":
    main()
