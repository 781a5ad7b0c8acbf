"""Sec. V and VII statements checked by simulated runs (:func:`study.experiments.claims_control.control_claims`):
the stop rule as printed, the step limit, unknown object sizes, point-correspondence errors, the gains, the
start-up 1R2, C1's alignment, Fig. 7(c)/(d).

Writes results/tables/claims_control.csv (one row per run), results/tables/claims_control_summary.csv (one row per
cell) and values of area ``claims``.
"""
from __future__ import annotations

import argparse

from study.experiments.claims_control import SEED0, SEEDS, control_claims
from study.io import write_csv
from study.output.values import write_values


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=SEEDS)
    ap.add_argument("--seed0", type=int, default=SEED0)
    ap.add_argument("--out", default="results/tables/claims_control.csv")
    ap.add_argument("--summary", default="results/tables/claims_control_summary.csv")
    args = ap.parse_args(argv)
    df, summary, vals = control_claims(args.seeds, args.seed0, progress=lambda m: print(m, flush=True))
    write_csv(args.out, df, float_format="%.6g")
    write_csv(args.summary, summary, float_format="%.6g")
    write_values("claims", vals)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
