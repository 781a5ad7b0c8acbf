"""Experiment 2 (Sec. VII-B) in simulation, rendered observer, pose-based against position-based:
results/tables/exp2_trajectory.csv, results/tables/exp2_summary.json and the exp2_* values of
results/values/experiments.json."""
from __future__ import annotations

import argparse

from study.experiments.visual_control import experiment_values, load_experiment, run_experiment, write_run
from study.output.values import write_values


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--observer", choices=("rendered", "analytic"), default="rendered")
    p.add_argument("--out-dir", default="results/tables")
    args = p.parse_args()
    rows, s = run_experiment(2, observer=args.observer, spec=load_experiment(2))
    write_run(rows, s, f"{args.out_dir}/exp2_trajectory.csv", f"{args.out_dir}/exp2_summary.json")
    write_values("experiments", experiment_values(s))
    for m, r in ([("pose_based", s)] if 2 == 1 else [(m, s[m]) for m in ("pose_based", "position_based")]):
        print(f"exp2 {m}: converged={r['converged']} steps={r['steps']} pos={r['final_position_error_mm']:.3f} mm "
              f"ori={r['final_orientation_error_deg']:.3f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
