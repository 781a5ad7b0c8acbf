"""Calibration-accuracy study (Sec. III): closed forms, ML refinement and Cramer-Rao bound against noise,
number of views and tilt, on seeded rectangle views of the paper's cameras (``scenes/calibration_*.toml``).

Every cell draws its poses from ``default_rng([spec seed, n_views, tilt code])`` and its noise from
``default_rng([spec seed, n_views, tilt code, round(1000 sigma)])``; the seeds are written in the tables.
Errors: relative for kx, ky (``k_hat / k - 1``), absolute (px) for u0, v0; RMS and 95th percentile of the
absolute error over the trials whose estimate exists (``valid``). The bound's row gives the RMS over trials
of each trial's Cramer-Rao standard deviation (``sqrt(mean sigma_CRB^2)``: the lower limit of the RMS error
of an unbiased estimator over the same geometries).
"""
from __future__ import annotations

import dataclasses
from typing import Iterable

import numpy as np

from study.calibration import calibrate
from study.camera import Intrinsics
from study.errors import StudyError
from study.refine import cramer_rao_bound, refine
from study.scenes import CalibrationSequence

COLUMNS = ["camera", "method", "model", "n_views", "sigma_px", "tilt_deg", "trials", "valid",
           "rms_rel_kx", "p95_rel_kx", "rms_rel_ky", "p95_rel_ky", "rms_u0_px", "p95_u0_px",
           "rms_v0_px", "p95_v0_px", "rejected_view_frac", "seed", "note"]


@dataclasses.dataclass
class Cell:
    """Poses and noisy corners of one study cell: ``R (T, n, 3, 3)``, ``t (T, n, 3)``, ``uv (T, n, 4, 2)``."""

    seq: CalibrationSequence
    n_views: int
    sigma: float
    R: np.ndarray
    t: np.ndarray
    uv: np.ndarray
    seed: str


def with_tilt(seq: CalibrationSequence, tilt_deg: tuple[float, float]) -> CalibrationSequence:
    """The same sequence with the views' tilt drawn from ``tilt_deg`` instead."""
    return dataclasses.replace(seq, views=dataclasses.replace(seq.views, tilt_deg=tuple(tilt_deg)))


def make_cell(seq: CalibrationSequence, n_views: int, sigma: float, trials: int, tilt_code: int = 0) -> Cell:
    geo = [seq.seed, n_views, tilt_code]
    R, t = seq.sample(trials * n_views, np.random.default_rng(geo))
    R = R.reshape(trials, n_views, 3, 3)
    t = t.reshape(trials, n_views, 3)
    uv = seq.project(R.reshape(-1, 3, 3), t.reshape(-1, 3)).reshape(trials, n_views, 4, 2)
    noise_seed = geo + [int(round(1000 * sigma))]
    uv = uv + np.random.default_rng(noise_seed).normal(0.0, sigma, uv.shape)
    return Cell(seq, n_views, sigma, R, t, uv, "/".join(str(s) for s in noise_seed))


def _errors(est: np.ndarray, K: Intrinsics) -> np.ndarray:
    """(T, 4) estimates -> (T, 4) errors [rel kx, rel ky, abs u0, abs v0]."""
    k = K.array
    return np.stack([est[:, 0] / k[0] - 1, est[:, 1] / k[1] - 1, est[:, 2] - k[2], est[:, 3] - k[3]], -1)


def _summary(err: np.ndarray) -> dict[str, float]:
    out = {}
    for j, nm in enumerate(("rel_kx", "rel_ky", "u0_px", "v0_px")):
        e = np.abs(err[:, j]) if err.size else np.zeros(0)
        out[f"rms_{nm}"] = float(np.sqrt(np.mean(e ** 2))) if e.size else np.nan
        out[f"p95_{nm}"] = float(np.percentile(e, 95)) if e.size else np.nan
    return out


def _row(cell: Cell, method: str, model: int, trials: int, valid: int, summ: dict, tilt: str = "",
         rejected: float = 0.0, note: str = "") -> dict:
    return {"camera": cell.seq.name, "method": method, "model": model, "n_views": cell.n_views,
            "sigma_px": cell.sigma, "tilt_deg": tilt or "-".join(f"{x:g}" for x in cell.seq.views.tilt_deg),
            "trials": trials, "valid": valid, **summ, "rejected_view_frac": rejected, "seed": cell.seed, "note": note}


def closed_form_rows(cell: Cell, models: Iterable[int]) -> list[dict]:
    """Batched closed forms (all trials) of the given models; model 1 gets the true principal point."""
    K = cell.seq.camera
    rows = []
    for m in models:
        res = calibrate(cell.uv, m, principal_point=(K.u0, K.v0) if m == 1 else None)
        err = _errors(res.array[res.valid], K)
        rej = float(1.0 - res.view_mask.mean())
        note = "principal point given (true)" if m == 1 else ""
        if m != 4 and K.kx != K.ky:
            note = (note + "; " if note else "") + "model error: kx != ky for this camera"
        rows.append(_row(cell, "closed_form", m, len(res.valid), int(res.valid.sum()), _summary(err),
                         rejected=rej, note=note))
    return rows


def bound_rows(cell: Cell, models: Iterable[int]) -> list[dict]:
    """RMS over trials of the per-trial Cramer-Rao standard deviations (relative for kx, ky)."""
    K = cell.seq.camera
    rows = []
    for m in models:
        b = cramer_rao_bound(K, cell.R, cell.t, cell.seq.a, cell.seq.b, cell.sigma, model=m)
        rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
        summ = {"rms_rel_kx": rms(b["kx"]) / K.kx, "p95_rel_kx": np.nan, "rms_rel_ky": rms(b["ky"]) / K.ky,
                "p95_rel_ky": np.nan, "rms_u0_px": rms(b["u0"]), "p95_u0_px": np.nan,
                "rms_v0_px": rms(b["v0"]), "p95_v0_px": np.nan}
        rows.append(_row(cell, "crb", m, cell.uv.shape[0], cell.uv.shape[0], summ,
                         note="sqrt(mean CRB variance) over the trials' geometries"))
    return rows


def refine_estimates(cell: Cell, trials: int) -> tuple[np.ndarray, int, int]:
    """Model-4 ML refinement of the first ``trials`` trials, started from the model-4 closed form, or, where
    that fails, from model 1 at the image centre. Returns (valid estimates (m, 4), fallbacks, failures)."""
    W, H = cell.seq.image_size
    cf = calibrate(cell.uv[:trials], 4)
    est, fallback, failed = [], 0, 0
    for i in range(trials):
        try:
            if cf.valid[i]:
                start = Intrinsics(*cf.array[i])
            else:
                fallback += 1
                start = calibrate(cell.uv[i], 1, image_size=(W, H)).intrinsics
            est.append(refine(cell.uv[i], start, model=4).intrinsics.array)
        except StudyError:
            failed += 1
    return np.array(est).reshape(-1, 4), fallback, failed


def refine_rows(cell: Cell, trials: int) -> list[dict]:
    est, fallback, failed = refine_estimates(cell, trials)
    note = f"first {trials} trials of the cell (subsampled)"
    if fallback:
        note += f"; {fallback} started from model 1 at the image centre (closed form 4 failed)"
    if failed:
        note += f"; {failed} failed (no likelihood maximum near the start, excluded)"
    return [_row(cell, "ml_refined", 4, trials, len(est), _summary(_errors(est, cell.seq.camera)), note=note)]


def view_tilts_deg(R: np.ndarray) -> np.ndarray:
    """Angle between each view's optical axis and the rectangle's normal: arccos |R[2, 2]| (the world z axis
    written in the camera frame is R[:, 2]; the optical axis is the camera's z)."""
    return np.degrees(np.arccos(np.clip(np.abs(R[..., 2, 2]), 0.0, 1.0)))


#: the reduced run of the CI accuracy regression (scripts/reference_calibration.py, tests/test_reference_calibration.py)
#: (the refinement runs on a well-posed cell, 12 views at 0.2 px: in flat-likelihood cells such as 4-8 views at
#: 0.5 px single trials react to rounding differences)
REFERENCE = {"n_views": 8, "sigma": 0.5, "trials": 200, "refine_n_views": 12, "refine_sigma": 0.2,
             "refine_trials": 10, "noise_free_trials": 20}


def reference_metrics(c1: CalibrationSequence, c1sq: CalibrationSequence) -> dict[str, float]:
    """A few-second version of the study through the same code: closed forms, bound, refinement."""
    p = REFERENCE
    cell = make_cell(c1, p["n_views"], p["sigma"], p["trials"])
    out: dict[str, float] = {}
    rcell = make_cell(c1, p["refine_n_views"], p["refine_sigma"], p["refine_trials"])
    for r in closed_form_rows(cell, (4,)) + bound_rows(cell, (4,)) + refine_rows(rcell, p["refine_trials"]):
        tag = {"closed_form": "cf4", "crb": "crb4", "ml_refined": "ml4"}[r["method"]]
        for col in ("rms_rel_kx", "rms_rel_ky", "rms_u0_px", "rms_v0_px"):
            out[f"{tag}_{col}"] = float(r[col])
        out[f"{tag}_valid"] = float(r["valid"])
    sq = make_cell(c1sq, p["n_views"], p["sigma"], p["trials"])
    for r in closed_form_rows(sq, (3, 1)):
        out[f"cf{r['model']}_square_rms_rel_kx"] = float(r["rms_rel_kx"])
    worst = 0.0
    for m, s in ((4, c1), (3, c1sq), (1, c1sq)):
        clean = make_cell(s, p["n_views"], 0.0, p["noise_free_trials"])
        res = calibrate(clean.uv, m, principal_point=(s.camera.u0, s.camera.v0) if m == 1 else None)
        worst = max(worst, float(np.max(np.abs(res.array / s.camera.array - 1))))
    out["noise_free_max_rel_error"] = worst
    return out
