"""``study experiment {1,2} [--seed N] [--noise-px S] [--observer rendered|analytic] --out DIR`` (Sec. VII).

Runs Experiment 1 (pose-based approach with a rectangle tool) or Experiment 2 (a bar tool, pose-based
against position-based) in simulation from the scene spec ``scenes/experiment{1,2}.toml`` (shipped with the package) and writes

* ``DIR/trajectory.csv``: one row per control step (and per method for Experiment 2, column ``method``):
  ``step``, the tool point ``x_mm, y_mm, z_mm`` in the robot frame W_r, ``roll_deg, pitch_deg, yaw_deg``
  (W_r fixed axes, R = Rz Ry Rx), the estimated (``est_distance_mm``, low-pass filtered) and true
  (``true_distance_mm``) tool-to-object distance, and what the figures need (desired angles, image
  distances, estimated and true directions, tool direction, errors, quaternion ``qx..qw``);
* ``DIR/summary.json``: ``converged``, ``steps``, ``final_position_error_mm``,
  ``final_orientation_error_deg`` (for Experiment 2 the same under ``pose_based`` and ``position_based``),
  the calibration results and the settings; a quantity never estimated is ``null`` (never NaN).

``--observer rendered`` (default) renders both cameras at every step and detects the features;
``analytic`` projects them exactly and adds ``--noise-px`` Gaussian noise (fast). Bad input exits with
status 2 and one line on stderr.
"""
from __future__ import annotations

import argparse


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.add_argument("number", type=int, choices=(1, 2), help="experiment of Sec. VII")
    parser.add_argument("--seed", type=int, default=None, help="seed of every random draw (default: the spec's)")
    parser.add_argument("--noise-px", type=float, default=None, metavar="S",
                        help="Gaussian feature noise per image coordinate in px (default: the spec's noise_px)")
    parser.add_argument("--observer", choices=("rendered", "analytic"), default="rendered",
                        help="rendered images + feature detection (default), or exact projection + noise")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")


def run(args: argparse.Namespace) -> int:
    import math
    import os

    from study.cli.checks import output_dir
    from study.errors import InputError

    if args.noise_px is not None and not (math.isfinite(args.noise_px) and args.noise_px >= 0):
        raise InputError(f"--noise-px: expected a non-negative number of pixels, got {args.noise_px}")
    if args.seed is not None and args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    out = output_dir(args.out)
    if args.observer == "rendered":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

    from study.errors import StudyError
    from study.experiments.visual_control import run_experiment, write_run

    try:
        rows, summary = run_experiment(args.number, seed=args.seed, noise_px=args.noise_px, observer=args.observer)
    except StudyError as exc:  # e.g. the self-calibration fails under a large --noise-px: say which run
        opts = "".join(f", {k} {v}" for k, v in (("--seed", args.seed), ("--noise-px", args.noise_px)) if v is not None)
        raise type(exc)(f"experiment {args.number} ({args.observer} observer{opts}): {exc}") from None
    write_run(rows, summary, out / "trajectory.csv", out / "summary.json")
    keys = ("converged", "steps", "final_position_error_mm", "final_orientation_error_deg")
    if args.number == 1:
        print(" ".join(f"{k}={summary[k]}" for k in keys))
    else:
        for m in ("pose_based", "position_based"):
            print(m + ": " + " ".join(f"{k}={summary[m][k]}" for k in keys))
    return 0
