"""Robustness of the pose-based scheme and the position-based baseline (Experiment 2's geometry, analytic
observer): final position and orientation errors against pixel noise and calibration error.

Axes (each cell: ``seeds`` seeded runs of both methods; one seed fixes the pixel noise, the calibration
views, the calibration-error draws and the robot's execution noise of a run):

* ``noise``: feature noise ``sigma`` px; the pose-based loop self-calibrates at the same noise, the baseline
  has the spec's nominal calibration errors.
* ``intrinsic``: both methods use the true intrinsics with relative error ``e``
  (:func:`study.experiments.perturb_intrinsics`), noise at the spec's ``noise_px``.
* ``extrinsic``: the baseline's camera rotations are off by ``d`` degrees and their centres by
  ``EXTRINSIC_MM_PER_DEG * d`` mm; the pose-based method needs no extrinsics but assumes C1's axes parallel
  to W_r, so its C1 is physically rotated by the same ``d`` degrees (self-calibrated, nominal noise).

A run that raises a :class:`StudyError` (a failed calibration, a degenerate measurement) counts as failed.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from study.errors import StudyError
from study.experiments import ExperimentSpec, RunConfig, run_pose_based, run_position_based

EXTRINSIC_MM_PER_DEG = 5.0
LEVELS = {"noise": (0.0, 0.1, 0.2, 0.5, 1.0), "intrinsic": (0.0, 0.005, 0.01, 0.02, 0.05),
          "extrinsic": (0.0, 0.25, 0.5, 1.0, 2.0)}
UNITS = {"noise": "px", "intrinsic": "relative", "extrinsic": "deg"}


def run_config(spec: ExperimentSpec, axis: str, level: float, seed: int) -> RunConfig:
    """The :class:`RunConfig` of one run of a cell."""
    if axis == "noise":
        return RunConfig(seed=seed, noise_px=level)
    if axis == "intrinsic":
        return RunConfig(seed=seed, noise_px=spec.noise_px, intrinsic_error=level, baseline_intrinsic_error=level)
    if axis == "extrinsic":
        return RunConfig(seed=seed, noise_px=spec.noise_px, extrinsic_deg=level,
                         extrinsic_mm=EXTRINSIC_MM_PER_DEG * level, c1_misalignment_deg=level)
    raise ValueError(f"unknown axis {axis!r}")


def run_cell(spec: ExperimentSpec, axis: str, level: float, seeds: list[int], method: str) -> list[dict]:
    """One row per seed: ``converged, steps, final_position_error_mm, final_orientation_error_deg, failed``."""
    fn = run_pose_based if method == "pose_based" else run_position_based
    out = []
    for s in seeds:
        cfg = run_config(spec, axis, level, s)
        try:
            r = fn(spec, cfg).summary
            out.append({"seed": s, "failed": False, "converged": r["converged"], "steps": r["steps"],
                        "pos": r["final_position_error_mm"], "ori": r["final_orientation_error_deg"]})
        except StudyError as exc:
            out.append({"seed": s, "failed": True, "converged": False, "steps": 0, "pos": np.nan, "ori": np.nan,
                        "error": str(exc).splitlines()[0]})
    return out


def cell_stats(runs: list[dict], pos_tol: float = 2.0, ori_tol: float = 1.0) -> dict:
    """Summary of a cell: success fractions and error quantiles over the runs that completed."""
    ok = [r for r in runs if not r["failed"]]
    pos = np.array([r["pos"] for r in ok]) if ok else np.zeros(0)
    ori = np.array([r["ori"] for r in ok]) if ok else np.zeros(0)

    def q(x: np.ndarray, p: float) -> float:
        return float(np.percentile(x, p)) if x.size else np.nan

    acc = [r for r in ok if r["converged"] and r["pos"] <= pos_tol and r["ori"] <= ori_tol]
    return {"seeds": len(runs), "completed": len(ok),
            "converged_frac": sum(r["converged"] for r in ok) / len(runs),
            "accept_frac": len(acc) / len(runs),
            "pos_median_mm": q(pos, 50), "pos_p10_mm": q(pos, 10), "pos_p90_mm": q(pos, 90),
            "pos_max_mm": float(pos.max()) if pos.size else np.nan,
            "ori_median_deg": q(ori, 50), "ori_p10_deg": q(ori, 10), "ori_p90_deg": q(ori, 90),
            "ori_max_deg": float(ori.max()) if ori.size else np.nan,
            "steps_median": q(np.array([r["steps"] for r in ok], dtype=float), 50) if ok else np.nan}


def sweep(spec: ExperimentSpec, n_seeds: int, base_seed: int, axes: dict[str, tuple[float, ...]] | None = None,
          methods: tuple[str, ...] = ("pose_based", "position_based"),
          progress: Callable[[str], None] | None = None) -> list[dict]:
    """Rows ``{experiment, axis, level, unit, method, observer, ...cell_stats}`` for every cell;
    ``progress`` (e.g. ``print``) is told of each finished cell."""
    axes = LEVELS if axes is None else axes
    seeds = [base_seed + k for k in range(n_seeds)]
    rows = []
    for axis, levels in axes.items():
        for level in levels:
            for m in methods:
                st = cell_stats(run_cell(spec, axis, level, seeds, m))
                rows.append({"experiment": spec.number, "axis": axis, "level": level, "unit": UNITS[axis],
                             "method": m, "observer": "analytic", **st})
                if progress is not None:
                    progress(f"  robustness: experiment {spec.number}, {axis} {level:g}, {m}: "
                             f"accept {st['accept_frac']:.2f}")
    return rows


__all__ = ["EXTRINSIC_MM_PER_DEG", "LEVELS", "run_config", "run_cell", "cell_stats", "sweep", "reference_metrics"]


#: The reduced run of the CI accuracy regression (scripts/reference_experiments.py, tests/test_reference_experiments.py).
REFERENCE_SEEDS = (11, 12, 13)


def reference_metrics(seeds: tuple[int, ...] = REFERENCE_SEEDS) -> dict[str, float]:
    """Mean final errors and steps of Experiment 1 (pose-based) and Experiment 2 (both methods), analytic
    observer at the specs' noise, fixed seeds (a few seconds)."""
    from study.experiments import load_experiment

    out: dict[str, float] = {}
    for number, methods in ((1, ("pose_based",)), (2, ("pose_based", "position_based"))):
        spec = load_experiment(number)
        for m in methods:
            fn = run_pose_based if m == "pose_based" else run_position_based
            rs = [fn(spec, RunConfig(seed=s, noise_px=spec.noise_px)).summary for s in seeds]
            key = f"exp{number}_{m}"
            out[f"{key}_pos_mean_mm"] = float(np.mean([r["final_position_error_mm"] for r in rs]))
            out[f"{key}_ori_mean_deg"] = float(np.mean([r["final_orientation_error_deg"] for r in rs]))
            out[f"{key}_steps_mean"] = float(np.mean([r["steps"] for r in rs]))
            out[f"{key}_converged_frac"] = float(np.mean([r["converged"] for r in rs]))
    return out
