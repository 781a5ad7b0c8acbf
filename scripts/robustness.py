"""Robustness sweep (analytic observer, 32 seeds per cell, 50 in the cells a verdict reads; :func:`study.experiments.robustness.robustness_study`):
results/tables/robustness.csv and the robust_* values. Experiment 2's geometry for both methods against pixel
noise, intrinsic and extrinsic calibration error; Experiment 1 (pose-based) at 0.1/0.2 px and with C1 misaligned
from W_r."""
from __future__ import annotations

import argparse
import sys
import time

import pandas as pd

from study.experiments.engine import add_engine_arguments, engine_from_args
from study.experiments.robustness import cell_seeds, robustness_study, run_cells, study_cells
from study.io import write_csv
from study.output.values import write_values


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=None,
                   help="seeds per cell (default: the study's sizes, study.experiments.robustness.cell_seeds)")
    p.add_argument("--base-seed", type=int, default=5000)
    p.add_argument("--out", default=None, help="the table (default results/tables/robustness.csv; required with a "
                                                 "subset of the cells, which must not replace the study's table)")
    p.add_argument("--values", default="experiments", help="area of results/values/ to write ('' = none)")
    p.add_argument("--experiment", type=int, action="append", choices=(1, 2),
                   help="only the cells of this experiment (repeatable; a subset writes the table only, no values)")
    p.add_argument("--axis", action="append", choices=("noise", "intrinsic", "extrinsic"),
                   help="only the cells of this axis (repeatable; a subset writes the table only, no values)")
    p.add_argument("--level", type=float, action="append",
                   help="only the cells at this level of their axis, e.g. 0.2 (px) on the noise axis (repeatable; "
                        "a subset writes the table only, no values)")
    add_engine_arguments(p)
    args = p.parse_args()
    if args.seeds is not None and args.seeds < 1:
        p.error(f"--seeds: expected a positive integer, got {args.seeds}")
    cells = [c for c in study_cells() if (not args.experiment or c[0].number in args.experiment)
             and (not args.axis or c[1] in args.axis) and (not args.level or c[2] in args.level)]
    if not cells:
        p.error("no cell matches --experiment/--axis/--level (see study.experiments.robustness.study_cells)")
    subset = bool(args.experiment or args.axis or args.level)
    if subset and args.out is None:
        p.error("--out: required with --experiment/--axis/--level (a subset must not replace results/tables/robustness.csv)")
    out = args.out or "results/tables/robustness.csv"
    t0 = time.perf_counter()
    sizes = [cell_seeds(c) if args.seeds is None else args.seeds for c in cells]
    with engine_from_args(args) as eng:
        print(f"robustness: {len(cells)} cells, {sum(sizes)} runs on {eng.describe()}", flush=True)
        if subset:
            df, values = pd.DataFrame(run_cells(cells, sizes, args.base_seed, eng)), {}
        else:
            df, values = robustness_study(args.seeds, args.base_seed, progress=lambda m: print(m, flush=True),
                                          engine=eng)
    write_csv(out, df)
    if args.values and values:
        write_values(args.values, values)
    print(f"robustness: {sum(sizes)} runs in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    print(df[["experiment", "axis", "level", "method", "accept_frac", "pos_median_mm", "ori_median_deg"]].to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
