#!/usr/bin/env python
"""Check the first-order models of Sec. VI against Monte Carlo: line pose (51)+(57) and cross ratio (67)/(69).

Writes results/tables/sensitivity_linearization_line.csv, results/tables/sensitivity_linearization_cross_ratio.csv
and sensitivity values; scripts/fig_sensitivity_linearization.py draws the figure from the tables.
"""
import argparse


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--trials", type=int, default=60, help="noise draws per line")
    ap.add_argument("--cr-trials", type=int, default=2000, help="noise draws per cross-ratio geometry")
    args = ap.parse_args()

    import numpy as np

    from study.io import write_csv
    from study.pose_study import cross_ratio_study, line_direction_study, load_rig
    from study.values import write_values

    rig = load_rig(args.spec)
    _, line = line_direction_study(rig, [0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0], args.trials)
    line.insert(0, "seed", rig.seed)
    write_csv("results/tables/sensitivity_linearization_line.csv", line)
    cr = []
    for step in (2.5, 5.0, 10.0, 25.0):
        c = cross_ratio_study(rig, [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0], [30.0, 50.0, 100.0, 150.0, 200.0], step, args.cr_trials)
        c.insert(0, "step_mm", step)
        cr.append(c)
    import pandas as pd
    cr = pd.concat(cr, ignore_index=True)
    cr.insert(0, "seed", rig.seed)
    write_csv("results/tables/sensitivity_linearization_cross_ratio.csv", cr)

    # where does the first-order model hold (MC RMS within 10 % of the prediction)?
    def limit(x, ratio):
        ok = np.abs(ratio - 1) <= 0.1
        bad = ~ok & np.isfinite(ratio)
        return float(np.min(x[bad])) if bad.any() else float(np.max(x))

    lin_line = limit(line.predicted_rms_deg.to_numpy(), line.mc_over_predicted.to_numpy())
    crv = cr[cr.failed == 0]
    lin_cr = limit(crv.pred67_rms_rel.to_numpy(), crv.mc_over_pred67.to_numpy())
    small = cr[(cr.pred67_rms_rel < 0.05) & (cr.r_px < 0.1 * cr.r_de_px) & (cr.failed == 0)]
    mid = cr[(cr.pred67_rms_rel < 0.05) & (cr.r_px >= 0.2 * cr.r_de_px) & (cr.failed == 0)]
    write_values("sensitivity", {
        "line_linear_limit_deg": {"value": lin_line, "note": "smallest first-order RMS direction error (deg) at "
                                  "which the Monte-Carlo RMS departs from (51)+(57) by more than 10 %"},
        "cr_linear_limit_rel": {"value": lin_cr, "note": "smallest first-order relative distance error at which "
                                "the Monte-Carlo RMS departs from (67) by more than 10 %"},
        "cr_eq69_ratio_median": {"value": float(np.median(small.mc_over_pred69)), "note": "median MC / (69) RMS "
                                 f"over {len(small)} geometries with r < 0.1 r_de where (67) predicts < 5 %"},
        "cr_eq69_ratio_median_r_ge_0p2_rde": {"value": float(np.median(mid.mc_over_pred69)), "note": "the same for "
                                              "r >= 0.2 r_de: (69) underestimates when r is not << r_de"},
        "cr_eq67_ratio_median": {"value": float(np.median(cr[(cr.pred67_rms_rel < 0.05) & (cr.failed == 0)].mc_over_pred67)),
                                 "note": "median MC / (67) RMS where (67) predicts < 5 %"},
    })


if __name__ == "__main__":
    main()
