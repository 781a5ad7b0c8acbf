"""Checks of Sec. III's statements (:func:`study.experiments.claims_calibration.calibration_claims`): guard-free
minimal view counts, perpendicular groups, the parallelism index against the error, calibration without the
rectangle's sizes, the three-parameter model from one view of a box.

Writes results/tables/claims_{minimal_views,parallelism,box_one_view}.csv and values of area ``claims``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from study.experiments.claims_calibration import calibration_claims
from study.io import write_csv
from study.output.values import write_values
from study.world.specs import load_spec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/tables")
    ap.add_argument("--no-render", action="store_true", help="skip the rendered box view")
    args = ap.parse_args(argv)
    tables, vals = calibration_claims(load_spec("scenes/calibration_c1.toml"), load_spec("scenes/calibration_c1_square.toml"),
                                      render=not args.no_render)
    for name, df in tables.items():
        write_csv(Path(args.out) / f"{name}.csv", df, float_format="%.6g")
    write_values("claims", vals)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
