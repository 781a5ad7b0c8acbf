"""CI accuracy regression reference of the visual-control experiments: results/reference/experiments.json
(a reduced run, a few seconds: Experiment 1 pose-based and Experiment 2 both methods, 3 fixed seeds,
analytic observer)."""
from __future__ import annotations


def main() -> int:
    from study.io import write_json
    from study.experiments.robustness import REFERENCE_SEEDS, reference_metrics

    m = reference_metrics()
    tol = {}
    for k in m:
        if k.endswith("_pos_mean_mm"):
            tol[k] = {"abs": 0.25}
        elif k.endswith("_ori_mean_deg"):
            tol[k] = {"abs": 0.15}
        elif k.endswith("_steps_mean"):
            tol[k] = {"abs": 2.0}
        else:
            tol[k] = {"abs": 0.0}
    write_json("results/reference/experiments.json", {
        "metrics": m, "tolerances": tol, "seeds": list(REFERENCE_SEEDS),
        "note": "study.experiments.robustness.reference_metrics(): means over the seeds of the final position/orientation "
                "errors, steps and converged fraction; analytic observer at the specs' noise_px. The loops "
                "are deterministic; tolerances allow a different branch at a threshold on another BLAS."})
    print(m)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
