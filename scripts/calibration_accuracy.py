"""Calibration-accuracy study (Sec. III): tables results/tables/calibration_accuracy.csv, calibration_tilt.csv,
calibration_single_trial.csv and the value ids of results/values/calibration.json.

Sweep (:func:`study.experiments.calibration.accuracy_study`): sigma in {0, 0.05, 0.1, 0.2, 0.5, 1.0} px x n_views
in {4, 5, 6, 8, 10, 12, 16, 20}; closed forms (model 4 on C1; models 1 and 3 on C1 and on C1 with square pixels)
and the Cramer-Rao bound on all --trials trials of every cell; the ML refinement on the first --refine-trials
trials of every cell. Tilt sweep: n_views = 12, sigma = 0.2, tilt bins of 5-10 ... 60-70 degrees.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from study.experiments.calibration import FMT, REFINE_TRIALS, accuracy_study
from study.experiments.engine import add_engine_arguments, engine_from_args
from study.io import write_csv
from study.output.values import write_values
from study.world.specs import load_spec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000, help="trials per cell for closed forms and bound (>= 200)")
    ap.add_argument("--refine-trials", type=int, default=REFINE_TRIALS, help="trials per refined cell")
    ap.add_argument("--tilt-refine-trials", type=int, default=REFINE_TRIALS,
                    help="trials per refined cell of the tilt sweep")
    ap.add_argument("--out", default="results/tables")
    ap.add_argument("--values", default="calibration", help="area of results/values/ to write ('' = none)")
    add_engine_arguments(ap)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    with engine_from_args(args) as eng:
        print(f"calibration accuracy on {eng.describe()}", flush=True)
        tables, vals = accuracy_study(load_spec("scenes/calibration_c1.toml"), load_spec("scenes/calibration_c2.toml"),
                                      load_spec("scenes/calibration_c1_square.toml"), args.trials, args.refine_trials,
                                      args.tilt_refine_trials, progress=lambda m: print(m, flush=True), engine=eng)
    for name, df in tables.items():
        write_csv(Path(args.out) / f"{name}.csv", df, float_format=FMT)
    if args.values:
        write_values(args.values, vals)
    n = sum(len(df) for df in tables.values())
    print(f"calibration_accuracy: {n} rows in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
