"""Benchmark: closed-form four-parameter calibrations per second, vectorized across trials (12 views each),
on one core. Writes results/bench/calibration.csv (not asserted anywhere: timings depend on the machine)."""
from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import pandas as pd

from study.geometry.calibration import calibrate
from study.io import write_csv
from study.world.specs import load_spec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="results/bench/calibration.csv")
    args = ap.parse_args(argv)
    seq = load_spec("scenes/calibration_c1.toml")
    rng = np.random.default_rng([seq.seed, 7])
    R, t = seq.sample(12 * 500, rng)
    base = seq.project(R, t).reshape(500, 12, 4, 2)
    uv = np.tile(base, (args.trials // 500, 1, 1, 1)) + rng.normal(0, 0.2, (args.trials // 500 * 500, 12, 4, 2))
    rows = []
    for model in (4, 3, 1):
        calibrate(uv[:1000], model, principal_point=(seq.camera.u0, seq.camera.v0))  # warm-up
        best = np.inf
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = calibrate(uv, model, principal_point=(seq.camera.u0, seq.camera.v0))
            best = min(best, time.perf_counter() - t0)
        rows.append({"benchmark": f"closed_form_model{model}", "trials": len(uv), "views_per_trial": 12,
                     "best_of": args.repeats, "seconds": best, "calibrations_per_s": len(uv) / best,
                     "valid_frac": float(res.valid.mean()), "threads": os.environ.get("OMP_NUM_THREADS", ""),
                     "machine": platform.machine(), "python": platform.python_version(), "numpy": np.__version__})
    write_csv(args.out, pd.DataFrame(rows))
    for r in rows:
        print(f"{r['benchmark']}: {r['calibrations_per_s']:.0f} calibrations/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
