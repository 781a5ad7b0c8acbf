#!/usr/bin/env python
"""Relative-rotation error of Sec. IV-A against pixel noise and lines per group, SVD vs the paper's (28)-(29).

Writes results/tables/pose_relative_rotation.csv and pose values; the figure is drawn from the table by
scripts/fig_pose_relative_rotation.py.
"""
import argparse


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--trials", type=int, default=400)
    args = ap.parse_args()

    import numpy as np

    from study.errors import StudyError
    from study.io import write_csv
    from study.pose import rotation_from_parallels
    from study.pose_study import load_rig, relative_rotation_study, sample_parallels
    from study.values import write_values

    rig = load_rig(args.spec)
    sigmas = [0.1, 0.2, 0.5, 1.0, 2.0]
    ms = [2, 3, 5, 10]
    df = relative_rotation_study(rig, sigmas, ms, args.trials)
    df.insert(0, "seed", rig.seed)
    write_csv("results/tables/pose_relative_rotation.csv", df)

    # smallest group size the estimator accepts, and exactness without noise
    _, x1, y1, x2, y2, R1w, _ = sample_parallels(rig, 2, 50, rig.rng("parallels"))
    from scipy.spatial.transform import Rotation
    E = rotation_from_parallels(x1, y1, rig.K1)
    exact = float(np.degrees(Rotation.from_matrix(np.swapaxes(E, -1, -2) @ R1w).magnitude()).max())
    try:
        rotation_from_parallels(x1[:, :1], y1[:, :1], rig.K1)
        min_lines = 1
    except StudyError:
        min_lines = 2
    t = df.set_index(["lines_per_group", "sigma_px", "method"])
    vals = {"min_lines_per_group": {"value": min_lines, "note": "rotation_from_parallels rejects one line per "
                                    "group and recovers R exactly from two"},
            "rotation_noise_free_error_deg": {"value": exact, "note": "max R_1w error, 50 rectangles, no noise"}}
    for m in (2, 10):
        for meth in ("svd", "paper"):
            vals[f"R12_median_deg_m{m}_sigma0p5_{meth}"] = {
                "value": float(t.loc[(m, 0.5, meth), "R12_median_deg"]),
                "note": f"median 1R2 error, {m} lines per group, 0.5 px noise, method {meth}"}
    write_values("pose", vals)


if __name__ == "__main__":
    main()
