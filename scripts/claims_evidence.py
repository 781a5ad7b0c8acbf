"""Sec. VI-A's calibrated values judged on a distribution (:func:`study.experiments.claims_evidence.evidence_study`):
the model-4 closed form over seeded trials of C1 and C2 at 20 views, 0.2 px, and the paper's own kx/ky.

Writes results/tables/claims_calibration_{trials,summary}.csv and claims_parallelism_screen{,_summary}.csv (one row per trial, with its seeds; one per cell) and values of area
``evidence`` (results/values/evidence.json).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from study.experiments.claims_evidence import TRIALS, evidence_study
from study.io import write_csv
from study.output.values import write_values
from study.world.specs import load_spec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/tables")
    ap.add_argument("--trials", type=int, default=TRIALS)
    args = ap.parse_args(argv)
    cams = {"c1": load_spec("scenes/calibration_c1.toml"), "c2": load_spec("scenes/calibration_c2.toml")}
    tables, vals = evidence_study(cams, args.trials)
    for name, df in tables.items():
        write_csv(Path(args.out) / f"{name}.csv", df, float_format="%.6g")
    write_values("evidence", vals, replace=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
