"""Experiment 2 (Sec. VII-B) in simulation, rendered observer, pose-based against position-based:
results/tables/exp2_trajectory.csv, results/tables/exp2_summary.json and the exp2_* values."""
from __future__ import annotations

import argparse
import os


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--observer", choices=("rendered", "analytic"), default="rendered")
    p.add_argument("--out-dir", default="results/tables")
    args = p.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    from study.cli_experiment import write_outputs
    from study.experiments import run_experiment
    from study.values import write_values

    rows, s = run_experiment(2, observer=args.observer)
    write_outputs(rows, s, f"{args.out_dir}/exp2_trajectory.csv", f"{args.out_dir}/exp2_summary.json")
    vals = {}
    for m in ("pose_based", "position_based"):
        r = s[m]
        note = f"Experiment 2 ({m.replace('_', '-')}), {r['observer']} observer, seed {r['seed']}, {r['noise_px']} px"
        vals[f"exp2_{m}_converged"] = {"value": bool(r["converged"]), "note": note}
        vals[f"exp2_{m}_steps"] = {"value": int(r["steps"]), "note": note + ": control steps executed"}
        vals[f"exp2_{m}_final_position_error_mm"] = {"value": round(r["final_position_error_mm"], 3), "note": note}
        vals[f"exp2_{m}_final_orientation_error_deg"] = {"value": round(r["final_orientation_error_deg"], 3),
                                                         "note": note + ": angle between tool axis and -normal"}
    write_values("experiments", vals)
    for m in ("pose_based", "position_based"):
        r = s[m]
        print(f"exp2 {m}: converged={r['converged']} steps={r['steps']} pos={r['final_position_error_mm']:.3f} mm "
              f"ori={r['final_orientation_error_deg']:.3f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
