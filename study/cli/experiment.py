"""``study experiment {1,2} [--spec FILE] [--seed N] [--noise-px S] [--observer rendered|analytic] [--plot] --out DIR``
(Sec. VII).

Runs Experiment 1 (pose-based approach with a rectangle tool) or Experiment 2 (a bar tool, pose-based
against position-based) in simulation from the scene spec ``scenes/experiment{1,2}.toml`` (shipped with the
package), or from ``--spec FILE`` (a scene spec of kind ``experiment1`` / ``experiment2``; the number may then be
left out), and writes

* ``DIR/trajectory.csv``: one row per control step (and per method for Experiment 2, column ``method``):
  ``step``, the tool point ``x_mm, y_mm, z_mm`` in the robot frame W_r, ``roll_deg, pitch_deg, yaw_deg``
  (W_r fixed axes, R = Rz Ry Rx), the estimated (``est_distance_mm``, low-pass filtered) and true
  (``true_distance_mm``) tool-to-object distance, and what the figures need (desired angles, image
  distances, estimated and true directions, tool direction, errors, quaternion ``qx..qw``);
* ``DIR/summary.json``: ``converged``, ``steps``, ``final_position_error_mm``,
  ``final_orientation_error_deg`` (for Experiment 2 the same under ``pose_based`` and ``position_based``),
  the calibration results and the settings; a quantity never estimated is ``null`` (never NaN);
* with ``--plot``, the run's figures (Fig. 7 of the paper for Experiment 1, Fig. 8 for Experiment 2) as
  ``DIR/*.png`` and ``DIR/*.pdf``.

``DIR`` is written as a whole (:class:`study.io.OutputFolder`): a rerun replaces an earlier run's folder, an
interrupted run leaves nothing, and a folder holding files this package did not write is refused.

Progress goes to stderr (``--quiet``: none; an error during the run is then the only line); stdout gets one JSON object: the summary's headline (``experiment``, ``converged``,
``steps``, the final errors, per method for Experiment 2), ``out``, ``files`` and ``warnings``.

``--observer rendered`` (default) renders both cameras at every step and detects the features;
``analytic`` projects them exactly and adds ``--noise-px`` Gaussian noise (fast). Bad input exits with
status 2 and one line on stderr.
"""
from __future__ import annotations

import argparse

EPILOG = """input: none (the shipped scene spec scenes/experiment{1,2}.toml), or --spec FILE (TOML, kind experiment1/2)
output: DIR/trajectory.csv, DIR/summary.json (+ figures with --plot); stdout {"experiment", "converged", "steps",
  "final_position_error_mm", "final_orientation_error_deg", "out", "files", "warnings"}; progress on stderr
examples (the fast analytic observer; drop --observer for the rendered one, the default):
$ study experiment 1 --observer analytic --seed 3 --out run1
$ study experiment 2 --observer analytic --plot --quiet --out run2"""

HEADLINE = ("converged", "steps", "final_position_error_mm", "final_orientation_error_deg")


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.add_argument("number", type=int, choices=(1, 2), nargs="?", default=None,
                        help="experiment of Sec. VII (optional with --spec)")
    parser.add_argument("--spec", metavar="FILE", default=None,
                        help="a scene spec (TOML) of kind experiment1 or experiment2 instead of the shipped one")
    parser.add_argument("--seed", type=int, default=None, help="seed of every random draw (default: the spec's)")
    parser.add_argument("--noise-px", type=float, default=None, metavar="S",
                        help="Gaussian feature noise per image coordinate in px (default: the spec's noise_px)")
    parser.add_argument("--observer", choices=("rendered", "analytic"), default="rendered",
                        help="rendered images + feature detection (default), or exact projection + noise")
    parser.add_argument("--plot", action="store_true", help="also write the run's figures into DIR")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr (errors only)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory")


_QUIET = False


def _progress(msg: str) -> None:
    import sys

    if not _QUIET:
        sys.stderr.write(msg + "\n")
        sys.stderr.flush()


def run(args: argparse.Namespace) -> int:
    import math
    import os
    import sys
    import time

    from study.cli.checks import emit
    from study.errors import InputError
    from study.io import OutputFolder, shown

    global _QUIET
    _QUIET = bool(args.quiet)
    if args.noise_px is not None and not (math.isfinite(args.noise_px) and args.noise_px >= 0):
        raise InputError(f"--noise-px: expected a non-negative number of pixels, got {args.noise_px}")
    if args.seed is not None and args.seed < 0:
        raise InputError(f"--seed: expected a non-negative integer, got {args.seed}")
    spec = None
    number = args.number
    if args.spec is not None:
        from pathlib import Path

        from study.world.specs import load_spec
        from study.world.workcell import ExperimentSpec

        if not Path(args.spec).is_file():
            raise InputError(f"--spec {shown(args.spec)}: no such file")
        spec = load_spec(Path(args.spec))
        if not isinstance(spec, ExperimentSpec):
            raise InputError(f"--spec {shown(args.spec)}: expected a scene spec of kind experiment1 or experiment2")
        if number is not None and number != spec.number:
            raise InputError(f"--spec {shown(args.spec)}: is experiment {spec.number}, not {number}")
        number = spec.number
    if number is None:
        raise InputError("experiment: give the experiment number (1 or 2) or --spec FILE")
    folder = OutputFolder(args.out, "experiment")  # checked before the run; written as a whole at its end
    if args.observer == "rendered":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

    from study.cli.main import guard_sigint
    from study.errors import StudyError
    from study.experiments.visual_control import run_experiment, write_run

    opts = "".join(f", {k} {v}" for k, v in (("--seed", args.seed), ("--noise-px", args.noise_px)) if v is not None)
    src = f" from {shown(args.spec)}" if args.spec else ""
    _progress(f"study experiment {number}: self-calibration and control loop ({args.observer} observer{opts}){src} ...")
    t0 = time.perf_counter()
    try:
        guard_sigint()
        rows, summary = run_experiment(number, seed=args.seed, noise_px=args.noise_px, observer=args.observer, spec=spec)
    except StudyError as exc:  # e.g. the self-calibration fails under a large --noise-px: say which run
        raise type(exc)(f"experiment {number} ({args.observer} observer{opts}): {exc}") from None
    guard_sigint()
    _progress(f"study experiment {number}: {summary['steps']} control steps in {time.perf_counter() - t0:.1f} s")
    files = ["trajectory.csv", "summary.json"]
    with folder as out:
        write_run(rows, summary, out / "trajectory.csv", out / "summary.json")
        if args.plot:
            import pandas as pd

            from study.experiments.visual_control import load_experiment
            from study.output.experiment_figures import fig7_figures, fig8_figures
            from study.output.figures import save_figure

            _progress(f"study experiment {number}: figures ...")
            df = pd.read_csv(out / "trajectory.csv")
            sp = spec if spec is not None else load_experiment(number)
            figs = (fig7_figures if number == 1 else fig8_figures)(df, sp)
            for stem, fig in figs.items():
                save_figure(fig, out / stem)
                files += [f"{stem}.png", f"{stem}.pdf"]
    _progress(f"study experiment {number}: wrote {', '.join(files)} to {shown(folder.given)}")
    head: dict = {"experiment": number}
    if number == 1:
        head.update({k: summary[k] for k in HEADLINE})
    else:
        head.update({k: summary[k] for k in ("converged",)})
        for m in ("pose_based", "position_based"):
            head[m] = {k: summary[m][k] for k in HEADLINE}
    from study.io import finite_or_null

    head.update({"observer": args.observer, "out": str(folder.given), "files": files, "warnings": []})
    sys.stdout.write(emit(finite_or_null(head), "experiment"))
    return 0
