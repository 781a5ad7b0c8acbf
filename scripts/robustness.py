"""Robustness sweep (analytic observer, >= 50 seeds per cell): results/tables/robustness.csv and the
robust_* values. Experiment 2's geometry for both methods against pixel noise, intrinsic and extrinsic
calibration error; Experiment 1 (pose-based) at 0.1/0.2 px and with C1 misaligned from W_r."""
from __future__ import annotations

import argparse


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--base-seed", type=int, default=5000)
    p.add_argument("--out", default="results/tables/robustness.csv")
    args = p.parse_args()
    import pandas as pd

    from study.experiments import load_experiment
    from study.io import write_csv
    from study.robustness import LEVELS, sweep
    from study.values import write_values

    def say(msg: str) -> None:
        print(msg, flush=True)

    rows = sweep(load_experiment(2), args.seeds, args.base_seed, progress=say)
    rows += sweep(load_experiment(1), args.seeds, args.base_seed,
                  axes={"noise": (0.1, 0.2), "extrinsic": (1.0, 2.0)}, methods=("pose_based",), progress=say)
    df = pd.DataFrame(rows)
    write_csv(args.out, df)

    def cell(exp: int, axis: str, level: float, method: str) -> pd.Series:
        return df[(df.experiment == exp) & (df.axis == axis) & (df.level == level) & (df.method == method)].iloc[0]

    vals = {}
    n = args.seeds
    for method in ("pose_based", "position_based"):
        for axis, level, tag in (("noise", 0.2, "noise_0p2px"), ("noise", 1.0, "noise_1px"),
                                 ("intrinsic", 0.01, "intrinsic_1pct"), ("extrinsic", 1.0, "extrinsic_1deg")):
            c = cell(2, axis, level, method)
            base = f"Experiment 2 geometry, analytic observer, {n} seeds, {axis} = {level} {c.unit}, {method}"
            vals[f"robust_{tag}_{method}_pos_median_mm"] = {"value": round(float(c.pos_median_mm), 3), "note": base}
            vals[f"robust_{tag}_{method}_ori_median_deg"] = {"value": round(float(c.ori_median_deg), 3), "note": base}
            vals[f"robust_{tag}_{method}_accept_frac"] = {"value": round(float(c.accept_frac), 3),
                                                         "note": base + ": fraction converged with <= 2 mm and <= 1 deg"}
    for level, tag in ((0.1, "0p1px"), (0.2, "0p2px")):
        c = cell(1, "noise", level, "pose_based")
        base = f"Experiment 1, pose-based, analytic observer, {n} seeds, {level} px"
        vals[f"robust_exp1_{tag}_accept_frac"] = {"value": round(float(c.accept_frac), 3),
                                                  "note": base + ": fraction converged with <= 2 mm and <= 1 deg"}
        vals[f"robust_exp1_{tag}_pos_p90_mm"] = {"value": round(float(c.pos_p90_mm), 3), "note": base}
        vals[f"robust_exp1_{tag}_ori_p90_deg"] = {"value": round(float(c.ori_p90_deg), 3), "note": base}
    c = cell(1, "extrinsic", 2.0, "pose_based")
    vals["robust_exp1_c1_misaligned_2deg_ori_median_deg"] = {
        "value": round(float(c.ori_median_deg), 3),
        "note": f"Experiment 1, pose-based, C1 rotated 2 deg from W_r's axes (1R_r assumed aligned), {n} seeds"}
    vals["robust_seeds_per_cell"] = {"value": n, "note": "seeds per robustness cell"}
    write_values("experiments", vals)
    print(df[["experiment", "axis", "level", "method", "accept_frac", "pos_median_mm", "ori_median_deg"]].to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
