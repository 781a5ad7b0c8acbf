"""CI accuracy regression reference of the calibration study: results/reference/calibration.json.

A reduced run (study.experiments.calibration.REFERENCE: 8 views of C1 at sigma 0.5 px, 200 closed-form and bound
trials; 10 refined trials of 12 views at 0.2 px; fixed seeds) through the same study code; tests/test_reference_calibration.py
recomputes it and compares every metric within its tolerance."""
from __future__ import annotations

import argparse

from study.experiments.calibration import REFERENCE, reference_metrics
from study.io import write_json
from study.world.specs import load_spec


def tolerances(metrics: dict) -> dict:
    tol = {}
    for k in metrics:
        if k.endswith("_valid"):
            tol[k] = {"abs": 0}
        elif k == "noise_free_max_rel_error":
            tol[k] = {"abs": 1e-9}  # must stay at rounding level
        elif k.startswith("ml4_"):
            # the refinement stops when the next step's predicted decrease is below ftol = 1e-6 of the cost:
            # 1.4e-5 standard errors from the optimum here; rounding that changes the number of iterations on
            # another machine moves these RMS values by up to ~1e-5 relative
            tol[k] = {"rel": 5e-5}
        else:
            tol[k] = {"rel": 1e-6}  # deterministic seeds: only BLAS/libm/SIMD rounding may differ
    return tol


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/reference/calibration.json")
    args = ap.parse_args(argv)
    c1 = load_spec("scenes/calibration_c1.toml")
    c1sq = load_spec("scenes/calibration_c1_square.toml")
    m = reference_metrics(c1, c1sq)
    write_json(args.out, {"metrics": m, "tolerances": tolerances(m),
                          "seeds": {"calibration_c1": c1.seed, "calibration_c1_square": c1sq.seed,
                                    "cells": "default_rng([spec seed, n_views, 0]) poses, "
                                             "default_rng([spec seed, n_views, 0, round(1000 sigma)]) noise"},
                          "note": f"reduced calibration study {REFERENCE}; relative tolerance 1e-6 covers BLAS and libm "
                                  "rounding between machines, far below any change of the estimators"})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
