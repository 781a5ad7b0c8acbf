"""Experiment 1 (Sec. VII-A) or 2 (Sec. VII-B, pose-based against position-based) in simulation, rendered
observer: results/tables/exp{N}_trajectory.csv, results/tables/exp{N}_summary.json and the exp{N}_* values of
results/values/experiments.json."""
from __future__ import annotations

import argparse

from study.experiments.visual_control import experiment_values, load_experiment, run_experiment, write_run
from study.output.values import write_values


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--number", type=int, choices=(1, 2), required=True)
    p.add_argument("--observer", choices=("rendered", "analytic"), default="rendered")
    p.add_argument("--out-dir", default="results/tables")
    args = p.parse_args()
    n = args.number
    rows, s = run_experiment(n, observer=args.observer, spec=load_experiment(n))
    write_run(rows, s, f"{args.out_dir}/exp{n}_trajectory.csv", f"{args.out_dir}/exp{n}_summary.json")
    write_values("experiments", experiment_values(s))
    for m, r in ([("pose_based", s)] if n == 1 else [(m, s[m]) for m in ("pose_based", "position_based")]):
        print(f"exp{n} {m}: converged={r['converged']} steps={r['steps']} pos={r['final_position_error_mm']:.3f} mm "
              f"ori={r['final_orientation_error_deg']:.3f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
