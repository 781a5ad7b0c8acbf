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

from study.experiments.calibration import CalibrationSequence, make_cell, with_tilt
from study.experiments.claims_control import sign_test_critical
from study.geometry.calibration import calibrate, parallelism_index

PARAMS = ("kx", "ky", "u0", "v0")
#: the paper's setting of the VI-A calibration (our reading: views as in the calibration study)
N_VIEWS, SIGMA_PX, TRIALS = 20, 0.2, 1000


def calibration_distribution(cameras: dict[str, CalibrationSequence], trials: int = TRIALS, n_views: int = N_VIEWS,
                             sigma: float = SIGMA_PX) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """``(one row per trial: camera, trial, seed, valid, kx, ky, u0, v0, true_*; one row per camera and parameter:
    median, sd, central 95 %, RMS error; values)`` of the model-4 closed form
    over ``trials`` seeded sets of ``n_views`` views at ``sigma`` px, per camera (``{"c1": seq, "c2": seq}``).

    Values per camera tag and parameter: ``{tag}_{p}_cf_median``, ``{tag}_{p}_cf_sd`` (standard deviation of the
    estimates), ``{tag}_{p}_cf_p2p5`` / ``_p97p5``, and ``{tag}_cf_rms_u0_px`` / ``_v0_px`` (RMS error against the
    truth)."""
    rows, summary, vals = [], [], {}
    for tag, seq in cameras.items():
        cell = make_cell(seq, n_views, sigma, trials)
        res = calibrate(cell.uv, 4)
        est = np.asarray(res.array, dtype=float)
        valid = np.asarray(res.valid, dtype=bool)
        truth = seq.camera.array
        for i in range(trials):
            rows.append({"camera": seq.name, "trial": i, "seed": cell.seed, "n_views": n_views, "sigma_px": sigma,
                         "valid": bool(valid[i]),
                         **{p: float(est[i, j]) if valid[i] else np.nan for j, p in enumerate(PARAMS)},
                         **{f"true_{p}": float(truth[j]) for j, p in enumerate(PARAMS)}})
        ok = est[valid]
        for j, p in enumerate(PARAMS):
            x = ok[:, j]
            summary.append({"camera": seq.name, "parameter": p, "truth": float(truth[j]), "trials": trials,
                            "valid": int(valid.sum()), "n_views": n_views, "sigma_px": sigma, "seed": cell.seed,
                            "median": float(np.median(x)), "sd": float(np.std(x, ddof=1)),
                            "p2.5": float(np.percentile(x, 2.5)), "p97.5": float(np.percentile(x, 97.5)),
                            "rms_error": float(np.sqrt(np.mean((x - truth[j]) ** 2)))})
        base = (f"model-4 closed form over {int(valid.sum())} of {trials} seeded trials of {n_views} views of "
                f"scenes/{seq.name}.toml at {sigma:g} px (noise seed {cell.seed})")
        for j, p in enumerate(PARAMS):
            x = ok[:, j]
            med, sd = float(np.median(x)), float(np.std(x, ddof=1))
            lo, hi = (float(v) for v in np.percentile(x, [2.5, 97.5]))
            vals[f"{tag}_{p}_cf_median"] = {
                "value": round(med, 2), "note": f"median {p} of the {base}; sd {sd:.1f} px, central 95 % "
                f"[{lo:.1f}, {hi:.1f}] px; the paper's {truth[j]:g} is the planted truth"}
            vals[f"{tag}_{p}_cf_sd"] = {"value": round(sd, 3), "note": f"standard deviation of {p} over the {base}"}
            vals[f"{tag}_{p}_cf_p2p5"] = {"value": round(lo, 2), "note": f"2.5th percentile of {p}, {base}"}
            vals[f"{tag}_{p}_cf_p97p5"] = {"value": round(hi, 2), "note": f"97.5th percentile of {p}, {base}"}
        for j, p in ((2, "u0"), (3, "v0")):
            vals[f"{tag}_cf_rms_{p}_px"] = {"value": round(float(np.sqrt(np.mean((ok[:, j] - truth[j]) ** 2))), 3),
                                           "note": f"RMS error of {p} (px), {base}"}
        vals[f"{tag}_cf_rms_rel_kx"] = {"value": round(float(np.sqrt(np.mean((ok[:, 0] / truth[0] - 1) ** 2))), 5),
                                        "note": f"RMS relative error of kx, {base}"}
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


__all__ = ["calibration_distribution", "paper_kx_ky", "parallelism_screen", "evidence_study", "N_VIEWS", "SIGMA_PX", "TRIALS"]
