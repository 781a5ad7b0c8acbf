"""Sec. VI-A's calibrated values judged on a distribution, not on one trial (issue 15, item 3).

The paper's calibrated intrinsics of C1 and C2 are the planted truth of our simulated cameras, so one seeded
closed-form trial passes or fails by chance (the principal point's RMS error there exceeds any tolerance one would
choose). What can be judged is whether each printed value lies inside the distribution of the closed form (12)-(17)
over seeded trials at the paper's setting (model 4, 20 views, 0.2 px): its median within two of its standard
deviations (both from the same trials), i.e. no bias of the estimator that would make the printed value an unlikely
outcome. :func:`calibration_distribution` runs the trials (batched, the cells of
:func:`study.experiments.calibration.make_cell`, so the seeds are the calibration study's own) and returns a table
with one row per trial and the values.

:func:`parallelism_screen` tries Sec. III's "(18) can be used to check if a pair of parallels is acceptable or not to
form an equation as given in (15)": dropping the views whose imaged parallels are the most nearly parallel (largest
F_p, measured from the noisy corners as a user would) against dropping as many views at random.

:func:`paper_kx_ky` reads the ratio kx/ky of the paper's own printed values ("Generally, the parameters kx and ky
are very close to each other", VI-A).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.experiments.calibration import CalibrationSequence, make_cell, refine_trials, with_tilt
from study.experiments.claims_control import sign_test_critical
from study.geometry.calibration import calibrate, parallelism_index

PARAMS = ("kx", "ky", "u0", "v0")
#: the paper's setting of the VI-A calibration (our reading: views as in the calibration study)
N_VIEWS, SIGMA_PX, TRIALS = 20, 0.2, 1000


def median_se(x: np.ndarray) -> float:
    """Standard error of the median of ``x``, distribution-free: half the width of the order-statistic 95 % interval
    of the median (ranks n/2 -+ 1.96 sqrt(n)/2) over 2 x 1.96."""
    v = np.sort(np.asarray(x, dtype=float))
    n = v.size
    h = 1.96 * np.sqrt(n) / 2.0
    lo, hi = max(int(np.floor(n / 2.0 - h)), 0), min(int(np.ceil(n / 2.0 + h)), n - 1)
    return float((v[hi] - v[lo]) / (2.0 * 1.96))


def _z(offset: float, se: float) -> float:
    """``offset / se``, 0 where the spread vanishes (noise-free trials: nothing to resolve)."""
    return offset / se if se > 1e-9 else 0.0


def calibration_distribution(cameras: dict[str, CalibrationSequence], trials: int = TRIALS, n_views: int = N_VIEWS,
                             sigma: float = SIGMA_PX) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """``(one row per trial: camera, trial, seed, valid, kx, ky, u0, v0, ml_*, true_*; one row per camera, method
    and parameter: median, its standard error, sd, central 95 %, RMS error; values)`` of the model-4 closed form and
    of its ML refinement (:func:`study.experiments.calibration.refine_trials`) over ``trials`` seeded sets of
    ``n_views`` views at ``sigma`` px, per camera (``{"c1": seq, "c2": seq}``).

    Values per camera tag and parameter: ``{tag}_{p}_cf_median``, ``{tag}_{p}_cf_sd`` (standard deviation of the
    estimates), ``{tag}_{p}_cf_p2p5`` / ``_p97p5``, the median's offset from the truth ``{tag}_{p}_cf_median_bias``
    with its standard error ``_cf_median_se`` (:func:`median_se`) and their ratio ``_cf_bias_z``, the refinement's
    ``{tag}_{p}_ml_median``, ``_ml_median_se``, ``_ml_sd``, ``_ml_p2p5``, ``_ml_p97p5``, and ``{tag}_cf_rms_u0_px`` / ``_v0_px`` (RMS error against the
    truth)."""
    rows, summary, vals = [], [], {}
    for tag, seq in cameras.items():
        cell = make_cell(seq, n_views, sigma, trials)
        res = calibrate(cell.uv, 4)
        est = np.asarray(res.array, dtype=float)
        valid = np.asarray(res.valid, dtype=bool)
        truth = seq.camera.array
        ml, ml_ok, fallbacks = refine_trials(cell, trials)
        for i in range(trials):
            rows.append({"camera": seq.name, "trial": i, "seed": cell.seed, "n_views": n_views, "sigma_px": sigma,
                         "valid": bool(valid[i]),
                         **{p: float(est[i, j]) if valid[i] else np.nan for j, p in enumerate(PARAMS)},
                         "ml_converged": bool(ml_ok[i]),
                         **{f"ml_{p}": float(ml[i, j]) if ml_ok[i] else np.nan for j, p in enumerate(PARAMS)},
                         **{f"true_{p}": float(truth[j]) for j, p in enumerate(PARAMS)}})
        ok = est[valid]
        for method, xs, n_ok in (("closed_form", ok, int(valid.sum())), ("ml_refined", ml[ml_ok], int(ml_ok.sum()))):
            for j, p in enumerate(PARAMS):
                x = xs[:, j]
                summary.append({"camera": seq.name, "method": method, "parameter": p, "truth": float(truth[j]),
                                "trials": trials, "valid": n_ok, "n_views": n_views, "sigma_px": sigma,
                                "seed": cell.seed, "median": float(np.median(x)), "median_se": median_se(x),
                                "bias_z": _z(float(np.median(x)) - float(truth[j]), median_se(x)),
                                "sd": float(np.std(x, ddof=1)),
                                "p2.5": float(np.percentile(x, 2.5)), "p97.5": float(np.percentile(x, 97.5)),
                                "rms_error": float(np.sqrt(np.mean((x - truth[j]) ** 2)))})
        mlx = ml[ml_ok]
        mbase = (f"model-4 ML refinement (started from the closed form; model 1 at the image centre for {fallbacks} "
                 f"trials where it failed) of the same {trials} seeded trials ({int(ml_ok.sum())} converged) of "
                 f"{n_views} views of scenes/{seq.name}.toml at {sigma:g} px (noise seed {cell.seed})")
        for j, p in enumerate(PARAMS):
            x = mlx[:, j]
            med, se, sd = float(np.median(x)), median_se(x), float(np.std(x, ddof=1))
            lo, hi = (float(v) for v in np.percentile(x, [2.5, 97.5]))
            vals[f"{tag}_{p}_ml_median"] = {
                "value": round(med, 2), "note": f"median {p} of the {mbase}; sd {sd:.1f} px, central 95 % "
                f"[{lo:.1f}, {hi:.1f}] px; {_z(med - truth[j], se):+.1f} standard errors of the median from the planted "
                f"truth {truth[j]:g}"}
            vals[f"{tag}_{p}_ml_median_se"] = {"value": round(se, 3), "note": f"standard error of the median {p} "
                                               f"(order statistics), {mbase}"}
            vals[f"{tag}_{p}_ml_bias_z"] = {"value": round(_z(med - float(truth[j]), se), 2), "note": f"(median {p} - "
                                            f"truth) / standard error of the median, {mbase}"}
            vals[f"{tag}_{p}_ml_sd"] = {"value": round(sd, 3), "note": f"standard deviation of {p}, {mbase}"}
            vals[f"{tag}_{p}_ml_p2p5"] = {"value": round(lo, 2), "note": f"2.5th percentile of {p}, {mbase}"}
            vals[f"{tag}_{p}_ml_p97p5"] = {"value": round(hi, 2), "note": f"97.5th percentile of {p}, {mbase}"}
        base = (f"model-4 closed form over {int(valid.sum())} of {trials} seeded trials of {n_views} views of "
                f"scenes/{seq.name}.toml at {sigma:g} px (noise seed {cell.seed})")
        for j, p in enumerate(PARAMS):
            x = ok[:, j]
            med, sd = float(np.median(x)), float(np.std(x, ddof=1))
            lo, hi = (float(v) for v in np.percentile(x, [2.5, 97.5]))
            se = median_se(x)
            bias = med - float(truth[j])
            vals[f"{tag}_{p}_cf_median"] = {
                "value": round(med, 2), "note": f"median {p} of the {base}; sd {sd:.1f} px, central 95 % "
                f"[{lo:.1f}, {hi:.1f}] px; the paper's {truth[j]:g} is the planted truth; finding: the median is "
                f"{bias:+.2f} px ({bias / truth[j]:+.3%}) from it, {_z(bias, se):+.1f} standard errors of the median "
                f"(SE {se:.2f} px, order statistics){': a bias of the closed form, small against its sd' if abs(_z(bias, se)) >= 2 else ''}"}
            vals[f"{tag}_{p}_cf_sd"] = {"value": round(sd, 3), "note": f"standard deviation of {p} over the {base}"}
            vals[f"{tag}_{p}_cf_p2p5"] = {"value": round(lo, 2), "note": f"2.5th percentile of {p}, {base}"}
            vals[f"{tag}_{p}_cf_p97p5"] = {"value": round(hi, 2), "note": f"97.5th percentile of {p}, {base}"}
            vals[f"{tag}_{p}_cf_median_bias"] = {
                "value": round(bias, 3), "note": f"median {p} minus the planted truth {truth[j]:g} ({bias / truth[j]:+.3%}), "
                f"{base}; standard error of the median {se:.2f} px (order statistics): {_z(bias, se):+.1f} standard errors"}
            vals[f"{tag}_{p}_cf_median_se"] = {"value": round(se, 3), "note": f"standard error of the median {p} "
                                               f"(half the distribution-free 95 % interval of the median / 1.96), {base}"}
            vals[f"{tag}_{p}_cf_bias_z"] = {"value": round(_z(bias, se), 2), "note": f"(median {p} - truth) / standard "
                                            f"error of the median, {base}"}
        for j, p in ((2, "u0"), (3, "v0")):
            vals[f"{tag}_cf_rms_{p}_px"] = {"value": round(float(np.sqrt(np.mean((ok[:, j] - truth[j]) ** 2))), 3),
                                           "note": f"RMS error of {p} (px), {base}"}
        vals[f"{tag}_cf_rms_rel_kx"] = {"value": round(float(np.sqrt(np.mean((ok[:, 0] / truth[0] - 1) ** 2))), 5),
                                        "note": f"RMS relative error of kx, {base}"}
    zs = {k: abs(v["value"]) for k, v in vals.items() if k.endswith("_ml_bias_z")}
    worst = max(zs, key=zs.get)
    vals["ml_max_abs_bias_z"] = {"value": zs[worst], "note": f"largest |median - truth| / standard error of the median "
                                 f"of the ML refinement over every camera and parameter ({worst.replace('_ml_bias_z', '')})"}
    return pd.DataFrame(rows), pd.DataFrame(summary), vals


def paper_kx_ky(cameras: dict[str, CalibrationSequence]) -> dict:
    """``kx_over_ky_max_dev``: the largest |kx/ky - 1| of the paper's printed calibrated values (our cameras' truth)."""
    devs = {tag: seq.camera.kx / seq.camera.ky - 1.0 for tag, seq in cameras.items()}
    worst = max(devs, key=lambda t: abs(devs[t]))
    return {"kx_over_ky_max_dev": {
        "value": round(abs(devs[worst]), 5),
        "note": "|kx/ky - 1| of the paper's printed values: " + ", ".join(
            f"{tag.upper()} {cameras[tag].camera.kx:g}/{cameras[tag].camera.ky:g} = {1 + d:.4f}" for tag, d in devs.items())}}


#: the screen's set-up: views from nearly fronto-parallel (small tilt: F_p near 1) to strongly tilted
SCREEN_TILT_DEG, SCREEN_VIEWS, SCREEN_KEEP, SCREEN_TRIALS = (3.0, 60.0), 12, 8, 300
SCREEN_STREAM = 7001


def parallelism_screen(seq: CalibrationSequence, trials: int = SCREEN_TRIALS, n: int = SCREEN_VIEWS,
                       keep: int = SCREEN_KEEP, sigma: float = SIGMA_PX,
                       tilt_deg: tuple[float, float] = SCREEN_TILT_DEG) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """``(one row per trial, one row per choice of views, values)``: per seeded trial of ``n`` views (tilt drawn from ``tilt_deg``) at ``sigma``
    px, the model-4 closed form's relative kx error from the ``keep`` views with the smallest F_p (18) (the larger of
    a view's two groups, from its noisy corners) and from ``keep`` views chosen at random (seed recorded).

    Value ``fp_screen_better_frac``: the fraction of trials in which the F_p screen gives the smaller |kx error|;
    ``fp_screen_critical_frac``: the one-sided 5 % sign test's critical fraction for that many trials."""
    cell = make_cell(with_tilt(seq, tilt_deg), n, sigma, trials, tilt_code=SCREEN_STREAM)
    fp = parallelism_index(cell.uv).max(-1)  # (T, n)
    by_fp = np.argsort(fp, axis=1)[:, :keep]
    rng = np.random.default_rng([seq.seed, SCREEN_STREAM])
    rand = np.stack([rng.permutation(n)[:keep] for _ in range(trials)])
    T = np.arange(trials)[:, None]
    K = seq.camera.array
    errs = {}
    for name, idx in (("fp_screen", by_fp), ("random", rand), ("all", None)):
        uv = cell.uv if idx is None else cell.uv[T, idx]
        res = calibrate(uv, 4)
        e = np.where(res.valid, np.abs(np.asarray(res.array, float)[:, 0] / K[0] - 1), np.inf)
        errs[name] = e
    df = pd.DataFrame({"trial": np.arange(trials), "seed": cell.seed, "random_seed": f"{seq.seed}/{SCREEN_STREAM}",
                       "n_views": n, "kept": keep, "sigma_px": sigma, "fp_max_dropped": np.sort(fp, 1)[:, keep:].max(1),
                       "fp_max_kept": np.sort(fp, 1)[:, keep - 1], "abs_rel_kx_fp_screen": errs["fp_screen"],
                       "abs_rel_kx_random": errs["random"], "abs_rel_kx_all": errs["all"]})
    better = float(np.mean(errs["fp_screen"] < errs["random"]))
    crit = sign_test_critical(trials)

    def rms(x: np.ndarray) -> float:
        x = x[np.isfinite(x)]
        return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")

    summary = pd.DataFrame([{"views": name, "kept": n if name == "all" else keep, "n_views": n, "trials": trials,
                             "sigma_px": sigma, "tilt_deg": f"{tilt_deg[0]:g}-{tilt_deg[1]:g}", "seed": cell.seed,
                             "rms_rel_kx": rms(e), "median_abs_rel_kx": float(np.median(e)),
                             "better_than_random_frac": better if name == "fp_screen" else np.nan,
                             "sign_test_critical_frac": crit / trials}
                            for name, e in errs.items()])

    base = (f"{trials} seeded trials of {n} views of scenes/{seq.name}.toml with tilt {tilt_deg[0]:g}-{tilt_deg[1]:g} deg "
            f"at {sigma:g} px (noise seed {cell.seed}), model-4 closed form from {keep} views")
    return df, summary, {
        "fp_screen_better_frac": {
            "value": round(better, 4),
            "note": f"fraction of trials in which the {keep} views of smallest F_p (18) give a smaller |kx error| than {keep} "
                    f"random views: {base}; RMS kx error {100 * rms(errs['fp_screen']):.2f} % (F_p screen) against "
                    f"{100 * rms(errs['random']):.2f} % (random) and {100 * rms(errs['all']):.2f} % (all {n} views)"},
        "fp_screen_critical_frac": {
            "value": round(crit / trials, 4),
            "note": f"one-sided 5 % sign test over {trials} trials: at least {crit} ({crit / trials:.3f})"}}


def evidence_study(cameras: dict[str, CalibrationSequence], trials: int = TRIALS) -> tuple[dict[str, pd.DataFrame], dict]:
    """``({"claims_calibration_trials", "claims_calibration_summary", "claims_parallelism_screen",
    "claims_parallelism_screen_summary": table}, values)``:
    :func:`calibration_distribution`, :func:`paper_kx_ky` and :func:`parallelism_screen` (C1)."""
    df, summ, vals = calibration_distribution(cameras, trials)
    vals.update(paper_kx_ky(cameras))
    screen, ssumm, sv = parallelism_screen(cameras["c1"])
    vals.update(sv)
    return {"claims_calibration_trials": df, "claims_calibration_summary": summ,
            "claims_parallelism_screen": screen, "claims_parallelism_screen_summary": ssumm}, vals


__all__ = ["calibration_distribution", "median_se", "paper_kx_ky", "parallelism_screen", "evidence_study", "N_VIEWS", "SIGMA_PX", "TRIALS"]
