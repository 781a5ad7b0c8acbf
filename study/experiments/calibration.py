"""Calibration-accuracy study (Sec. III): closed forms, ML refinement and Cramer-Rao bound against noise,
number of views and tilt, on seeded rectangle views of the paper's cameras (``scenes/calibration_*.toml``).

Every cell draws its poses from ``default_rng([spec seed, n_views, tilt code])`` and its noise from
``default_rng([spec seed, n_views, tilt code, round(1000 sigma)])``; the seeds are written in the tables.
Errors: relative for kx, ky (``k_hat / k - 1``), absolute (px) for u0, v0; RMS and 95th percentile of the
absolute error over the trials whose estimate exists (``valid``). The bound's row gives the RMS over trials
of each trial's Cramer-Rao standard deviation (``sqrt(mean sigma_CRB^2)``: the lower limit of the RMS error
of an unbiased estimator over the same geometries).

Each cell is one task of :mod:`study.experiments.engine` (:func:`accuracy_cell`, :func:`tilt_cell`,
:func:`noise_free_cell`, :func:`roll_cell`): a cell draws from its own seeds, so the tables are the same
whatever the number of workers.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Callable, Iterable

import numpy as np
import pandas as pd

from study.errors import DegenerateGeometryError, StudyError
from study.experiments.engine import Engine
from study.geometry.calibration import calibrate
from study.geometry.camera import Intrinsics, look_at, project_world, rectangle_corners
from study.geometry.refine import cramer_rao_bound, refine, refine_batch
from study.world.sampling import CalibrationSequence

COLUMNS = ["camera", "method", "model", "n_views", "sigma_px", "tilt_deg", "trials", "valid",
           "rms_rel_kx", "p95_rel_kx", "rms_rel_ky", "p95_rel_ky", "rms_u0_px", "p95_u0_px",
           "rms_v0_px", "p95_v0_px", "rejected_view_frac", "seed", "note"]


@dataclasses.dataclass
class Cell:
    """Poses and noisy corners of one study cell: ``R (T, n, 3, 3)``, ``t (T, n, 3)``, ``uv (T, n, 4, 2)``;
    ``geometry`` is the key of its poses (:func:`cell_geometry`: the cells of one geometry at other sigmas share
    them)."""

    seq: CalibrationSequence
    n_views: int
    sigma: float
    R: np.ndarray
    t: np.ndarray
    uv: np.ndarray
    seed: str
    geometry: tuple | None = None


def with_tilt(seq: CalibrationSequence, tilt_deg: tuple[float, float]) -> CalibrationSequence:
    """The same sequence with the views' tilt drawn from ``tilt_deg`` instead."""
    return dataclasses.replace(seq, views=dataclasses.replace(seq.views, tilt_deg=tuple(tilt_deg)))


@functools.lru_cache(maxsize=32)
def cell_geometry(seq: CalibrationSequence, n_views: int, trials: int, tilt_code: int = 0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The poses ``R (T, n, 3, 3)``, ``t (T, n, 3)`` and exact corners ``(T, n, 4, 2)`` of the cells of one
    geometry, drawn from ``default_rng([seq.seed, n_views, tilt_code])`` (read-only arrays). They do not depend on
    the noise: the sweep's cells at the other sigmas of a geometry reuse them (cached; the sweep visits a
    geometry's sigmas one after the other, and the noise-free sweep its sigma = 0 cells) instead of drawing the same
    poses again."""
    R, t = seq.sample(trials * n_views, np.random.default_rng([seq.seed, n_views, tilt_code]))
    R = R.reshape(trials, n_views, 3, 3)
    t = t.reshape(trials, n_views, 3)
    uv = seq.project(R.reshape(-1, 3, 3), t.reshape(-1, 3)).reshape(trials, n_views, 4, 2)
    for x in (R, t, uv):
        x.setflags(write=False)
    return R, t, uv


def make_cell(seq: CalibrationSequence, n_views: int, sigma: float, trials: int, tilt_code: int = 0) -> Cell:
    R, t, uv = cell_geometry(seq, n_views, trials, tilt_code)
    noise_seed = [seq.seed, n_views, tilt_code, int(round(1000 * sigma))]
    uv = uv + np.random.default_rng(noise_seed).normal(0.0, sigma, uv.shape)
    return Cell(seq, n_views, sigma, R, t, uv, "/".join(str(s) for s in noise_seed),
                geometry=(seq, n_views, trials, tilt_code))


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


@functools.lru_cache(maxsize=8)
def _unit_bound(seq: CalibrationSequence, n_views: int, trials: int, tilt_code: int, model: int
                ) -> tuple[np.ndarray, dict[str, int | None]]:
    """The Cramer-Rao covariance at 1 px of the poses :func:`cell_geometry` and, for each of kx, ky, u0, v0, its
    index on the covariance's diagonal (None: fixed by the model, standard deviation 0), read off
    :func:`cramer_rao_bound`'s own standard deviations at 1 px."""
    R, t, _ = cell_geometry(seq, n_views, trials, tilt_code)
    b = cramer_rao_bound(seq.camera, R, t, seq.a, seq.b, 1.0, model=model)
    cov = b["cov"]
    d = np.sqrt(np.clip(np.einsum("tii->ti", cov), 0.0, None))
    where: dict[str, int | None] = {}
    for k in ("kx", "ky", "u0", "v0"):
        hit = [j for j in range(d.shape[-1]) if np.array_equal(d[:, j], b[k])]
        where[k] = hit[0] if hit else None
        if not hit and np.any(b[k] != 0):
            raise AssertionError(f"cramer_rao_bound: the standard deviation of {k} is on no diagonal entry")
    cov.setflags(write=False)
    return cov, where


def cell_bound(cell: Cell, model: int) -> dict[str, np.ndarray]:
    """:func:`cramer_rao_bound`'s standard deviations of kx, ky, u0, v0 per trial of ``cell`` (model ``model``), the
    same bits: the bound is ``sigma^2`` times the covariance at 1 px, computed once per geometry
    (:func:`_unit_bound`) for the sweep's sigmas, then scaled and square-rooted as :func:`cramer_rao_bound` does."""
    if cell.geometry is None:
        b = cramer_rao_bound(cell.seq.camera, cell.R, cell.t, cell.seq.a, cell.seq.b, cell.sigma, model=model)
        return {k: b[k] for k in ("kx", "ky", "u0", "v0")}
    cov1, where = _unit_bound(*cell.geometry, model)
    d = np.sqrt(np.clip(np.einsum("tii->ti", cov1 * cell.sigma ** 2), 0.0, None))
    return {k: d[:, j] if j is not None else np.zeros(d.shape[0]) for k, j in where.items()}


def bound_rows(cell: Cell, models: Iterable[int]) -> list[dict]:
    """RMS over trials of the per-trial Cramer-Rao standard deviations (relative for kx, ky)."""
    K = cell.seq.camera
    rows = []
    for m in models:
        b = cell_bound(cell, m)
        rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
        summ = {"rms_rel_kx": rms(b["kx"]) / K.kx, "p95_rel_kx": np.nan, "rms_rel_ky": rms(b["ky"]) / K.ky,
                "p95_rel_ky": np.nan, "rms_u0_px": rms(b["u0"]), "p95_u0_px": np.nan,
                "rms_v0_px": rms(b["v0"]), "p95_v0_px": np.nan}
        rows.append(_row(cell, "crb", m, cell.uv.shape[0], cell.uv.shape[0], summ,
                         note="sqrt(mean CRB variance) over the trials' geometries"))
    return rows


def refine_estimates(cell: Cell, trials: int) -> tuple[np.ndarray, int, int]:
    """Model-4 ML refinement of the first ``trials`` trials, started from the model-4 closed form, or, where
    that fails, from model 1 at the image centre. Returns (valid estimates (m, 4), fallbacks, failures).

    All trials in one :func:`refine_batch` call: the maximum-likelihood estimate of every trial, the same as
    ``refine(..., reject_outliers=False)`` (to < 1e-6 standard errors over every cell of the sweep; the same
    table at %.6g). The cells hold Gaussian noise only, so the per-view outlier test of :func:`refine` would
    only add its false rejections (level 0.01 per trial) to the estimator being measured. A trial whose
    likelihood has no maximum near the start (or that does not converge) is a failure, as before."""
    est, ok, fallbacks = refine_trials(cell, trials)
    return est[ok], fallbacks, int(np.count_nonzero(~ok))


def refine_trials(cell: Cell, trials: int) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`refine_estimates` trial by trial: ``(estimates (trials, 4), converged mask (trials,), fallbacks)``, the
    rows of failed trials not to be used."""
    W, H = cell.seq.image_size
    cf = calibrate(cell.uv[:trials], 4)
    starts = cf.array.copy()
    fallback = np.flatnonzero(~cf.valid)
    for i in fallback:
        try:
            starts[i] = calibrate(cell.uv[i], 1, image_size=(W, H)).array
        except StudyError:
            starts[i] = np.nan  # no start: a failed trial
    res = refine_batch(cell.uv[:trials], starts, model=4)
    return np.asarray(res.intrinsics, dtype=float), np.asarray(res.ok, dtype=bool), len(fallback)


def refine_rows(cell: Cell, trials: int) -> list[dict]:
    est, fallback, failed = refine_estimates(cell, trials)
    note = f"first {trials} trials of the cell (subsampled)"
    if fallback:
        note += f"; {fallback} started from model 1 at the image centre (closed form 4 failed)"
    if failed:
        note += f"; {failed} failed (no likelihood maximum near the start or no convergence, excluded)"
    return [_row(cell, "ml_refined", 4, trials, len(est), _summary(_errors(est, cell.seq.camera)), note=note)]


def view_tilts_deg(R: np.ndarray) -> np.ndarray:
    """Angle between each view's optical axis and the rectangle's normal: arccos |R[2, 2]| (the world z axis
    written in the camera frame is R[:, 2]; the optical axis is the camera's z)."""
    return np.degrees(np.arccos(np.clip(np.abs(R[..., 2, 2]), 0.0, 1.0)))


SIGMAS = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0)
N_VIEWS = (4, 5, 6, 8, 10, 12, 16, 20)
#: cells (n_views, sigma) where the ML refinement runs (on the first --refine-trials trials): all of them
REFINE_CELLS = {(n, s) for n in N_VIEWS for s in SIGMAS}
#: 6 significant digits: Monte-Carlo statistics need no more, and ill-posed cells (4 views, 0.5 px) differ
#: between runs at the 1e-7 level (numpy's SIMD sums round differently with memory alignment)
FMT = "%.6g"
TILT_SIGMA = 0.2  # in the regime where the refinement reaches the bound (see the sigma sweep)
#: trials refined per cell, from the standard error the verdicts need (README, "What the time is spent on"): the one
#: cell a verdict reads (20 views, 0.2 px: RMS at most 1 % in kx, 10 px in u0, v0, claim beyond_precision_refined)
#: has its RMS errors' standard errors below a quarter of their distance to those bounds from 19 trials on (v0 the
#: closest: 5.9 px, standard error 0.31 px at 200 trials), so the ledger's minimum for a stochastic statement, 32
REFINE_TRIALS = 32
TILTS = ((5.0, 10.0), (10.0, 20.0), (20.0, 30.0), (30.0, 40.0), (40.0, 50.0), (50.0, 60.0), (60.0, 70.0))


def accuracy_cell(task: tuple[CalibrationSequence, str, int, float, int, int]) -> list[dict]:
    """Rows of one (views, sigma) cell of :func:`accuracy_table`, a task of :mod:`study.experiments.engine`:
    ``(seq, role, n_views, sigma, trials, refine_trials)``; role ``"c1"``: closed forms 4, 3, 1, the model-4
    bound and (in :data:`REFINE_CELLS`) the refinement; role ``"square"``: closed forms and bounds 4, 3, 1."""
    seq, role, n, s, trials, refine_trials = task
    cell = make_cell(seq, n, s, trials)
    rows = closed_form_rows(cell, (4, 3, 1))
    if role == "c1":
        rows += bound_rows(cell, (4,))
        if (n, s) in REFINE_CELLS:
            rows += refine_rows(cell, refine_trials)
    else:
        rows += bound_rows(cell, (4, 3, 1))
    return rows


def accuracy_table(c1: CalibrationSequence, c1sq: CalibrationSequence, trials: int, refine_trials: int,
                   progress: Callable[[str], None] | None = None, engine: Engine | None = None) -> pd.DataFrame:
    """Closed forms (models 4, 3, 1), bound and ML refinement in every (views, sigma) cell of C1 and square-pixel
    C1; one task per cell and camera (:func:`accuracy_cell`) on ``engine`` (default: serial)."""
    tasks = [(seq, role, n, s, trials, refine_trials) for n in N_VIEWS for s in SIGMAS
             for seq, role in ((c1, "c1"), (c1sq, "square"))]
    out = (engine or Engine(workers=1)).map(accuracy_cell, tasks, desc="calibration accuracy", chunksize=1)
    if progress is not None:
        progress(f"  calibration accuracy: {len(tasks)} cells done ({len(N_VIEWS)} view counts x {len(SIGMAS)} sigmas x 2)")
    return pd.DataFrame([r for rows in out for r in rows], columns=COLUMNS)


def tilt_cell(task: tuple[CalibrationSequence, int, tuple[float, float], int, int, int, float]) -> list[dict]:
    """Rows of one tilt bin of :func:`tilt_table` (an engine task): ``(seq, code, tilt, trials, refine_trials,
    n, sigma)``."""
    c1, code, tilt, trials, refine_trials, n, sigma = task
    seq = with_tilt(c1, tilt)
    cell = make_cell(seq, n, sigma, trials, tilt_code=code)
    tilt_s = f"{tilt[0]:g}-{tilt[1]:g}"
    measured = view_tilts_deg(cell.R)
    extra = f"measured tilt {measured.min():.1f}-{measured.max():.1f} deg"
    rows = []
    for r in closed_form_rows(cell, (4,)) + bound_rows(cell, (4,)) + refine_rows(cell, refine_trials):
        r["tilt_deg"] = tilt_s
        r["note"] = (r["note"] + "; " if r["note"] else "") + extra
        rows.append(r)
    return rows


def tilt_table(c1: CalibrationSequence, trials: int, refine_trials: int, n: int = 12, sigma: float = TILT_SIGMA,
               progress: Callable[[str], None] | None = None, engine: Engine | None = None) -> pd.DataFrame:
    """Closed form, bound and refinement (model 4, ``n`` views, ``sigma`` px) against the views' tilt bins; one
    task per bin (:func:`tilt_cell`) on ``engine`` (default: serial)."""
    tasks = [(c1, code, tilt, trials, refine_trials, n, sigma) for code, tilt in enumerate(TILTS, start=1)]
    out = (engine or Engine(workers=1)).map(tilt_cell, tasks, desc="calibration tilt", chunksize=1)
    if progress is not None:
        progress(f"  calibration tilt: {len(tasks)} tilt bins done")
    return pd.DataFrame([r for rows in out for r in rows], columns=COLUMNS)


def one_trial(seq, sigma: float = 0.2, n: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Closed-form and refined model-4 estimates from the spec's own 20 views, seeded noise, and the
    Cramer-Rao standard deviations of kx, ky, u0, v0 for these very views at ``sigma``."""
    R, t = seq.sample(n)
    seed = [seq.seed, 1]
    uv = seq.project(R, t) + np.random.default_rng(seed).normal(0.0, sigma, (n, 4, 2))
    cf = calibrate(uv, 4)
    ml = refine(uv, cf)
    b = cramer_rao_bound(seq.camera, R, t, seq.a, seq.b, sigma, model=4)
    sd = np.array([float(b[k]) for k in ("kx", "ky", "u0", "v0")])
    note = f"{n} views of scenes/{seq.name}.toml (seed {seq.seed}), sigma {sigma} px, noise seed {seed}"
    return cf.array, ml.intrinsics.array, sd, note


def minimal_views(seq, seqsq) -> dict:
    """The conclusion's minimal view counts, verified: the minimum recovers noise-free intrinsics, one fewer fails."""
    out = {}
    rng = np.random.default_rng([seq.seed, 99])
    for model, need, s in ((1, 1, seqsq), (3, 3, seqsq), (4, 4, seq)):
        worst = 0.0
        for _ in range(50):
            R, t = s.sample(need, rng)
            uv = s.project(R, t)
            K = s.camera
            res = calibrate(uv, model, principal_point=(K.u0, K.v0) if model == 1 else None)
            worst = max(worst, float(np.max(np.abs(res.array / K.array - 1))))
            if need > 1:
                try:
                    calibrate(uv[:-1], model)
                    raise AssertionError(f"model {model} solved from {need - 1} views")
                except DegenerateGeometryError:
                    pass
        out[f"min_views_model{model}"] = {
            "value": need, "note": f"verified on 50 seeded noise-free poses: {need} view(s) recover the intrinsics "
            f"to a max relative error {worst:.1e}; {need - 1} view(s) are refused" if need > 1 else
            f"verified on 50 seeded noise-free poses: 1 view recovers k (principal point known) to a max "
            f"relative error {worst:.1e}"}
        out[f"_worst{model}"] = worst
    out["min_equations_eq17"] = {"value": 3, "note": "4 views give 3 independent differences (17) for u0, h2, h3 and "
                                 "recover model 4 exactly (see min_views_model4); 3 views (2 equations) are refused"}
    return out


def degenerate_check(seq) -> dict:
    """Views with n_z = 0, o_z = 0 and a fronto-parallel view added to 4 good ones: rejected, and the rest exact."""
    K, a, b = seq.camera, seq.a, seq.b
    good_R, good_t = seq.sample(4)
    good = seq.project(good_R, good_t)
    bad = []
    for eye in ([0.0, -1500.0, 2500.0], [1500.0, 0.0, 2500.0], [0.0, 0.0, 3000.0]):
        R, t = look_at(eye, [0.0, 0.0, 0.0], (0.0, 1.0, 0.0))
        bad.append(project_world(rectangle_corners(a, b), R, t, K))
    res = calibrate(np.concatenate([good, np.stack(bad)]), 4)
    ok = [i for i, _ in res.rejected_views] == [4, 5, 6] and bool(np.allclose(res.array, K.array, rtol=1e-9))
    return {"degenerate_view_rejected": {"value": ok, "note": "views with n_z = 0, o_z = 0 and a fronto-parallel view "
                                         "added to 4 good ones are rejected (|Fp - 1| < eps, (18)) and the 4 good "
                                         "views still give the exact intrinsics"}}


def noise_free_cell(task: tuple[CalibrationSequence, int, int, int]) -> tuple[float, float, float]:
    """``(max relative error, max error / (cond eps), cond of the worst trial)`` of model ``model``'s noise-free
    closed form on the ``trials`` trials of the (``n`` views, sigma 0) cell of ``seq`` (an engine task)."""
    seq, model, n, trials = task
    cell = make_cell(seq, n, 0.0, trials)
    K = seq.camera
    res = calibrate(cell.uv, model, principal_point=(K.u0, K.v0) if model == 1 else None)
    err = np.max(np.abs(res.array / K.array - 1), -1)
    i = int(np.argmax(err))
    ratio = float(np.max(err / (np.asarray(res.cond) * np.finfo(float).eps)))
    return float(err[i]), ratio, float(np.asarray(res.cond)[i])


def noise_free_sweep(c1, c1sq, trials: int, engine: Engine | None = None) -> tuple[float, float, float]:
    """Max relative error, max error / (cond eps), and the cond of the worst trial, over the sigma = 0 cells."""
    tasks = [(seq, model, n, trials) for n in N_VIEWS for seq, model in ((c1, 4), (c1sq, 3), (c1sq, 1))]
    worst, ratio, cond = 0.0, 0.0, 1.0
    for err, r, c in (engine or Engine(workers=1)).map(noise_free_cell, tasks, desc="noise-free", chunksize=1):
        if err > worst:
            worst, cond = err, c
        ratio = max(ratio, r)
    return worst, ratio, cond


def headline(df: pd.DataFrame) -> dict:
    """The headline cells of the accuracy table (12 views at 0.5 px, 20 views at 0.2 px) as values."""
    out = {}
    c1 = df[df.camera == "calibration_c1"]
    for n, s in ((12, 0.5), (20, 0.2)):
        tag = f"n{n}_s{str(s).replace('.', '')}"
        for meth, m, key in (("closed_form", 4, "cf4"), ("ml_refined", 4, "ml4"), ("crb", 4, "crb4")):
            r = c1[(c1.method == meth) & (c1.model == m) & (c1.n_views == n) & (c1.sigma_px == s)].iloc[0]
            for col, nm in (("rms_rel_kx", "rms_rel_kx"), ("rms_v0_px", "rms_v0_px"), ("rms_u0_px", "rms_u0_px")):
                out[f"{key}_{nm}_{tag}"] = {"value": float(r[col]), "note": f"C1, {meth} model {m}, {n} views, "
                                            f"sigma {s} px, RMS over {int(r.valid)} trials"}
    return out


def accuracy_study(c1: CalibrationSequence, c2: CalibrationSequence, c1sq: CalibrationSequence, trials: int = 1000,
                   refine_trials: int = REFINE_TRIALS, tilt_refine_trials: int = REFINE_TRIALS,
                   progress: Callable[[str], None] | None = None,
                   engine: Engine | None = None) -> tuple[dict[str, pd.DataFrame], dict]:
    """The whole calibration-accuracy study: ``({table name: DataFrame}, values)``.

    Tables ``calibration_accuracy`` (sigma x views, closed forms, bound, ML refinement), ``calibration_tilt``
    and ``calibration_single_trial``; values: the single seeded trials of C1 and C2 (closed form, refined,
    Cramer-Rao sd), the minimal view counts, the degenerate-view check, the noise-free exactness and the
    headline cells. The cells are tasks of ``engine`` (:mod:`study.experiments.engine`; default: serial).
    """
    acc = accuracy_table(c1, c1sq, trials, refine_trials, progress, engine)
    tilt = tilt_table(c1, trials, tilt_refine_trials, progress=progress, engine=engine)
    vals: dict = {}
    est_rows = []
    for tag, seq in (("c1", c1), ("c2", c2)):
        cf, ml, sd, note = one_trial(seq)
        for j, k in enumerate(("kx", "ky", "u0", "v0")):
            vals[f"{tag}_{k}"] = {"value": float(cf[j]), "note": "closed form model 4, " + note}
            vals[f"{tag}_{k}_refined"] = {"value": float(ml[j]), "note": "ML refinement, " + note}
            vals[f"{tag}_{k}_crb_sd"] = {"value": float(sd[j]), "note": "Cramer-Rao standard deviation (px) for "
                                         "the same views and noise, " + note}
        est_rows += [{"camera": seq.name, "method": m, **dict(zip(("kx", "ky", "u0", "v0"), e)),
                      **{f"true_{k}": v for k, v in seq.camera.as_dict().items()}, "note": note}
                     for m, e in (("closed_form", cf), ("ml_refined", ml))]
    mv = minimal_views(c1, c1sq)
    worst = max(mv.pop("_worst1"), mv.pop("_worst3"), mv.pop("_worst4"))
    nf_max, nf_ratio, nf_cond = noise_free_sweep(c1, c1sq, trials, engine)
    vals.update(mv)
    vals.update(degenerate_check(c1))
    vals["noise_free_max_rel_error"] = {
        "value": max(worst, nf_max),
        "note": f"largest relative error of kx, ky, u0, v0 of the noise-free closed forms (model 4 on C1, models 3 and 1 "
                f"on square-pixel C1) over the sigma = 0 cells ({trials} trials x {len(N_VIEWS)} view counts) and the "
                f"minimal-view checks; the worst trial is a 4-view set whose stacked system (17) has condition number "
                f"{nf_cond:.1e}: the error is rounding amplified by the conditioning"}
    vals["noise_free_max_error_over_cond_eps"] = {
        "value": nf_ratio, "note": "max over the same trials of relative error / (condition number of (17)/(21) x 2.2e-16): "
                                   "the noise-free closed forms are exact to rounding times conditioning"}
    vals.update(headline(acc))
    tables = {"calibration_accuracy": acc, "calibration_tilt": tilt, "calibration_single_trial": pd.DataFrame(est_rows)}
    return tables, vals


#: the roll ranges (+- deg) of :func:`roll_table`
ROLLS = (0.0, 20.0, 45.0, 90.0, 180.0)


def roll_cell(task: tuple[CalibrationSequence, int, float]) -> list[dict]:
    """Rows of roll range ``i`` (+-``r`` deg) of :func:`roll_table` (an engine task)."""
    seq, i, r = task
    s = dataclasses.replace(seq, views=dataclasses.replace(seq.views, roll_deg=(-r, r)))
    cell = make_cell(s, 12, 0.2, 1000, tilt_code=100 + i)
    return [{"roll_range_deg": r, **row} for row in closed_form_rows(cell, [4]) + bound_rows(cell, [4])]


def roll_table(seq: CalibrationSequence, progress: Callable[[str], None] | None = None,
               engine: Engine | None = None) -> pd.DataFrame:
    """Model-4 closed form and Cramer-Rao bound against the spread of the views' roll about the optical axis.

    With the paper's narrow field of view (kx ~ 2500 px over 768 px) every vanishing point lies far outside the
    image; when all views keep the horizon of the rectangle's plane level (small roll), the principal point's
    coordinate across the horizon trades off against the focal length and is nearly unobservable. 12 views,
    0.2 px, 1000 trials per roll range, ``seq``'s sampler otherwise; one task per roll range on ``engine``.
    """
    out = (engine or Engine(workers=1)).map(roll_cell, [(seq, i, r) for i, r in enumerate(ROLLS)],
                                            desc="calibration roll", chunksize=1)
    if progress is not None:
        for r in ROLLS:
            progress(f"  roll +-{r:g} deg done")
    return pd.DataFrame([row for rows in out for row in rows], columns=["roll_range_deg"] + COLUMNS)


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
