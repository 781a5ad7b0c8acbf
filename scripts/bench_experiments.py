#!/usr/bin/env python
"""Timings of the visual-control loop -> results/bench/experiments.csv (best of a few repeats)."""
import argparse
import os
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pandas as pd

    from study.experiments.visual_control import RunConfig, load_experiment, run_pose_based, run_position_based, self_calibrate
    from study.io import write_csv
    from study.world.observers import AnalyticObserver, RenderedObserver

    s1, s2 = load_experiment(1), load_experiment(2)
    cfg = RunConfig(seed=1, noise_px=0.15)
    ob = AnalyticObserver(s1.scene, 0.15, 0)
    cases = {
        "exp1_pose_based_run_analytic": lambda: run_pose_based(s1, cfg),
        "exp2_pose_based_run_analytic": lambda: run_pose_based(s2, cfg),
        "exp2_position_based_run_analytic": lambda: run_position_based(s2, cfg),
        "self_calibration_30_views_analytic": lambda: self_calibrate(s1, s1.scene, ob, 0, 1),
    }
    rows = []
    for name, fn in cases.items():
        fn()
        best = min(_time(fn) for _ in range(args.repeat))
        rows.append({"case": name, "best_s": best})
    with RenderedObserver(s1.scene, 0.15, 0) as rob:
        rob.observe(s1.start_H)
        best = min(_time(lambda: rob.observe(s1.start_H)) for _ in range(args.repeat))
    rows.append({"case": "rendered_observation_two_cameras", "best_s": best})
    write_csv("results/bench/experiments.csv", pd.DataFrame(rows))


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


if __name__ == "__main__":
    main()
