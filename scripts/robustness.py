"""Robustness sweep (analytic observer, >= 50 seeds per cell; :func:`study.experiments.robustness.robustness_study`):
results/tables/robustness.csv and the robust_* values. Experiment 2's geometry for both methods against pixel
noise, intrinsic and extrinsic calibration error; Experiment 1 (pose-based) at 0.1/0.2 px and with C1 misaligned
from W_r."""
from __future__ import annotations

import argparse

from study.experiments.engine import add_engine_arguments, engine_from_args
from study.experiments.robustness import robustness_study
from study.io import write_csv
from study.output.values import write_values


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--base-seed", type=int, default=5000)
    p.add_argument("--out", default="results/tables/robustness.csv")
    p.add_argument("--values", default="experiments", help="area of results/values/ to write ('' = none)")
    add_engine_arguments(p)
    args = p.parse_args()
    with engine_from_args(args) as eng:
        print(f"robustness: {args.seeds} seeds per cell on {eng.describe()}", flush=True)
        df, values = robustness_study(args.seeds, args.base_seed, progress=lambda m: print(m, flush=True), engine=eng)
    write_csv(args.out, df)
    if args.values:
        write_values(args.values, values)
    print(df[["experiment", "axis", "level", "method", "accept_frac", "pos_median_mm", "ori_median_deg"]].to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
