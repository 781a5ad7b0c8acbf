"""Corners detected in clean 768x576 renders against the analytic projection
(:func:`study.experiments.render.corners_study`): results/tables/render_corners.csv and render values (corner
RMS, max, bias); scripts/fig_render_corners.py draws the error distribution from the table."""
import argparse

from study.experiments.render import corners_study
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calib-spec", default="scenes/calibration_c1.toml")
    ap.add_argument("--rig-spec", default="scenes/render_rig.toml")
    args = ap.parse_args()
    df, values = corners_study(args.calib_spec, args.rig_spec)
    write_csv("results/tables/render_corners.csv", df)
    write_values("render", values)


if __name__ == "__main__":
    main()
