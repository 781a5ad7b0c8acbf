"""Calibrated-error-bar study (beyond the paper): results/tables/coverage.csv and the value ids of
results/values/coverage.json (:func:`study.experiments.coverage.coverage_study`).

Seeded random scenes, well-posed and near-degenerate, through the assessed pipelines of the ``study`` command;
for every estimate the coverage of its reported 95 % interval, the refusals, the warnings, the answers more than
50 % off with and without a warning, and per row whether it meets the contract (95 +- 3 % with enough draws, or a
warning on every answer outside its interval). About 50 s of CPU with the default counts.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from study.experiments.coverage import COUNTS, coverage_study
from study.experiments.engine import add_engine_arguments, engine_from_args
from study.io import write_csv
from study.output.values import write_values


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for k, v in COUNTS.items():
        ap.add_argument(f"--{k}", type=int, default=v, help=f"cases per kind ({k}; default {v})")
    ap.add_argument("--out", default="results/tables")
    ap.add_argument("--no-values", action="store_true", help="do not write results/values/coverage.json")
    add_engine_arguments(ap)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    with engine_from_args(args) as engine:
        df, vals = coverage_study(counts={k: getattr(args, k) for k in COUNTS}, engine=engine)
    write_csv(Path(args.out) / "coverage.csv", df, float_format="%.6g")
    if not args.no_values:
        write_values("coverage", vals)
    print(f"coverage: {len(df)} rows, off50_unwarned {vals['off50_unwarned_total']['value']}, coverage "
          f"{vals['coverage_min']['value']:.3f}-{vals['coverage_max']['value']:.3f}, kinds neither in the band nor "
          f"warned {vals['kind_rows_failing']['value']} in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
