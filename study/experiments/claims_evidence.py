"""Sec. VI-A's calibrated values judged on a distribution, not on one trial (issue 15, item 3).

The paper's calibrated intrinsics of C1 and C2 are the planted truth of our simulated cameras, so one seeded
closed-form trial passes or fails by chance (the principal point's RMS error there exceeds any tolerance one would
choose). What can be judged is whether each printed value lies inside the distribution of the closed form (12)-(17)
over seeded trials at the paper's setting (model 4, 20 views, 0.2 px): its median within two of its standard
deviations (both from the same trials), i.e. no bias of the estimator that would make the printed value an unlikely
outcome. :func:`calibration_distribution` runs the trials (batched, the cells of
:func:`study.experiments.calibration.make_cell`, so the seeds are the calibration study's own) and returns a table
with one row per trial and the values.

:func:`paper_kx_ky` reads the ratio kx/ky of the paper's own printed values ("Generally, the parameters kx and ky
are very close to each other", VI-A).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.experiments.calibration import CalibrationSequence, make_cell
from study.geometry.calibration import calibrate

PARAMS = ("kx", "ky", "u0", "v0")
#: the paper's setting of the VI-A calibration (our reading: views as in the calibration study)
N_VIEWS, SIGMA_PX, TRIALS = 20, 0.2, 1000


def calibration_distribution(cameras: dict[str, CalibrationSequence], trials: int = TRIALS, n_views: int = N_VIEWS,
                             sigma: float = SIGMA_PX) -> tuple[pd.DataFrame, dict]:
    """``(one row per trial: camera, trial, seed, valid, kx, ky, u0, v0, true_*; values)`` of the model-4 closed form
    over ``trials`` seeded sets of ``n_views`` views at ``sigma`` px, per camera (``{"c1": seq, "c2": seq}``).

    Values per camera tag and parameter: ``{tag}_{p}_cf_median``, ``{tag}_{p}_cf_sd`` (standard deviation of the
    estimates), ``{tag}_{p}_cf_p2p5`` / ``_p97p5``, and ``{tag}_cf_rms_u0_px`` / ``_v0_px`` (RMS error against the
    truth)."""
    rows, vals = [], {}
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
    return pd.DataFrame(rows), vals


def paper_kx_ky(cameras: dict[str, CalibrationSequence]) -> dict:
    """``kx_over_ky_max_dev``: the largest |kx/ky - 1| of the paper's printed calibrated values (our cameras' truth)."""
    devs = {tag: seq.camera.kx / seq.camera.ky - 1.0 for tag, seq in cameras.items()}
    worst = max(devs, key=lambda t: abs(devs[t]))
    return {"kx_over_ky_max_dev": {
        "value": round(abs(devs[worst]), 5),
        "note": "|kx/ky - 1| of the paper's printed values: " + ", ".join(
            f"{tag.upper()} {cameras[tag].camera.kx:g}/{cameras[tag].camera.ky:g} = {1 + d:.4f}" for tag, d in devs.items())}}


def evidence_study(cameras: dict[str, CalibrationSequence], trials: int = TRIALS) -> tuple[dict[str, pd.DataFrame], dict]:
    """``({"claims_calibration_trials": table}, values)``: :func:`calibration_distribution` and :func:`paper_kx_ky`."""
    df, vals = calibration_distribution(cameras, trials)
    vals.update(paper_kx_ky(cameras))
    return {"claims_calibration_trials": df}, vals


__all__ = ["calibration_distribution", "paper_kx_ky", "evidence_study", "N_VIEWS", "SIGMA_PX", "TRIALS"]
