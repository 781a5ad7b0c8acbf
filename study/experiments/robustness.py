"""Robustness of the pose-based scheme and the position-based baseline (Experiment 2's geometry, analytic
observer): final position and orientation errors against pixel noise and calibration error.

Axes (each cell: ``seeds`` seeded runs of both methods; one seed fixes the pixel noise, the calibration
views, the calibration-error draws and the robot's execution noise of a run):

* ``noise``: feature noise ``sigma`` px; the pose-based loop self-calibrates at the same noise, the baseline
  has the spec's nominal calibration errors.
* ``intrinsic``: both methods use the true intrinsics with relative error ``e``
  (:func:`study.experiments.visual_control.perturb_intrinsics`), noise at the spec's ``noise_px``.
* ``extrinsic``: the baseline's camera rotations are off by ``d`` degrees and their centres by
  ``EXTRINSIC_MM_PER_DEG * d`` mm; the pose-based method needs no extrinsics but assumes C1's axes parallel
  to W_r, so its C1 is physically rotated by the same ``d`` degrees (self-calibrated, nominal noise).

A run that raises a :class:`StudyError` (a failed calibration, a degenerate measurement) counts as failed.
Every run (cell, seed) is one task of :mod:`study.experiments.engine` (:func:`run_one`), so the table is the
same whatever the number of workers.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np
import pandas as pd

from study.errors import StudyError
from study.experiments.engine import Engine
from study.experiments.visual_control import RunConfig, load_experiment, run_pose_based, run_position_based
from study.world.workcell import ExperimentSpec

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


def run_one(task: tuple[ExperimentSpec, str, float, str, int]) -> dict:
    """One seeded run ``(spec, axis, level, method, seed)``: ``{seed, failed, converged, steps, pos, ori}``
    (and ``error`` for a failed run). The task function of the sweep (:mod:`study.experiments.engine`)."""
    spec, axis, level, method, s = task
    fn = run_pose_based if method == "pose_based" else run_position_based
    try:
        r = fn(spec, run_config(spec, axis, level, s)).summary
        return {"seed": s, "failed": False, "converged": r["converged"], "steps": r["steps"],
                "pos": r["final_position_error_mm"], "ori": r["final_orientation_error_deg"]}
    except StudyError as exc:
        return {"seed": s, "failed": True, "converged": False, "steps": 0, "pos": np.nan, "ori": np.nan,
                "error": str(exc).splitlines()[0]}


def run_cell(spec: ExperimentSpec, axis: str, level: float, seeds: list[int], method: str,
             engine: Engine | None = None) -> list[dict]:
    """One row per seed: ``converged, steps, final_position_error_mm, final_orientation_error_deg, failed``."""
    return (engine or Engine(workers=1)).map(run_one, [(spec, axis, level, method, s) for s in seeds])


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


Cell = tuple[ExperimentSpec, str, float, str]  # (spec, axis, level, method)


def cells_of(spec: ExperimentSpec, axes: dict[str, tuple[float, ...]] | None = None,
             methods: tuple[str, ...] = ("pose_based", "position_based")) -> list[Cell]:
    """The cells ``(spec, axis, level, method)`` of ``axes`` (default :data:`LEVELS`) x ``methods``."""
    axes = LEVELS if axes is None else axes
    return [(spec, axis, level, m) for axis, levels in axes.items() for level in levels for m in methods]


def run_cells(cells: list[Cell], n_seeds: int | Sequence[int], base_seed: int, engine: Engine | None = None,
              progress: Callable[[str], None] | None = None) -> list[dict]:
    """Rows ``{experiment, axis, level, unit, method, observer, ...cell_stats}`` of every cell, each from the
    runs of the seeds ``base_seed .. base_seed + n - 1`` (``n``: ``n_seeds``, or its entry for the cell when it
    is a sequence, one per cell); all runs of all cells are the tasks of one map of ``engine`` (default:
    serial), so the rows do not depend on the number of workers."""
    sizes = [int(n_seeds)] * len(cells) if np.ndim(n_seeds) == 0 else [int(n) for n in n_seeds]
    if len(sizes) != len(cells):
        raise ValueError(f"n_seeds: expected one size per cell ({len(cells)}), got {len(sizes)}")
    tasks = [(spec, axis, level, m, base_seed + k) for (spec, axis, level, m), n in zip(cells, sizes)
             for k in range(n)]
    eng = engine or Engine(workers=1)
    what = f"{sizes[0]} seeds" if len(set(sizes)) == 1 else f"{min(sizes)}-{max(sizes)} seeds"
    runs = eng.map(run_one, tasks, desc=f"robustness ({len(cells)} cells x {what})")
    rows = []
    ends = np.cumsum([0] + sizes)
    for i, (spec, axis, level, m) in enumerate(cells):
        st = cell_stats(runs[ends[i]:ends[i + 1]])
        rows.append({"experiment": spec.number, "axis": axis, "level": level, "unit": UNITS[axis],
                     "method": m, "observer": "analytic", **st})
        if progress is not None:
            progress(f"  robustness: experiment {spec.number}, {axis} {level:g}, {m}: accept {st['accept_frac']:.2f}")
    return rows


def sweep(spec: ExperimentSpec, n_seeds: int, base_seed: int, axes: dict[str, tuple[float, ...]] | None = None,
          methods: tuple[str, ...] = ("pose_based", "position_based"),
          progress: Callable[[str], None] | None = None, engine: Engine | None = None) -> list[dict]:
    """Rows ``{experiment, axis, level, unit, method, observer, ...cell_stats}`` for every cell of one
    experiment; ``progress`` (e.g. ``print``) is told of each cell."""
    return run_cells(cells_of(spec, axes, methods), n_seeds, base_seed, engine, progress)


#: the cells of Experiment 1 in the study (pose-based only)
EXP1_AXES = {"noise": (0.1, 0.2), "extrinsic": (1.0, 2.0)}


def study_cells() -> list[Cell]:
    """The cells of :func:`robustness_study`: Experiment 2 on every axis of :data:`LEVELS` with both methods,
    then Experiment 1 (pose-based) on :data:`EXP1_AXES`."""
    return cells_of(load_experiment(2)) + cells_of(load_experiment(1), EXP1_AXES, ("pose_based",))


#: The Monte-Carlo size of each cell, from the standard error its verdicts need (README, "What the time is spent
#: on"): the cells a verdict of paper/claims.toml reads (Experiment 2, both methods: 0.2 px for vii_b_similar,
#: 1 px and 1 % intrinsic error for viii_line_matching_robust; binomial tests of two acceptance fractions)
#: keep :data:`JUDGED_SEEDS`; every other cell (the figure's curves, context values) has the ledger's minimum
#: for a stochastic statement, :data:`MIN_SEEDS`. A cell's runs are the seeds ``base_seed ..``, so a smaller
#: cell is the first runs of the larger one.
JUDGED_SEEDS = 50
MIN_SEEDS = 32
JUDGED_CELLS = frozenset({(2, "noise", 0.2), (2, "noise", 1.0), (2, "intrinsic", 0.01)})


def cell_seeds(cell: Cell) -> int:
    """The number of seeds of ``cell`` in the study (:data:`JUDGED_SEEDS` or :data:`MIN_SEEDS`)."""
    spec, axis, level, _ = cell
    return JUDGED_SEEDS if (spec.number, axis, level) in JUDGED_CELLS else MIN_SEEDS


def robustness_study(n_seeds: int | None = None, base_seed: int = 5000,
                     progress: Callable[[str], None] | None = None,
                     engine: Engine | None = None) -> tuple[pd.DataFrame, dict]:
    """The robustness sweep: Experiment 2's geometry for both methods on every axis of :data:`LEVELS`, and
    Experiment 1 (pose-based) at 0.1/0.2 px and with C1 misaligned by 1 and 2 deg; ``n_seeds`` runs per cell
    (default: each cell's :func:`cell_seeds`) with the seeds ``base_seed .. base_seed + n - 1``, one task per run
    on ``engine`` (default: serial). Returns ``(table, values)``."""
    cells = study_cells()
    sizes = [cell_seeds(c) if n_seeds is None else int(n_seeds) for c in cells]
    df = pd.DataFrame(run_cells(cells, sizes, base_seed, engine, progress))

    def cell(exp: int, axis: str, level: float, method: str) -> pd.Series:
        return df[(df.experiment == exp) & (df.axis == axis) & (df.level == level) & (df.method == method)].iloc[0]

    vals = {}
    for method in ("pose_based", "position_based"):
        for axis, level, tag in (("noise", 0.2, "noise_0p2px"), ("noise", 1.0, "noise_1px"),
                                 ("intrinsic", 0.01, "intrinsic_1pct"), ("extrinsic", 1.0, "extrinsic_1deg")):
            c = cell(2, axis, level, method)
            base = f"Experiment 2 geometry, analytic observer, {int(c.seeds)} seeds, {axis} = {level} {c.unit}, {method}"
            vals[f"robust_{tag}_{method}_pos_median_mm"] = {"value": round(float(c.pos_median_mm), 3), "note": base}
            vals[f"robust_{tag}_{method}_ori_median_deg"] = {"value": round(float(c.ori_median_deg), 3), "note": base}
            vals[f"robust_{tag}_{method}_accept_frac"] = {"value": round(float(c.accept_frac), 3),
                                                         "note": base + ": fraction converged with <= 2 mm and <= 1 deg"}
    for level, tag in ((0.1, "0p1px"), (0.2, "0p2px")):
        c = cell(1, "noise", level, "pose_based")
        base = f"Experiment 1, pose-based, analytic observer, {int(c.seeds)} seeds, {level} px"
        vals[f"robust_exp1_{tag}_accept_frac"] = {"value": round(float(c.accept_frac), 3),
                                                  "note": base + ": fraction converged with <= 2 mm and <= 1 deg"}
        vals[f"robust_exp1_{tag}_pos_p90_mm"] = {"value": round(float(c.pos_p90_mm), 3), "note": base}
        vals[f"robust_exp1_{tag}_ori_p90_deg"] = {"value": round(float(c.ori_p90_deg), 3), "note": base}
    c = cell(1, "extrinsic", 2.0, "pose_based")
    vals["robust_exp1_c1_misaligned_2deg_ori_median_deg"] = {
        "value": round(float(c.ori_median_deg), 3),
        "note": f"Experiment 1, pose-based, C1 rotated 2 deg from W_r's axes (1R_r assumed aligned), {int(c.seeds)} seeds"}
    lo, hi = min(sizes), max(sizes)
    judged = ", ".join(f"Experiment {e} {a} {lv:g}" for e, a, lv in sorted(JUDGED_CELLS))
    vals["robust_seeds_per_cell"] = {"value": lo, "note": "seeds per robustness cell" + (
        f" ({hi} in the cells a verdict reads: {judged})" if hi != lo else "")}
    vals["robust_seeds_judged_cell"] = {"value": hi, "note": f"seeds per robustness cell that a verdict reads ({judged})"}
    vals["robust_base_seed"] = {"value": int(base_seed), "note": f"the robustness runs use the seeds {base_seed} .. "
                                f"{base_seed} + n - 1 in every cell of n seeds (RunConfig.seed)"}
    return df, vals


__all__ = ["EXTRINSIC_MM_PER_DEG", "LEVELS", "EXP1_AXES", "JUDGED_SEEDS", "MIN_SEEDS", "JUDGED_CELLS", "cell_seeds", "run_config", "run_one", "run_cell", "cell_stats",
           "cells_of", "run_cells", "sweep", "study_cells", "robustness_study", "reference_metrics"]


#: The reduced run of the CI accuracy regression (scripts/reference_experiments.py, tests/test_reference_experiments.py).
REFERENCE_SEEDS = (11, 12, 13)


def reference_metrics(seeds: tuple[int, ...] = REFERENCE_SEEDS) -> dict[str, float]:
    """Mean final errors and steps of Experiment 1 (pose-based) and Experiment 2 (both methods), analytic
    observer at the specs' noise, fixed seeds (a few seconds)."""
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
