"""Values the report reads off other studies' published outputs (trajectory tables, experiment specs).

Where a claim is a plain fact of a run (the largest step, how many constant steps, when the first
cross-ratio distance appears) and the study that made the run does not write it as a value, it is read
here from the table the study wrote, so the claim gets a computed verdict instead of "missing". Pure
functions of the tables; the thin script ``scripts/report_derived.py`` writes them as area ``derived``.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from study.errors import InputError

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
