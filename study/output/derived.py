"""Values the report reads off other studies' published outputs (trajectory tables, sweep tables, experiment specs).

Where a claim is a fact of a run or of a sweep (the largest step, how many constant steps, the relative error of
the distance estimate early and late, the slope of the line-pose error against the feature noise) and the study
that made it does not write it as a value, it is read here from the table the study wrote, so the claim gets a
computed verdict instead of "missing". Pure functions of the tables; the thin script ``scripts/report_derived.py``
writes them as area ``derived``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from study.errors import InputError
from study.experiments.claims_control import binomial_diff_se, early_end
from study.io import read_toml
from study.world.specs import load_spec

TRAJECTORY_COLUMNS = ("step", "method", "phase", "step_mm", "true_distance_mm", "est_distance_mm", "raw_distance_mm")


def _check(df: pd.DataFrame, name: str, columns=TRAJECTORY_COLUMNS) -> None:
    missing = [c for c in columns if c not in df.columns]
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
    first two thirds / the last third of the rows with an estimate; ``distance_rel_err_early`` / ``_end``: the same
    for |estimated - true| / true (the relative error of Sec. VI-B); ``_gt5`` variants leave out the rows closer
    than 5 mm; ``end_more_precise``: relative end < early; ``raw_rel_err_median``: median relative error of the raw
    (unfiltered) estimate over the rows farther than 5 mm; ``max_orientation_increase_deg``: the largest increase
    of the true orientation error from one step to the next.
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
    ok = np.isfinite(est) & np.isfinite(true) & (true > 0)
    err = np.abs(est - true)[ok]
    if err.size < 3:
        raise InputError(f"{name}: fewer than 3 rows with an estimated distance for {method!r}")
    early, end = early_end(err)
    rel_early, rel_end = early_end(err / true[ok])
    ok5 = ok & (true > 5.0)
    r5 = np.abs(est - true)[ok5] / true[ok5]
    rel5 = early_end(r5) if r5.size >= 3 else (float("nan"), float("nan"))
    okr = np.isfinite(raw) & (true > 5.0)
    out = {"max_step_mm": float(np.nanmax(step)), "constant_steps": int((g["phase"] == "constant").sum()),
           "moves_before_distance": int(has[0]) if has.size else -1,
           "distance_abs_err_early_mm": early, "distance_abs_err_end_mm": end,
           "distance_rel_err_early": rel_early, "distance_rel_err_end": rel_end,
           "distance_rel_err_early_gt5": rel5[0], "distance_rel_err_end_gt5": rel5[1],
           "end_more_precise": bool(rel_end < rel_early),
           "raw_rel_err_median": float(np.median(np.abs(raw[okr] - true[okr]) / true[okr])) if okr.any() else float("nan")}
    if "orientation_error_deg" in g.columns:
        out["max_orientation_increase_deg"] = float(np.max(np.diff(g["orientation_error_deg"].to_numpy(float)))) \
            if len(g) > 1 else 0.0
    return out


def trajectory_values(tables: Path, specs: dict[int, Path]) -> dict:
    """The facts of the Experiment 1/2 runs (:func:`trajectory_facts` of every method of ``exp{1,2}_trajectory.csv``),
    the start-up 1R2 error of Experiment 2 (its summary) and the settings of the experiment specs."""
    vals: dict = {}
    for n in (1, 2):
        path = Path(tables) / f"exp{n}_trajectory.csv"
        if not path.exists():
            continue
        df = pd.read_csv(path)
        facts = {}
        for method in sorted(df["method"].unique()):
            f = trajectory_facts(df, method, str(path))
            facts[method] = f
            src = f"from {path.as_posix()} ({method})"
            vals[f"exp{n}_{method}_max_step_mm"] = {"value": f["max_step_mm"], "note": f"largest step_mm, {src}"}
            if method == "pose_based":  # the constant start (42) and the cross ratio (43) are the pose-based scheme's
                vals[f"exp{n}_{method}_constant_steps"] = {"value": f["constant_steps"],
                                                           "note": f"rows of phase 'constant', {src}"}
                vals[f"exp{n}_{method}_moves_before_distance"] = {
                    "value": f["moves_before_distance"], "note": f"moves before the first cross-ratio distance (43), {src}"}
                vals[f"exp{n}_{method}_max_orientation_increase_deg"] = {
                    "value": round(f["max_orientation_increase_deg"], 4),
                    "note": f"largest increase of the true orientation error from one step to the next, {src}"}
                vals[f"exp{n}_{method}_raw_distance_rel_err"] = {
                    "value": round(f["raw_rel_err_median"], 4),
                    "note": f"median |raw cross-ratio distance - true| / true over the steps farther than 5 mm, {src}"}
            vals[f"exp{n}_{method}_distance_end_early_ratio"] = {
                "value": round(f["distance_rel_err_end_gt5"] / f["distance_rel_err_early_gt5"], 4),
                "note": f"one run: median relative distance error |estimated - true| / true over the last third of the "
                        f"steps farther than 5 mm ({100 * f['distance_rel_err_end_gt5']:.1f} %) over that before "
                        f"({100 * f['distance_rel_err_early_gt5']:.1f} %), the one choice of steps of every distance claim; "
                        f"with every step: {100 * f['distance_rel_err_end']:.1f} % vs "
                        f"{100 * f['distance_rel_err_early']:.1f} %; absolute: {f['distance_abs_err_end_mm']:.3g} mm vs "
                        f"{f['distance_abs_err_early_mm']:.3g} mm, {src}"}
        if n == 2 and {"pose_based", "position_based"} <= set(facts):
            a, b = facts["pose_based"]["raw_rel_err_median"], facts["position_based"]["raw_rel_err_median"]
            vals["exp2_cross_ratio_over_stereo_rel_err"] = {
                "value": round(a / b, 3),
                "note": f"median relative error of the raw cross-ratio distance ({100 * a:.1f} %) over that of the stereo "
                        f"distance of the position-based run ({100 * b:.2f} %), steps farther than 5 mm, {path.as_posix()}"}
        summ = Path(tables) / f"exp{n}_summary.json"
        if n == 2 and summ.exists():
            s = json.loads(summ.read_text(encoding="utf-8"))
            r12 = s.get("pose_based", {}).get("R_12_error_deg")
            if r12 is not None:
                vals["exp2_R12_error_deg"] = {"value": round(float(r12), 3),
                                              "note": f"1R2 from the object's parallels at start-up vs truth, {summ.as_posix()}"}
    for n in (1, 2):
        spec = Path(specs[n])
        doc = read_toml(spec, "scene spec")
        ctl = doc.get("control", {})
        tool = doc.get("tool", {}).get("kind")
        if tool is not None:
            vals[f"exp{n}_tool_kind"] = {"value": str(tool), "note": f"[tool] kind of {spec.as_posix()}"}
        if "low_pass_alpha" in ctl:
            a = float(ctl["low_pass_alpha"])
            vals[f"exp{n}_distance_filter"] = {
                "value": "low-pass" if 0.0 < a < 1.0 else "none",
                "note": f"the estimated distance of {spec.as_posix()} is filtered before use: first-order low-pass, "
                        f"alpha = {a:g} (ours: the paper names the filter, not its parameters), "
                        f"{'after carrying the previous estimate forward by the distance moved' if ctl.get('filter_moved') else 'plain'}"}
        if "reach_px" in ctl and "r_zero_px" in ctl:
            rp = float(ctl["reach_px"])
            vals[f"exp{n}_stop_rule"] = {
                "value": "both moved image distances zero" if not math.isfinite(rp) else
                         "both moved image distances zero and both tool-to-target image distances small",
                "note": f"{spec.as_posix()}: moved image distances below r_zero_px = {float(ctl['r_zero_px']):g} px count "
                        f"as zero; reached only when both tool-to-target image distances are below reach_px = {rp:g} px"}
        if "Ki" in ctl and "Kd" in ctl:
            vals[f"exp{n}_Ki_Kd"] = {"value": [float(np.max(np.abs(ctl["Ki"]))), float(np.max(np.abs(ctl["Kd"])))],
                                     "note": f"largest |Ki|, |Kd| of {spec.as_posix()} [control]"}
        for key, vid in (("step_limit_mm", "step_limit_mm"), ("constant_steps", "constant_steps_setting"),
                         ("k_s_mm", "k_s_mm"), ("k_theta", "k_theta"), ("Kp", "Kp")):
            if key in ctl:
                v = ctl[key]
                vals[f"exp{n}_{vid}"] = {"value": [float(x) for x in v] if isinstance(v, list) else float(v),
                                         "note": f"{key} of {spec.as_posix()} [control]"}
    return vals


#: (69)'s "r << r_de" read as an order of magnitude (as claim beyond_eq69_range)
EQ69_WINDOW = 0.1
#: the geometries "at the paper's point" r/r_de = 0.1 (VI-B's r = 5, r_de = 50 px): within this factor of it
EQ69_PAPER_BAND = 1.25


def _log_fit(d: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Least squares ``log(err / sigma) = a + b log r_de + c log r`` (r the mean of r_prev and r) and the
    coefficients' standard errors from the residual variance."""
    A = np.stack([np.ones(len(d)), np.log(d.r_de_px), np.log(0.5 * (d.r_px + d.r_prev_px))], -1)
    y = np.log(d.mc_rms_rel / d.sigma_px).to_numpy(float)
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    res = y - A @ coef
    dof = max(len(d) - 3, 1)
    cov = float(res @ res) / dof * np.linalg.pinv(A.T @ A)
    return coef, np.sqrt(np.clip(np.diag(cov), 0.0, None))


def sign_test_p(gain: int, loss: int) -> float:
    """One-sided exact sign test (McNemar's test for paired binary outcomes): the probability of at least ``gain``
    successes in ``gain + loss`` fair coin tosses; 1 when there is no discordant pair."""
    n = gain + loss
    if n == 0:
        return 1.0
    return float(sum(math.comb(n, k) for k in range(gain, n + 1)) / 2 ** n)


def sweep_values(tables: Path) -> dict:
    """Facts of the sweep tables: the slope of the line-pose error against the feature noise, the effect of more
    lines per group on 1R2, the dependence of the cross-ratio error on r_de and r, where (69) stops matching the
    Monte Carlo, and the robustness sweep's extrinsic cells of Experiment 1."""
    vals: dict = {}
    t = Path(tables)
    p = t / "pose_line_direction_noise.csv"
    if p.exists():
        df = pd.read_csv(p)
        _check(df, str(p), ("sigma_px", "median_deg"))
        x, y = np.log(df.sigma_px.to_numpy(float)), np.log(df.median_deg.to_numpy(float))
        slope = float(np.polyfit(x, y, 1)[0])
        vals["line_error_noise_slope"] = {
            "value": round(slope, 4),
            "note": f"slope of log(median line-direction error) against log(feature noise) over sigma = "
                    f"{', '.join(f'{s:g}' for s in df.sigma_px)} px ({p.as_posix()}): 1 = proportional"}
    p = t / "pose_relative_rotation.csv"
    if p.exists():
        df = pd.read_csv(p)
        _check(df, str(p), ("lines_per_group", "sigma_px", "method", "R12_median_deg"))
        d = df[(df.sigma_px == 0.5) & (df.method == "paper")].sort_values("lines_per_group")
        if len(d) >= 2:
            lo, hi = d.iloc[0], d.iloc[-1]
            vals["R12_more_lines_ratio"] = {
                "value": round(float(hi.R12_median_deg / lo.R12_median_deg), 4),
                "note": f"median 1R2 error with {int(hi.lines_per_group)} lines per group ({hi.R12_median_deg:.3g} deg) over "
                        f"that with {int(lo.lines_per_group)} ({lo.R12_median_deg:.3g} deg), (28)-(29), 0.5 px; all: "
                        + ", ".join(f"{int(r.lines_per_group)}: {r.R12_median_deg:.3g}" for r in d.itertuples())
                        + f" ({p.as_posix()})"}
    p = t / "sensitivity_linearization_cross_ratio.csv"
    if p.exists():
        df = pd.read_csv(p)
        _check(df, str(p), ("failed", "pred67_rms_rel", "mc_rms_rel", "sigma_px", "r_px", "r_prev_px", "r_de_px", "mc_over_pred69"))
        d = df[(df.failed == 0) & (df.pred67_rms_rel < 0.05) & (df.mc_rms_rel > 0)]
        q = (d.r_px / d.r_de_px).to_numpy(float)
        for key, sel, where in (("cr_error_exponents", q < EQ69_WINDOW, f"r < {EQ69_WINDOW:g} r_de, (69)'s r << r_de"),
                                ("cr_error_exponents_all", np.ones(len(d), bool), "every r/r_de")):
            coef, se = _log_fit(d[sel])
            vals[key] = {
                "value": [round(float(coef[1]), 4), round(float(-coef[2]), 4)],
                "note": f"least-squares exponents of the Monte-Carlo relative distance error per px of noise, err ~ "
                        f"r_de^b r^c, over the {int(sel.sum())} geometries with {where} where (67) predicts < 5 % "
                        f"({p.as_posix()}): [b, -c] = [{coef[1]:.2f} +- {se[1]:.2f}, {-coef[2]:.2f} +- {se[2]:.2f}] "
                        f"(fit standard errors); (69) gives [1, 2]"}
            if key == "cr_error_exponents":
                for name, i in (("b", 1), ("c", 2)):
                    vals[f"cr_error_exponent_{name}_se"] = {
                        "value": round(float(se[i]), 6),
                        "note": f"standard error of the exponent {name} of cr_error_exponents (least squares on the logs, "
                                f"residual variance, {int(sel.sum())} geometries)"}
        at = d[(q >= 0.1 / EQ69_PAPER_BAND) & (q <= 0.1 * EQ69_PAPER_BAND)]
        if len(at):
            qs = at.mc_over_pred69.quantile([0.25, 0.75]).to_numpy(float)
            vals["cr_eq69_ratio_at_paper_point"] = {
                "value": round(float(np.median(at.mc_over_pred69)), 4),
                "note": f"median Monte-Carlo / (69) RMS over the {len(at)} geometries with r/r_de within a factor "
                        f"{EQ69_PAPER_BAND:g} of 0.1 (the paper's r = 5, r_de = 50 px) where (67) predicts < 5 % "
                        f"({p.as_posix()}); quartiles {qs[0]:.2f}, {qs[1]:.2f}"}
        d = df[(df.failed == 0) & (df.pred67_rms_rel < 0.05)].copy()
        d["q"] = d.r_px / d.r_de_px
        edges = [0.0, 0.05, 0.1, 0.2, 0.3, 0.5, np.inf]
        med = []
        for lo, hi in zip(edges[:-1], edges[1:]):
            s = d[(d.q >= lo) & (d.q < hi)]
            if len(s):
                med.append((lo, hi, float(np.median(s.mc_over_pred69)), len(s)))
        breaks = [m for m in med if abs(m[2] - 1) > 0.2]
        vals["eq69_break_r_over_rde"] = {
            "value": float(breaks[0][0]) if breaks else float("nan"),
            "note": "smallest r/r_de (bin lower edge) at which the median Monte-Carlo / (69) ratio leaves [0.8, 1.2]; by "
                    "bin: " + ", ".join(f"[{lo:g}, {hi:g}): {r:.2f} (n={k})" for lo, hi, r, k in med) + f" ({p.as_posix()})"}
    p = t / "robustness_10k.csv"
    if p.exists():
        df = pd.read_csv(p)
        _check(df, str(p), ("experiment", "axis", "level", "method", "seeds", "accept_frac"))
        for r in df.itertuples():
            n, f = int(r.seeds), float(r.accept_frac)
            lev = f"{r.level:g}".replace(".", "p")
            vals[f"robust10k_exp{int(r.experiment)}_{r.axis}_{lev}_{r.method}_accept_frac"] = {
                "value": round(f, 4),
                "note": f"Experiment {int(r.experiment)}, {r.method}, {r.axis} at {r.level:g}: {n} seeded analytic runs, "
                        f"fraction within 2 mm and 1 deg (binomial standard error {math.sqrt(f * (1 - f) / n):.4f}; "
                        f"{p.as_posix()}, written by `make robustness-10k`)"}
    p = t / "claims_control.csv"
    if p.exists():
        df = pd.read_csv(p)
        _check(df, str(p), ("cell", "experiment", "method", "seed", "step_past_target"))
        for exp in (1, 2):
            def past(cell: str) -> pd.Series:
                c = df[(df.cell == cell) & (df.experiment == exp) & (df.method == "pose_based")]
                return c.drop_duplicates("seed").set_index("seed").step_past_target.astype(str).str.lower() == "true"
            both = pd.concat([past("no_step_limit").rename("free"), past("nominal").rename("limited")], axis=1,
                             join="inner")
            if not len(both):
                continue
            gain = int((both.free & ~both.limited).sum())
            loss = int((~both.free & both.limited).sum())
            vals[f"exp{exp}_step_limit_sign_test_p"] = {
                "value": round(sign_test_p(gain, loss), 4),
                "note": f"Experiment {exp}, {len(both)} seeds run with and without the 25 mm step limit ({p.as_posix()}): "
                        f"{gain} runs command a step past the target only without the limit, {loss} only with it; "
                        f"one-sided exact sign (McNemar) test that removing the limit makes such steps more frequent"}
    p = t / "robustness.csv"
    if p.exists():
        df = pd.read_csv(p)
        _check(df, str(p), ("experiment", "axis", "level", "method", "accept_frac"))
        for axis, level, tag in (("noise", 0.1, "noise_0p1px"), ("noise", 0.2, "noise_0p2px"), ("noise", 1.0, "noise_1px"),
                                 ("intrinsic", 0.01, "intrinsic_1pct")):
            c = df[(df.experiment == 2) & (df.axis == axis) & (df.level == level)].set_index("method")
            if {"pose_based", "position_based"} <= set(c.index):
                pa, pb = float(c.accept_frac["pose_based"]), float(c.accept_frac["position_based"])
                na, nb = int(c.seeds["pose_based"]), int(c.seeds["position_based"])
                for m, pm in (("pose_based", pa), ("position_based", pb)):
                    vals[f"robust_{tag}_{m}_accept_frac"] = {
                        "value": pm, "note": f"Experiment 2 geometry, analytic observer, {int(c.seeds[m])} seeds, {axis} = "
                                             f"{level:g}, {m}: fraction converged with <= 2 mm and <= 1 deg ({p.as_posix()})"}
                vals[f"robust_{tag}_accept_diff_se"] = {
                    "value": round(binomial_diff_se(pa, pb, na, nb), 4),
                    "note": f"binomial standard error of the difference of the two acceptance fractions ({pa:.2f} pose-based, "
                            f"{pb:.2f} position-based, {na} and {nb} seeds) if they were equal, {axis} = {level:g} ({p.as_posix()})"}
        for lev in (1.0, 2.0):
            c = df[(df.experiment == 1) & (df.axis == "extrinsic") & (df.level == lev) & (df.method == "pose_based")]
            if len(c):
                vals[f"robust_exp1_extrinsic_{lev:g}deg_accept_frac"] = {
                    "value": float(c.accept_frac.iloc[0]),
                    "note": f"Experiment 1, pose-based, C1 misaligned {lev:g} deg from W_r (1R_r assumed aligned), "
                            f"{int(c.seeds.iloc[0])} seeds: fraction within 2 mm and 1 deg ({p.as_posix()})"}
    return vals


#: the calibration scenes whose cameras carry the paper's printed calibration results (Sec. VI-A) as their truth
CALIBRATION_SPECS = ("scenes/calibration_c1.toml", "scenes/calibration_c2.toml")


def planted_intrinsics(specs: tuple[str | Path, ...] = CALIBRATION_SPECS) -> dict:
    """``calibration_planted_intrinsics``: [kx, ky, u0, v0] of each calibration scene's camera, in order (the
    setting of claim vi_a_intrinsics: the paper's printed values are our simulated cameras' truth)."""
    vals: list[float] = []
    for p in specs:
        cam = load_spec(p).camera
        vals += [float(cam.kx), float(cam.ky), float(cam.u0), float(cam.v0)]
    names = ", ".join(Path(p).as_posix() for p in specs)
    return {"calibration_planted_intrinsics": {
        "value": vals, "note": f"kx, ky, u0, v0 of the simulated cameras of {names}, in order: the planted truth"}}


def derived_values(tables: str | Path = "results/tables", specs: dict[int, str | Path] | None = None,
                   calibration_specs: tuple[str | Path, ...] = CALIBRATION_SPECS) -> dict:
    """Everything of this module as values (``{id: {"value", "note"}}``)."""
    specs = {1: "scenes/experiment1.toml", 2: "scenes/experiment2.toml"} if specs is None else specs
    vals = trajectory_values(Path(tables), {k: Path(v) for k, v in specs.items()})
    vals.update(planted_intrinsics(calibration_specs))
    vals.update(sweep_values(Path(tables)))
    return vals
