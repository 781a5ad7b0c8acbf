"""Sec. V and VII statements checked by simulated runs of the two experiments (analytic observer, seeded).

Each cell runs the pose-based loop (and, where the statement compares, the position-based baseline) of
:mod:`study.experiments.visual_control` for the seeds ``SEED0 .. SEED0 + seeds - 1`` with one change to the spec or
the run; every cell's runs are a row each of ``results/tables/claims_control.csv``. The cells:

* ``nominal`` - Experiments 1 and 2 as specified, at 0 px and at the spec's feature noise (the reference of every
  other cell, and Fig. 7(c)/(d)'s "variations ... because of noise", "the trajectory ... was not a line");
* ``literal_stop`` - Sec. V's stop rule as printed: the distance is 0 ("reached") whenever both cameras' moved image
  distances are zero, instead of the project's rule (also both tool-to-target image distances below 1 px);
* ``no_step_limit`` - the 25 mm step limit removed (VI-B: "add a limit unit ... to confine the step size");
* ``object_size`` - Experiment 2 with the object's sides scaled, unknown to the controller (no metric information),
  at 0 px and at the spec's noise;
* ``match_error`` - Experiment 2 with a point-correspondence error in camera 2 (each point moved along its own line,
  :attr:`study.experiments.visual_control.RunConfig.match_error_px`) for both methods (VIII: line matching against
  point matching);
* ``gain`` - Experiment 1 with Kp scaled ("the proportional gains were initially determined by simulation");
* ``true_intrinsics`` - Experiment 1 with the true intrinsics instead of the self-calibrated ones (what the start-up
  1R2 error owes to the self-calibration);
* ``misaligned_1deg`` - both experiments with C1 physically turned 1 deg away from W_r's axes while the controller
  keeps assuming them parallel (Sec. V-A): the one piece of extrinsic knowledge the pose-based scheme uses.

A run that raises a :class:`StudyError` counts as failed (not accepted).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
import pandas as pd

from study.errors import StudyError
from study.experiments.visual_control import RunConfig, load_experiment, run_pose_based, run_position_based
from study.world.workcell import ExperimentSpec

SEED0 = 20061100
SEEDS = 32
POS_TOL_MM, ORI_TOL_DEG = 2.0, 1.0
MATCH_ERRORS_PX = (2.0, 5.0)
SIZE_FACTORS = (0.6, 1.6)
GAIN_FACTORS = (0.5, 2.0)


#: the steps a relative distance error is taken over: the tool farther than this from the target (the relative
#: error |d - d_true| / d_true diverges as d_true -> 0; the last steps are shorter than the robot's noise allows to
#: resolve). One choice for every claim on the distance (vi_b_rough, vii_a_distance_varied, vii_b_distance_end_stage).
MIN_DISTANCE_MM = 5.0


def early_end(x: np.ndarray) -> tuple[float, float]:
    """Medians over the first two thirds and the last third of ``x`` (at least 2 entries; the end stage of Fig. 8(c))."""
    x = np.asarray(x, dtype=float)
    cut = int(np.ceil(2 * x.size / 3))
    return float(np.median(x[:cut])), float(np.median(x[cut:]))


def binomial_diff_se(p1: float, p2: float, n1: int, n2: int) -> float:
    """Standard error of the difference of two success fractions of ``n1``, ``n2`` runs under the hypothesis that
    they are equal (pooled, with one success and one failure added so that it is never zero)."""
    p = (p1 * n1 + p2 * n2 + 1.0) / (n1 + n2 + 2.0)
    return float(np.sqrt(p * (1.0 - p) * (1.0 / n1 + 1.0 / n2)))


def sign_test_critical(n: int, alpha: float = 0.05) -> int:
    """Smallest count c with P(X >= c) <= alpha for X ~ Binomial(n, 1/2): the one-sided sign test's critical value."""
    tail = 0.0
    for c in range(n, -1, -1):
        tail += math.comb(n, c) / 2.0 ** n
        if tail > alpha:
            return c + 1
    return 0


def run_metrics(rows: list[dict], summary: dict) -> dict:
    """Facts of one run: acceptance, final errors, the RMS tool-to-object direction error (steps farther than 20 mm),
    the median relative error of the raw cross-ratio distance (steps farther than 5 mm), whether a step was
    commanded longer than the remaining distance (past the target), the largest deviation of the path from the
    straight line start -> end (mm and relative), the start-up 1R2 error."""
    def col(k: str) -> np.ndarray:
        return np.array([r.get(k, np.nan) for r in rows], dtype=float)

    true_d = col("true_distance_mm")
    est = np.stack([col("est_dir_x"), col("est_dir_y"), col("est_dir_z")], -1)
    tru = np.stack([col("true_dir_x"), col("true_dir_y"), col("true_dir_z")], -1)
    far = true_d > 20.0
    cosang = np.clip(np.sum(est * tru, -1) / (np.linalg.norm(est, axis=-1) * np.linalg.norm(tru, axis=-1)), -1, 1)
    ang = np.degrees(np.arccos(cosang))
    raw = col("raw_distance_mm")
    ok = np.isfinite(raw) & (true_d > MIN_DISTANCE_MM)
    rel = np.abs(raw[ok] - true_d[ok]) / true_d[ok]
    est_d = col("est_distance_mm")
    okf = ok & np.isfinite(est_d)
    rel_f = np.abs(est_d[okf] - true_d[okf]) / true_d[okf]
    rel_r = np.abs(raw[okf] - true_d[okf]) / true_d[okf]
    early, end = early_end(rel_f) if rel_f.size >= 3 else (np.nan, np.nan)
    steps = col("step_mm")
    past = bool(np.any(steps[:-1] > true_d[:-1] + 1e-9)) if len(rows) > 1 else False
    P = np.stack([col("x_mm"), col("y_mm"), col("z_mm")], -1)
    chord = P[-1] - P[0]
    length = float(np.linalg.norm(chord))
    u = chord / max(length, 1e-12)
    d = P - P[0]
    dev = float(np.max(np.linalg.norm(d - np.outer(d @ u, u), axis=-1))) if len(P) > 1 else 0.0
    s = summary
    return {"failed": False, "converged": bool(s["converged"]), "steps": int(s["steps"]),
            "final_position_error_mm": float(s["final_position_error_mm"]),
            "final_orientation_error_deg": float(s["final_orientation_error_deg"]),
            "accepted": bool(s["converged"] and s["final_position_error_mm"] <= POS_TOL_MM
                             and s["final_orientation_error_deg"] <= ORI_TOL_DEG),
            "direction_rms_deg": float(np.sqrt(np.mean(ang[far] ** 2))) if far.any() else np.nan,
            "raw_distance_rel_median": float(np.median(rel)) if rel.size else np.nan,
            "filtered_distance_rel_median": float(np.median(rel_f)) if rel_f.size else np.nan,
            "filtered_over_raw": float(np.median(rel_f) / np.median(rel_r)) if rel_f.size and np.median(rel_r) > 0 else np.nan,
            "distance_rel_err_early": early, "distance_rel_err_end": end,
            "distance_end_early_ratio": end / early if np.isfinite(early) and early > 0 else np.nan,
            "max_orientation_increase_deg": float(np.max(np.diff(col("orientation_error_deg")))) if len(rows) > 1 else 0.0,
            "step_past_target": past, "path_deviation_mm": dev, "path_deviation_rel": dev / max(length, 1e-12),
            "max_step_mm": float(np.nanmax(steps)) if steps.size else np.nan,
            "R12_error_deg": float(s.get("R_12_error_deg", np.nan))}


def run_cell(name: str, spec: ExperimentSpec, method: str, seeds: list[int], **cfg) -> list[dict]:
    """One row per seed of ``method`` ("pose_based" | "position_based") on ``spec`` with RunConfig fields ``cfg``."""
    fn = run_pose_based if method == "pose_based" else run_position_based
    noise = cfg.pop("noise_px", spec.noise_px)
    out = []
    for s in seeds:
        row = {"cell": name, "experiment": spec.number, "method": method, "seed": s, "noise_px": noise}
        try:
            r = fn(spec, RunConfig(seed=s, noise_px=noise, **cfg))
            row.update(run_metrics(r.rows, r.summary))
        except StudyError as exc:
            row.update({"failed": True, "accepted": False, "converged": False, "error": str(exc).splitlines()[0]})
        out.append(row)
    return out


def _ctl(spec: ExperimentSpec, **kw) -> ExperimentSpec:
    return dataclasses.replace(spec, control=dataclasses.replace(spec.control, **kw))


def _sized(spec: ExperimentSpec, f: float) -> ExperimentSpec:
    sc = spec.scene
    return dataclasses.replace(spec, scene=dataclasses.replace(sc, a=sc.a * f, b=sc.b * f, band_mm=sc.band_mm * f))


def control_runs(seeds: int = SEEDS, seed0: int = SEED0, progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Every cell of the module docstring: one row per run."""
    e1, e2 = load_experiment(1), load_experiment(2)
    ss = [seed0 + k for k in range(seeds)]
    cells = [
        ("nominal", e1, "pose_based", {}), ("nominal_0px", e1, "pose_based", {"noise_px": 0.0}),
        ("nominal", e2, "pose_based", {}), ("nominal", e2, "position_based", {}),
        ("literal_stop", _ctl(e1, reach_px=float("inf")), "pose_based", {}),
        ("literal_stop", _ctl(e2, reach_px=float("inf")), "pose_based", {}),
        ("no_step_limit", _ctl(e1, step_limit_mm=1e9), "pose_based", {}),
        ("no_step_limit", _ctl(e2, step_limit_mm=1e9), "pose_based", {}),
        ("nominal_0px", e2, "pose_based", {"noise_px": 0.0}),
        *[(f"object_size_x{f:g}", _sized(e2, f), "pose_based", {}) for f in SIZE_FACTORS],
        *[(f"object_size_x{f:g}_0px", _sized(e2, f), "pose_based", {"noise_px": 0.0}) for f in SIZE_FACTORS],
        *[(f"match_error_{m:g}px", e2, meth, {"match_error_px": m}) for m in MATCH_ERRORS_PX
          for meth in ("pose_based", "position_based")],
        *[(f"gain_x{f:g}", _ctl(e1, Kp=tuple(f * k for k in e1.control.Kp)), "pose_based", {}) for f in GAIN_FACTORS],
        ("true_intrinsics", e1, "pose_based", {"intrinsic_error": 0.0}),
        ("misaligned_1deg", e1, "pose_based", {"c1_misalignment_deg": 1.0}),
        ("misaligned_1deg", e2, "pose_based", {"c1_misalignment_deg": 1.0}),
    ]
    rows = []
    for name, spec, method, cfg in cells:
        rows += run_cell(name, spec, method, ss, **dict(cfg))
        if progress is not None:
            got = [r for r in rows if r["cell"] == name and r["experiment"] == spec.number and r["method"] == method]
            progress(f"  claims control: {name}, experiment {spec.number}, {method}: accepted "
                     f"{np.mean([r['accepted'] for r in got]):.2f}")
    df = pd.DataFrame(rows)
    cols = ["cell", "experiment", "method", "seed", "noise_px", "failed", "accepted", "converged", "steps",
            "final_position_error_mm", "final_orientation_error_deg", "direction_rms_deg", "raw_distance_rel_median",
            "filtered_distance_rel_median", "filtered_over_raw", "distance_rel_err_early", "distance_rel_err_end",
            "distance_end_early_ratio", "max_orientation_increase_deg", "step_past_target", "max_step_mm", "path_deviation_mm", "path_deviation_rel", "R12_error_deg", "error"]
    for c in cols:
        if c not in df.columns:
            df[c] = np.nan
    return df[cols]


def control_values(df: pd.DataFrame) -> dict:
    """The values the claims read from :func:`control_runs`' table."""
    n = int(df.groupby(["cell", "experiment", "method"]).size().iloc[0])
    seeds = f"{n} seeds from {int(df.seed.min())} (analytic observer)"

    def cell(name: str, exp: int, method: str = "pose_based") -> pd.DataFrame:
        return df[(df.cell == name) & (df.experiment == exp) & (df.method == method)]

    def acc(c: pd.DataFrame) -> float:
        return round(float(c.accepted.mean()), 4)

    def med(c: pd.DataFrame, k: str) -> float:
        return float(np.nanmedian(c[k].astype(float)))

    v: dict = {}
    n1, z1 = cell("nominal", 1), cell("nominal_0px", 1)
    noise = float(n1.noise_px.iloc[0])
    v["exp1_direction_noise_ratio"] = {
        "value": float(f"{med(z1, 'direction_rms_deg') / med(n1, 'direction_rms_deg'):.4g}"),
        "note": f"Experiment 1: median over runs of the RMS tool-to-object direction error, {med(z1, 'direction_rms_deg'):.2g} "
        f"deg without feature noise over {med(n1, 'direction_rms_deg'):.3g} deg at {noise:g} px; {seeds}"}
    v["exp1_raw_distance_rel_err"] = {
        "value": round(med(n1, "raw_distance_rel_median"), 4),
        "note": f"Experiment 1 at {noise:g} px: median over runs of the median relative error of the raw cross-ratio "
        f"distance (43) (steps farther than 5 mm); {seeds}"}
    v["exp1_raw_distance_noise_free_share"] = {
        "value": round(med(z1, "raw_distance_rel_median") / med(n1, "raw_distance_rel_median"), 4),
        "note": f"Experiment 1: the same error without feature noise ({med(z1, 'raw_distance_rel_median'):.3f}, caused "
        f"only by the path not being a line: (43) assumes collinear moves) over the error at {noise:g} px "
        f"({med(n1, 'raw_distance_rel_median'):.3f}); the path departs from the straight line start -> end by "
        f"{med(n1, 'path_deviation_mm'):.1f} mm ({100 * med(n1, 'path_deviation_rel'):.1f} % of its length, median)"}
    for exp in (1, 2):
        nom, lit = cell("nominal", exp), cell("literal_stop", exp)
        v[f"exp{exp}_literal_stop_accept_frac"] = {
            "value": acc(lit), "note": f"Experiment {exp}, Sec. V's stop rule as printed (both moved image distances zero "
            f"-> reached): fraction within {POS_TOL_MM:g} mm and {ORI_TOL_DEG:g} deg; median final error "
            f"{med(lit, 'final_position_error_mm'):.2f} mm (the project's 1 px rule: {acc(nom):.2f}, "
            f"{med(nom, 'final_position_error_mm'):.2f} mm); {seeds}"}
        v[f"exp{exp}_nominal_accept_frac"] = {"value": acc(nom), "note": f"Experiment {exp} as specified; {seeds}"}
        nol = cell("no_step_limit", exp)
        v[f"exp{exp}_no_limit_past_target_frac"] = {
            "value": round(float(nol.step_past_target.astype(bool).mean()), 4),
            "note": f"Experiment {exp} without the 25 mm step limit: fraction of runs commanding a step longer than the "
            f"remaining distance (largest step {nol.max_step_mm.max():.0f} mm; accepted {acc(nol):.2f}); {seeds}"}
        v[f"exp{exp}_limit_past_target_frac"] = {
            "value": round(float(nom.step_past_target.astype(bool).mean()), 4),
            "note": f"Experiment {exp} with the 25 mm limit: the same fraction (accepted {acc(nom):.2f}); {seeds}"}
    v["exp1_no_limit_past_target_gain"] = {
        "value": round(v["exp1_no_limit_past_target_frac"]["value"] - v["exp1_limit_past_target_frac"]["value"], 4),
        "note": "Experiment 1: runs stepping past the target without the limit minus with it"}
    v["exp2_no_limit_past_target_gain"] = {
        "value": round(v["exp2_no_limit_past_target_frac"]["value"] - v["exp2_limit_past_target_frac"]["value"], 4),
        "note": "Experiment 2: runs stepping past the target without the limit minus with it"}
    sizes = [cell(f"object_size_x{f:g}_0px", 2) for f in SIZE_FACTORS]
    noisy = [cell(f"object_size_x{f:g}", 2) for f in SIZE_FACTORS]
    v["exp2_object_size_accept_min_0px"] = {
        "value": min(acc(c) for c in sizes),
        "note": "Experiment 2 (pose-based) without feature noise, the object's sides scaled by "
        + ", ".join(f"{f:g} (accepted {acc(c):.2f})" for f, c in zip(SIZE_FACTORS, sizes))
        + f", sizes unknown to the controller (as specified: {acc(cell('nominal_0px', 2)):.2f}); at "
        f"{float(noisy[0].noise_px.iloc[0]):g} px: " + ", ".join(f"x{f:g} {acc(c):.2f}" for f, c in zip(SIZE_FACTORS, noisy))
        + f" (as specified {acc(cell('nominal', 2)):.2f}: a smaller object is a smaller image, its pose less precise); {seeds}"}
    for m in ("pose_based", "position_based"):
        for e in MATCH_ERRORS_PX:
            c = cell(f"match_error_{e:g}px", 2, m)
            v[f"exp2_match_error_{e:g}px_{m}_accept_frac"] = {
                "value": acc(c), "note": f"Experiment 2, {m.replace('_', '-')}, camera-2 points moved along their lines by "
                f"N(0, {e:g} px) (a point-correspondence error): accepted; median final errors "
                f"{med(c, 'final_position_error_mm'):.2f} mm, {med(c, 'final_orientation_error_deg'):.2f} deg (without: "
                f"{acc(cell('nominal', 2, m)):.2f} accepted); {seeds}"}
    gains = [(1.0, acc(n1), med(n1, "steps"))] + [(f, acc(cell(f"gain_x{f:g}", 1)), med(cell(f"gain_x{f:g}", 1), "steps"))
                                                 for f in GAIN_FACTORS]
    best = max(g[1] for g in gains)
    v["exp1_printed_gain_accept"] = {
        "value": acc(n1), "note": "Experiment 1 with the printed Kp: accepted; Kp x " + ", ".join(
            f"{f:g}: {a:.2f} accepted, {s:.0f} steps" for f, a, s in gains) + f"; {seeds}"}
    v["exp1_best_gain_accept"] = {"value": best, "note": "the best acceptance over the Kp scalings "
                                  + ", ".join(f"{f:g}" for f, _, _ in gains)}
    t1 = cell("true_intrinsics", 1)
    v["exp1_R12_error_deg_median"] = {
        "value": round(med(n1, "R12_error_deg"), 4),
        "note": f"Experiment 1: median start-up 1R2 error over the runs, self-calibrated intrinsics (with the true "
        f"intrinsics: {med(t1, 'R12_error_deg'):.3f} deg, from the same object views); {seeds}"}
    for exp in (1, 2):
        c = cell("misaligned_1deg", exp)
        v[f"exp{exp}_misaligned_1deg_accept_frac"] = {
            "value": acc(c), "note": f"Experiment {exp}, pose-based, C1 turned 1 deg from W_r's axes (1R_r still assumed "
            f"aligned): accepted; median final orientation error {med(c, 'final_orientation_error_deg'):.2f} deg (aligned: "
            f"{acc(cell('nominal', exp)):.2f} accepted, {med(cell('nominal', exp), 'final_orientation_error_deg'):.2f} deg); {seeds}"}
    # --- issue 15: every stochastic claim on the distribution over the seeds
    for exp, methods in ((1, ("pose_based",)), (2, ("pose_based", "position_based"))):
        for m in methods:
            c = cell("nominal", exp, m)
            for k, unit, tag in (("final_position_error_mm", "mm", "pos"), ("final_orientation_error_deg", "deg", "ori")):
                x = c[k].astype(float).dropna().to_numpy()
                q10, q50, q90 = (float(np.percentile(x, q)) for q in (10, 50, 90))
                note = (f"Experiment {exp}, {m.replace('_', '-')}, final {k.split('_')[1]} error over the runs at "
                        f"{float(c.noise_px.iloc[0]):g} px: median {q50:.2f} {unit}, 10-90 % [{q10:.2f}, {q90:.2f}] {unit}; "
                        f"accepted {acc(c):.2f}; {seeds}")
                v[f"exp{exp}_{m}_{tag}_median"] = {"value": round(q50, 4), "note": note}
                v[f"exp{exp}_{m}_{tag}_p10"] = {"value": round(q10, 4), "note": note}
                v[f"exp{exp}_{m}_{tag}_p90"] = {"value": round(q90, 4), "note": note}
            v[f"exp{exp}_{m}_accept_frac"] = {"value": acc(c), "note": f"Experiment {exp} as specified, "
                                             f"{m.replace('_', '-')}: fraction within {POS_TOL_MM:g} mm and {ORI_TOL_DEG:g} deg; {seeds}"}
    inc = n1.max_orientation_increase_deg.astype(float).dropna().to_numpy()
    v["exp1_max_orientation_increase_p90_deg"] = {
        "value": round(float(np.percentile(inc, 90)), 4),
        "note": f"Experiment 1, pose-based: 90th percentile over the runs of the largest step-to-step increase of the true "
        f"orientation error (median {float(np.median(inc)):.3f}, largest {float(inc.max()):.3f} deg); {seeds}"}
    p2, b2 = cell("nominal", 2), cell("nominal", 2, "position_based")
    v["exp2_similar_accept_diff_se"] = {
        "value": round(binomial_diff_se(acc(p2), acc(b2), len(p2), len(b2)), 4),
        "note": f"binomial standard error of the difference of the two acceptance fractions of Experiment 2 "
        f"({acc(p2):.3f} pose-based, {acc(b2):.3f} position-based) if they were equal; {seeds}"}
    for e in MATCH_ERRORS_PX:
        a_, b_ = cell(f"match_error_{e:g}px", 2), cell(f"match_error_{e:g}px", 2, "position_based")
        v[f"exp2_match_error_{e:g}px_accept_diff_se"] = {
            "value": round(binomial_diff_se(acc(a_), acc(b_), len(a_), len(b_)), 4),
            "note": f"binomial standard error of the difference of the acceptance fractions with {e:g} px match error; {seeds}"}
    n2 = cell("nominal", 2)
    v["exp2_R12_error_deg_median"] = {
        "value": round(med(n2, "R12_error_deg"), 4),
        "note": f"Experiment 2: median start-up 1R2 error over the runs, self-calibrated intrinsics, 10-90 % "
        f"[{np.nanpercentile(n2.R12_error_deg.astype(float), 10):.3f}, {np.nanpercentile(n2.R12_error_deg.astype(float), 90):.3f}] deg; {seeds}"}
    paired = n1.set_index("seed").raw_distance_rel_median.astype(float) - z1.set_index("seed").raw_distance_rel_median.astype(float)
    v["exp1_raw_distance_noise_part"] = {
        "value": round(float(np.nanmedian(paired)), 4),
        "note": f"Experiment 1: the part of the raw cross-ratio distance's relative error due to the {noise:g} px feature "
        f"noise, median over the seeds of (error at {noise:g} px) - (the same seed's error without noise): total "
        f"{med(n1, 'raw_distance_rel_median'):.3f}, without noise {med(z1, 'raw_distance_rel_median'):.3f} (the path "
        f"not being a line); steps farther than {MIN_DISTANCE_MM:g} mm; {seeds}"}
    crit = {}
    for exp in (1, 2):
        c = cell("nominal", exp)
        r = c.distance_end_early_ratio.astype(float).dropna()
        crit[exp] = sign_test_critical(len(r))
        v[f"exp{exp}_distance_end_better_frac"] = {
            "value": round(float((r < 1).mean()), 4),
            "note": f"Experiment {exp}, pose-based: fraction of the {len(r)} runs whose median relative error of the "
            f"(filtered) cross-ratio distance over the last third of the steps farther than {MIN_DISTANCE_MM:g} mm is "
            f"below that over the steps before; median ratio end / early {float(np.median(r)):.2f} "
            f"(early {med(c, 'distance_rel_err_early') * 100:.1f} %, end {med(c, 'distance_rel_err_end') * 100:.1f} %); "
            f"one-sided sign test at 5 %: at least {crit[exp]} of {len(r)}; {seeds}"}
        v[f"exp{exp}_sign_test_critical_frac"] = {
            "value": round(crit[exp] / len(r), 4),
            "note": f"one-sided 5 % sign test over {len(r)} runs: at least {crit[exp]} runs ({crit[exp] / len(r):.3f}) "
            "must go the stated way (P(X >= c) <= 0.05 for X ~ Binomial(n, 1/2))"}
        f = c.filtered_over_raw.astype(float).dropna()
        v[f"exp{exp}_filter_better_frac"] = {
            "value": round(float((f < 1).mean()), 4),
            "note": f"Experiment {exp}, pose-based: fraction of the {len(f)} runs whose low-pass filtered distance has a "
            f"smaller median relative error than the raw cross-ratio distance (43) over the same steps (farther than "
            f"{MIN_DISTANCE_MM:g} mm); median ratio filtered / raw {float(np.median(f)):.2f} (filtered "
            f"{med(c, 'filtered_distance_rel_median') * 100:.1f} %, raw {med(c, 'raw_distance_rel_median') * 100:.1f} %); {seeds}"}
    v["exp2_cross_ratio_over_stereo_median"] = {
        "value": round(med(p2, "raw_distance_rel_median") / med(b2, "raw_distance_rel_median"), 3),
        "note": f"Experiment 2: median over the runs of the raw cross-ratio distance's relative error "
        f"({100 * med(p2, 'raw_distance_rel_median'):.2f} %) over that of the position-based run's stereo distance "
        f"({100 * med(b2, 'raw_distance_rel_median'):.2f} %), steps farther than {MIN_DISTANCE_MM:g} mm; {seeds}"}
    for exp in (1, 2):
        a_, b_ = cell("misaligned_1deg", exp), cell("nominal", exp)
        v[f"exp{exp}_misaligned_1deg_accept_diff_se"] = {
            "value": round(binomial_diff_se(acc(a_), acc(b_), len(a_), len(b_)), 4),
            "note": f"Experiment {exp}: binomial standard error of the difference of the acceptance fractions with C1 "
            f"turned 1 deg ({acc(a_):.3f}) and aligned ({acc(b_):.3f}) if they were equal; {seeds}"}
    v["claims_control_seed0"] = {"value": int(df.seed.min()), "note": f"first seed of the claims_control runs ({seeds})"}
    return v


def control_summary(df: pd.DataFrame) -> pd.DataFrame:
    """One row per cell, experiment and method of :func:`control_runs`' table: runs, failures, the accepted fraction
    and the medians of the run facts (what the claims read, in a table a reader can scan)."""
    rows = []
    for (cell, exp, method), g in df.groupby(["cell", "experiment", "method"], sort=False):
        rows.append({"cell": cell, "experiment": int(exp), "method": method, "runs": len(g),
                     "seed0": int(g.seed.min()), "noise_px": float(g.noise_px.iloc[0]),
                     "failed": int(g.failed.astype(bool).sum()), "accepted_frac": float(g.accepted.astype(bool).mean()),
                     **{f"median_{k}": float(np.nanmedian(g[k].astype(float))) if g[k].notna().any() else np.nan
                        for k in ("final_position_error_mm", "final_orientation_error_deg", "steps", "direction_rms_deg",
                                  "raw_distance_rel_median", "path_deviation_mm", "R12_error_deg", "filtered_over_raw",
                                  "distance_end_early_ratio", "max_orientation_increase_deg")},
                     **{f"p10_{k}": float(np.nanpercentile(g[k].astype(float), 10)) if g[k].notna().any() else np.nan
                        for k in ("final_position_error_mm", "final_orientation_error_deg")},
                     **{f"p90_{k}": float(np.nanpercentile(g[k].astype(float), 90)) if g[k].notna().any() else np.nan
                        for k in ("final_position_error_mm", "final_orientation_error_deg")},
                     "filter_better_frac": float((g.filtered_over_raw.astype(float) < 1).mean()),
                     "end_better_frac": float((g.distance_end_early_ratio.astype(float) < 1).mean()),
                     "step_past_target_frac": float(g.step_past_target.astype(bool).mean()),
                     "max_step_mm": float(np.nanmax(g.max_step_mm.astype(float))) if g.max_step_mm.notna().any() else np.nan})
    return pd.DataFrame(rows)


def control_claims(seeds: int = SEEDS, seed0: int = SEED0,
                   progress: Callable[[str], None] | None = None) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """``(one row per run, one row per cell, values)``."""
    df = control_runs(seeds, seed0, progress)
    return df, control_summary(df), control_values(df)
