"""Experiment 1 (Sec. VII-A) in simulation, rendered observer: results/tables/exp1_trajectory.csv,
results/tables/exp1_summary.json and the exp1_* / settings values of results/values/experiments.json."""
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

    rows, s = run_experiment(1, observer=args.observer)
    write_outputs(rows, s, f"{args.out_dir}/exp1_trajectory.csv", f"{args.out_dir}/exp1_summary.json")
    note = f"Experiment 1, {s['observer']} observer, seed {s['seed']}, {s['noise_px']} px feature noise"
    st = s["settings"]
    write_values("experiments", {
        "exp1_converged": {"value": bool(s["converged"]), "note": note},
        "exp1_steps": {"value": int(s["steps"]), "note": note + ": control steps executed"},
        "exp1_final_position_error_mm": {"value": round(s["final_position_error_mm"], 3), "note": note + ": |tool end point - object centre|"},
        "exp1_final_orientation_error_deg": {"value": round(s["final_orientation_error_deg"], 3), "note": note + ": geodesic angle to the desired pose"},
        "exp1_R12_error_deg": {"value": round(s["R_12_error_deg"], 3), "note": "1R2 from the object's parallels at start-up vs truth"},
        "k_theta": {"value": st["k_theta"], "note": "(39), Sec. VII-A"},
        "k_s_mm": {"value": st["k_s_mm"], "note": "(42) as a constant step length, first three steps"},
        "Kp": {"value": st["Kp"], "note": "diagonal of Kp in (46), (70); Ki = Kd = 0"},
        "step_limit_mm": {"value": st["step_limit_mm"], "note": "translation per step limited to this"},
        "low_pass_alpha": {"value": st["low_pass_alpha"], "note": "first-order filter of the cross-ratio distance (our choice)"},
    })
    print(f"exp1: converged={s['converged']} steps={s['steps']} pos={s['final_position_error_mm']:.3f} mm "
          f"ori={s['final_orientation_error_deg']:.3f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
