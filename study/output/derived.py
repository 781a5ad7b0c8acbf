"""Values the report reads off other studies' published outputs (trajectory tables, experiment specs).

Where a claim is a plain fact of a run (the largest step, how many constant steps, when the first
cross-ratio distance appears) and the study that made the run does not write it as a value, it is read
here from the table the study wrote, so the claim gets a computed verdict instead of "missing". Pure
functions of the tables; the thin script ``scripts/report_derived.py`` writes them as area ``derived``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from study.errors import InputError
from study.io import read_toml

TRAJECTORY_COLUMNS = ("step", "method", "phase", "step_mm", "true_distance_mm", "est_distance_mm", "raw_distance_mm")


def _check(df: pd.DataFrame, name: str) -> None:
    missing = [c for c in TRAJECTORY_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"{name}: missing column(s) {', '.join(missing)}")
    if df.empty:
        raise InputError(f"{name}: no rows")


def trajectory_facts(df: pd.DataFrame, method: str, name: str = "trajectory") -> dict[str, float]:
    """Facts of one method's run in a trajectory table (one row per control step, the step taken at it).

    ``max_step_mm``: the largest commanded translation; ``constant_steps``: rows of phase "constant" (the
    constant-step start of (42)); ``moves_before_distance``: moves made before the first cross-ratio
    distance (43) exists (the first row with a raw distance, rows counted from 0 = start);
    ``distance_abs_err_early_mm`` / ``_end_mm``: median |estimated - true| tool-object distance over the
    first two thirds / the last third of the rows with an estimate; ``end_more_precise``: end < early.
    """
    _check(df, name)
    g = df[df["method"] == method].sort_values("step")
    if g.empty:
        raise InputError(f"{name}: no rows for method {method!r}")
    step = g["step_mm"].to_numpy(float)
    raw = g["raw_distance_mm"].to_numpy(float)
    has = np.flatnonzero(np.isfinite(raw))
    est = g["est_distance_mm"].to_numpy(float)
    true = g["true_distance_mm"].to_numpy(float)
    ok = np.isfinite(est) & np.isfinite(true)
    err = np.abs(est - true)[ok]
    if err.size < 3:
        raise InputError(f"{name}: fewer than 3 rows with an estimated distance for {method!r}")
    cut = int(math.ceil(2 * err.size / 3))
    early, end = float(np.median(err[:cut])), float(np.median(err[cut:]))
    return {"max_step_mm": float(np.nanmax(step)), "constant_steps": int((g["phase"] == "constant").sum()),
            "moves_before_distance": int(has[0]) if has.size else -1,
            "distance_abs_err_early_mm": early, "distance_abs_err_end_mm": end, "end_more_precise": bool(end < early)}


def derived_values(tables: str | Path = "results/tables",
                   specs: dict[int, str | Path] | None = None) -> dict:
    """The facts of the Experiment 1/2 runs (:func:`trajectory_facts` of every method of
    ``tables/exp{1,2}_trajectory.csv``) and the largest |Ki|, |Kd| of the experiment specs, as values."""
    specs = {1: "scenes/experiment1.toml", 2: "scenes/experiment2.toml"} if specs is None else specs
    vals: dict = {}
    for n in (1, 2):
        path = Path(tables) / f"exp{n}_trajectory.csv"
        if not path.exists():
            continue
        df = pd.read_csv(path)
        for method in sorted(df["method"].unique()):
            f = trajectory_facts(df, method, str(path))
            src = f"from {path} ({method})"
            vals[f"exp{n}_{method}_max_step_mm"] = {"value": f["max_step_mm"], "note": f"largest step_mm, {src}"}
            if method == "pose_based":  # the constant start (42) and the cross ratio (43) are the pose-based scheme's
                vals[f"exp{n}_{method}_constant_steps"] = {"value": f["constant_steps"],
                                                           "note": f"rows of phase 'constant', {src}"}
                vals[f"exp{n}_{method}_moves_before_distance"] = {
                    "value": f["moves_before_distance"], "note": f"moves before the first cross-ratio distance (43), {src}"}
            vals[f"exp{n}_{method}_distance_end_more_precise"] = {
                "value": f["end_more_precise"],
                "note": f"median |estimated - true| distance: {f['distance_abs_err_end_mm']:.3g} mm over the last third of "
                        f"the steps vs {f['distance_abs_err_early_mm']:.3g} mm before, {src}"}
    for n in (1, 2):
        spec = Path(specs[n])
        ctl = read_toml(spec, "scene spec").get("control", {})
        if "Ki" in ctl and "Kd" in ctl:
            vals[f"exp{n}_Ki_Kd"] = {"value": [float(np.max(np.abs(ctl["Ki"]))), float(np.max(np.abs(ctl["Kd"])))],
                                     "note": f"largest |Ki|, |Kd| of {spec} [control]"}
    return vals
