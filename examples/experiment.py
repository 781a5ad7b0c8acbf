"""Experiment 1 of Sec. VII in simulation: self-calibrate both cameras, then drive the tool to the object by the
pose-based visual control of Sec. V; with the fast analytic observer (exact projection plus seeded 0.1 px noise).

The same on the command line: ``study experiment 1 --observer analytic --seed 3 --noise-px 0.1 --out DIR``.

    python examples/experiment.py [OUT_DIR]
"""
import sys
from pathlib import Path

from study.experiments.visual_control import run_experiment, write_run

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
rows, summary = run_experiment(1, seed=3, noise_px=0.1, observer="analytic")
print(f"converged: {summary['converged']} after {summary['steps']} control steps")
print(f"final error: {summary['final_position_error_mm']:.2f} mm, {summary['final_orientation_error_deg']:.2f} deg")
write_run(rows, summary, out / "trajectory.csv", out / "summary.json")
print("wrote", out / "trajectory.csv", "and", out / "summary.json")
