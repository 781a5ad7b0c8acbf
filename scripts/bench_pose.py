#!/usr/bin/env python
"""Timings of the batched pose estimators -> results/bench/pose.csv (per call and per item)."""
import argparse
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    import pandas as pd

    from study.geometry import sensitivity as sens
    from study.io import write_csv
    from study.geometry.pose import line_direction, rotation_from_parallels
    from study.experiments.pose import load_rig, sample_lines, sample_parallels, study_rng

    rig = load_rig(args.spec)
    ls = sample_lines(rig, 3000)
    _, x1, y1, *_ = sample_parallels(rig, 5, 1000, study_rng(rig, "parallels"))
    cases = {
        "line_direction": (lambda: line_direction(ls.points1, ls.points2, rig.cameras[0].intrinsics, rig.cameras[1].intrinsics, rig.R_12, 0.0), 3000),
        "direction_jacobian": (lambda: sens.direction_jacobian(ls.points1, ls.points2, rig.cameras[0].intrinsics, rig.cameras[1].intrinsics, rig.R_12), 3000),
        "rotation_from_parallels_svd_m5": (lambda: rotation_from_parallels(x1, y1, rig.cameras[0].intrinsics, "svd"), 1000),
        "rotation_from_parallels_paper_m5": (lambda: rotation_from_parallels(x1, y1, rig.cameras[0].intrinsics, "paper"), 1000),
    }
    rows = []
    for name, (fn, n) in cases.items():
        fn()
        best = min(_time(fn) for _ in range(args.repeat))
        rows.append({"case": name, "batch": n, "best_s": best, "per_item_us": best / n * 1e6})
    write_csv("results/bench/pose.csv", pd.DataFrame(rows))


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
