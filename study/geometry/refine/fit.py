"""The estimators of :mod:`study.geometry.refine`: :func:`refine` (one problem, with the screening of its views and
honest error bars) and :func:`refine_batch` (independent trials at once, for Monte-Carlo sweeps), and their
results."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Hashable, Sequence

import numpy as np
from scipy import special

from study.errors import DegenerateGeometryError, InputError
from study.geometry.calibration import MIN_VIEWS, CalibrationResult, calibrate, check_model
from study.geometry.camera import Intrinsics
from study.geometry.refine.covariance import _covariance, _information, _named_sd, _param_names
from study.geometry.refine.inputs import (_as_k4, _batch_starts, _check_aspect, _check_corners, _distortion_spec,
                                          _parse_edges)
from study.geometry.refine.problem import (_DIST_NAMES, _NQ, _attach_edges, _evaluate, _homographies, _init_edges,
                                           _initial_poses, _Problem, _State)
from study.geometry.refine.screening import RESIDUAL_FLOOR_PX, _duplicates, _robust_fit, _view_stats, _warnings
from study.geometry.refine.solver import (_BADSTART, _CONV, _FEW, _MAXIT, _RANOFF, _SINGULAR, _STALL, STATUS,
                                          _lm)


# ------------------------------------------------------------------------------------------ results
@dataclass
class RefinementResult:
    """Maximum-likelihood intrinsics (and distortion) with standard errors.

    ``stderr``: ``sqrt(diag(s^2 S^-1))`` (``s^2`` the residual variance, or ``sigma_px^2`` when given) for
    ``kx, ky, u0, v0`` (for models 1/3 ``kx == ky == k``; 0 for the fixed principal point of model 1),
    ``aspect`` and the estimated distortion coefficients (``k1``, ``k2``). ``ci95``: 95 % intervals (Student's
    t on ``dof`` degrees of freedom when sigma is estimated, normal when given). ``R`` (n_used, 3, 3), ``t``
    (n_used, 3) in units of the rectangle's half-width ``a``, in the order of ``views_used`` (indices into the
    input). ``distortion``: ``[k1, k2, p1, p2, k3]`` (OpenCV's order). ``rejected_views``: ``(index, reason)``.
    ``cov``: covariance of ``param_names`` (intrinsics of the model, aspect, distortion, line offsets).
    ``line_offsets``: ``{("x" | "y", line_id): offset in units of a}`` of the extra lines.
    """

    intrinsics: Intrinsics
    stderr: dict[str, float]
    rms_reprojection_px: float
    initial_rms_px: float
    R: np.ndarray
    t: np.ndarray
    aspect: float
    model: int
    views_used: list[int]
    nfev: int
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5))
    warnings: list[str] = field(default_factory=list)
    rejected_views: list[tuple[int, str]] = field(default_factory=list)
    sigma_px: float = 0.0
    sigma_given: bool = False
    dof: int = 0
    ci95: dict[str, tuple[float, float]] = field(default_factory=dict)
    cov: np.ndarray | None = None
    param_names: tuple[str, ...] = ()
    line_offsets: dict[tuple[str, Hashable], float] = field(default_factory=dict)
    line_stderr: dict[tuple[str, Hashable], float] = field(default_factory=dict)
    edge_rms_px: float | None = None
    view_pvalues: np.ndarray | None = None


@dataclass
class BatchRefinementResult:
    """Results of :func:`refine_batch` for T independent trials.

    ``intrinsics`` (T, 4) ``[kx, ky, u0, v0]``, ``aspect`` (T,), ``distortion`` (T, 5), ``stderr`` (T, g) for
    ``param_names``, ``cov`` (T, g, g), ``rms_reprojection_px`` (T,), ``sigma_px`` (T,) (estimated or given),
    ``status`` (T,) codes of :data:`STATUS` (0 = converged), ``ok`` = status == 0, ``nfev`` (T,),
    ``R`` (T, n, 3, 3), ``t`` (T, n, 3), ``view_ok`` (T, n): the views each trial used (a view that is no
    convex quadrilateral is left out). Trials that failed hold their last iterate and stderr 0.
    """

    intrinsics: np.ndarray
    aspect: np.ndarray
    distortion: np.ndarray
    stderr: np.ndarray
    cov: np.ndarray
    param_names: tuple[str, ...]
    rms_reprojection_px: float | np.ndarray
    sigma_px: np.ndarray
    status: np.ndarray
    nfev: np.ndarray
    R: np.ndarray
    t: np.ndarray
    view_ok: np.ndarray
    model: int
    dof: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.status == _CONV


def _batch_median(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    xs = np.sort(np.where(m, x, np.inf), -1)
    cnt = m.sum(-1)
    lo = np.clip((cnt - 1) // 2, 0, x.shape[-1] - 1)
    hi = np.clip(cnt // 2, 0, x.shape[-1] - 1)
    med = 0.5 * (np.take_along_axis(xs, lo[:, None], -1)[:, 0] + np.take_along_axis(xs, hi[:, None], -1)[:, 0])
    return np.where(cnt > 0, med, 1.0)


def _second_starts(c: np.ndarray, k4: np.ndarray, model: int) -> tuple[np.ndarray, np.ndarray]:
    """Second starts ``(T, 4)`` and ``valid (T,)`` for fits that failed from the closed form: (19) of model 1
    (``k`` from the vanishing points) with the principal point at the centroid of all corners (the start's
    for model 1, whose principal point is fixed). A closed form 4-10x off in kx with the principal point
    thousands of pixels away (4-5 views, 0.2-1 px) left every joint step behind the camera or running off;
    from this start the same fits converge in a few steps to the likelihood's maximum near the truth."""
    pp = k4[:, 2:] if model == 1 else c.reshape(len(c), -1, 2).mean(1)
    res = calibrate(c, 1, principal_point=pp)
    k = res.array
    return k, np.asarray(res.valid, bool) & np.all(np.isfinite(k), -1) & np.all(k[:, :2] > 0, -1)


# ------------------------------------------------------------------------------------- refine_batch
def refine_batch(corners: np.ndarray, initial: np.ndarray | CalibrationResult, model: int = 4, *,
                 distortion: str | np.ndarray = "none", aspect: float | None = None, sigma_px: float | None = None,
                 max_iter: int = 100, ftol: float = 1e-6, max_change: float = 10.0) -> BatchRefinementResult:
    """Maximum-likelihood refinement of T independent problems at once (Monte-Carlo sweeps).

    Parameters
    ----------
    corners : (T, n, 4, 2) array
        P1..P4 of every view of every trial (pixels).
    initial : (T, 4) or (4,) array, or batched CalibrationResult
        ``[kx, ky, u0, v0]`` per trial (model 1 keeps its principal point, models 1/3 start at the mean of kx,
        ky). A trial without a valid start (a closed form that failed, ``valid`` False, or kx, ky <= 0) gets
        status 3 instead of an exception.
    model : {1, 3, 4}
        As in :func:`refine`.
    distortion : {"none", "k1", "k1k2"} or array
        As in :func:`refine`.
    aspect : float, optional
        The known ``b / a`` (then not estimated).
    sigma_px : float, optional
        Known corner noise; by default each trial's residual variance.
    max_iter, ftol, max_change : int, float, float
        As ``max_nfev``, ``ftol``, ``max_change`` of :func:`refine`.

    Returns
    -------
    BatchRefinementResult
        Per trial the estimates, standard errors, covariance, RMS, ``status`` (:data:`STATUS`, 0 = converged),
        iterations, poses and the views used.

    Notes
    -----
    Every trial runs the Levenberg-Marquardt of :func:`refine`, vectorized over the trials (each with its own
    damping, convergence, variable projection and status); once fewer than a quarter are running the loop
    continues on those only, and the last one running continues alone with the bookkeeping of :func:`refine`
    (the same steps: the results are those of :func:`refine` on each trial). Views that are no convex quadrilateral are left out of their trial (``view_ok``).
    No duplicate, extent or outlier screening: use :func:`refine` for that. Failures never raise (only
    malformed input does: :class:`InputError`).

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, eqs. (1)-(3); Triggs, McLauchlan, Hartley, Fitzgibbon,
    "Bundle adjustment - a modern synthesis", 1999 (the Schur complement).
    """
    model = check_model(model)
    c = _check_corners(corners, 4)
    Tn, n = c.shape[:2]
    k4, bad_start = _batch_starts(initial, Tn)
    if sigma_px is not None and not (np.isfinite(sigma_px) and sigma_px > 0):
        raise InputError(f"sigma_px: expected a positive number or None, got {sigma_px!r}")
    if model != 4:
        k4 = k4.copy()
        k4[:, :2] = 0.5 * (k4[:, :1] + k4[:, 1:2])
    dfree, dist0 = _distortion_spec(distortion)
    rho_fix = _check_aspect(aspect)
    pb = _Problem(c=c, model=model, dfree=dfree, dist_on=bool(dfree) or bool(np.any(dist0)), rho_free=rho_fix is None)
    R0, t0, rhos, vok = _initial_poses(c, k4, dist0 if pb.dist_on else None)
    st = _State(k4.copy(), _batch_median(rhos, vok) if rho_fix is None else np.full(Tn, rho_fix),
                np.broadcast_to(dist0, (Tn, 5)).copy(),
                np.zeros((Tn, 0)), R0, t0)
    vw = vok.astype(float)
    cnt = vok.sum(1)
    few = 8 * cnt <= pb.g + 6 * cnt
    fit = _lm(pb, st, vw, k4, max_iter, ftol, max_change)
    retry = np.isin(fit.status, (_MAXIT, _RANOFF, _STALL)) & ~bad_start & ~few
    if retry.any():  # a second start for the failed trials (see _second_starts); kept where it converges
        ix = np.flatnonzero(retry)
        k2, v2 = _second_starts(c[ix], k4[ix], model)
        ix, k2 = ix[v2], k2[v2]
        if len(ix):
            sub = _Problem(c=c[ix], model=model, dfree=dfree, dist_on=pb.dist_on, rho_free=pb.rho_free)
            R2, t2, rh2, vok2 = _initial_poses(c[ix], k2, dist0 if pb.dist_on else None)
            st2 = _State(k2.copy(), _batch_median(rh2, vok2) if rho_fix is None else np.full(len(ix), rho_fix),
                         np.broadcast_to(dist0, (len(ix), 5)).copy(), np.zeros((len(ix), 0)), R2, t2)
            f2 = _lm(sub, st2, vw[ix], k2, max_iter, ftol, max_change)
            take = f2.status == _CONV
            j = ix[take]
            fit.status[ix] = np.where(take, _CONV, fit.status[ix])
            fit.nfev[ix] += f2.nfev
            for a in ("kin", "rho", "dist", "lines", "R", "t"):
                getattr(fit.st, a)[j] = getattr(f2.st, a)[take]
            fit.Ja[j], fit.Ga[j], fit.cost[j] = f2.Ja[take], f2.Ga[take], f2.cost[take]
            k4 = k4.copy()
            k4[j] = k2[take]
            fit.schur = None
    status = np.where(few, _FEW, np.where(bad_start, _BADSTART, fit.status))
    # crawled along the kx / ky bound until the iteration limit: the likelihood grows beyond it (as in refine)
    crawl = np.any(np.abs(np.log(fit.st.kin[:, :2] / k4[:, :2])) > 0.99 * np.log(max_change), -1)
    status = np.where((status == _MAXIT) & crawl, _RANOFF, status)
    S, _, C = _information(fit.Ga, vw, fit.schur)
    cov, iok, _, _, _ = _covariance(S, C)
    dof = 8 * cnt - (pb.g + 6 * cnt)
    s2 = fit.cost / np.maximum(dof, 1) if sigma_px is None else np.full(Tn, float(sigma_px) ** 2)
    status = np.where((status == _CONV) & ~iok, _SINGULAR, status)
    cov = cov * s2[:, None, None]
    good = status == _CONV
    cov = np.where(good[:, None, None], cov, 0.0)
    se = np.sqrt(np.clip(np.einsum("tii->ti", cov), 0.0, None))
    rms = np.sqrt(fit.cost / np.maximum(4 * cnt, 1))
    return BatchRefinementResult(intrinsics=fit.st.kin, aspect=fit.st.rho, distortion=fit.st.dist, stderr=se,
                                 cov=cov, param_names=_param_names(model, dfree, (), pb.rho_free),
                                 rms_reprojection_px=np.where(np.isfinite(rms), rms, 0.0), sigma_px=np.sqrt(s2),
                                 status=status, nfev=fit.nfev, R=fit.st.R, t=fit.st.t, view_ok=vok, model=model,
                                 dof=dof)


# ------------------------------------------------------------------------------------------ refine
def refine(corners: np.ndarray, initial: CalibrationResult | Intrinsics | np.ndarray, model: int = 4, *,
           distortion: str | np.ndarray = "none", edge_points: Sequence | None = None, aspect: float | None = None,
           sigma_px: float | None = None, max_nfev: int = 100, ftol: float = 1e-6, max_change: float = 10.0,
           reject_outliers: bool = True, alpha: float = 0.01, duplicate_px: float | None = None,
           min_extent_px: float = 10.0, edge_sigma_ratio: float = 1.0) -> RefinementResult:
    """Maximum-likelihood intrinsics and lens distortion from rectangle corners (beyond the paper: the refinement
    of its closed forms), with screening of the views and honest error bars.

    Parameters
    ----------
    corners : (n, 4, 2) array
        Observed image corners P1..P4 of Fig. 1 of one rectangle in each of n views (pixels).
    initial : CalibrationResult, Intrinsics or (4,) array
        The start ``[kx, ky, u0, v0]``, normally the closed form of ``calibrate``; model 1 keeps its principal
        point fixed.
    model : {1, 3, 4}
        4: kx, ky, u0, v0; 3: k, u0, v0; 1: k.
    distortion : {"none", "k1", "k1k2"} or array of up to 5 numbers
        Lens distortion (OpenCV's radial-tangential model, :mod:`distortion`): estimated jointly ("k1", "k1k2";
        the other coefficients zero) or fixed known coefficients ``[k1, k2, p1, p2, k3]``.
    edge_points : sequence of ViewEdges (or mappings / four side arrays / None), one per view, optional
        Sub-pixel points on the imaged sides P1P2, P2P3, P3P4, P4P1 and on extra lines parallel to them
        (:class:`ViewEdges`); each adds its distance to the imaged, distorted line (plumb-line information).
    aspect : float, optional
        The known ``b / a``; by default unknown and estimated.
    sigma_px : float, optional
        The corner noise (px per coordinate) if known; by default estimated from the residuals.
    max_nfev, ftol : int, float
        Iteration limit and tolerance of Levenberg-Marquardt (the predicted relative decrease of the cost by the
        next step, which is then applied).
    max_change : float
        kx, ky must stay within this factor of the start; a fit whose likelihood grows only beyond it "ran off".
    reject_outliers : bool
        Test every view's residual against the others and reject the views that fail (see Notes).
    alpha : float
        Family-wise level of that test (Bonferroni: ``alpha / n`` per view).
    duplicate_px : float, optional
        RMS corner difference up to which two views are the same pose (default ``max(1 px, 4 sigma_px)``).
    min_extent_px : float
        Views with ``sqrt(area) < max(min_extent_px, 20 sigma_px)`` are rejected.
    edge_sigma_ratio : float
        Noise of an edge point's distance to its line relative to a corner coordinate's.

    Returns
    -------
    RefinementResult
        The refined :class:`Intrinsics`, ``distortion`` (k1, k2, p1, p2, k3), ``aspect`` b/a, standard errors
        ``stderr`` and 95 % intervals ``ci95`` (from the Schur complement of the Fisher information, scaled by
        the residual variance or ``sigma_px^2``), the covariance, the RMS reprojection errors, each used view's
        pose ``R``, ``t`` (units of a), ``views_used``, ``rejected_views`` as ``(index, reason)`` and
        ``warnings`` naming weakly determined parameters.

    Raises
    ------
    InputError
        Malformed input.
    DegenerateGeometryError
        Too few usable views (redundancy 8n > 6n + unknowns), singular information (e.g. all views
        fronto-parallel), or no likelihood maximum near the start even after rejecting disagreeing views.

    Notes
    -----
    Before the fit, views that are no convex quadrilateral, too small, or exact / near duplicates are rejected.
    After it, each view's residual sum of squares is tested on its own degrees of freedom ``m_i - 6 -
    tr(S^-1 S_i)`` (deletion F test against the other views); the worst failing view is rejected and
    the fit repeated. When the fit runs off, a per-view reweighted (Cauchy) fit and then leave-one-out find
    the disagreeing view. The solver is described in the module docstring (Levenberg-Marquardt with the
    Schur complement of the per-view pose blocks, variable projection on demand).

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, eqs. (1)-(3); Triggs, McLauchlan, Hartley, Fitzgibbon,
    "Bundle adjustment - a modern synthesis", 1999 (the Schur complement); Nielsen, "Damping parameter in
    Marquardt's method", IMM-REP-1999-05 (the damping update); Golub, Pereyra, "Separable nonlinear least
    squares", Inverse Problems 19, 2003 (variable projection); Devernay, Faugeras, "Straight lines have to be
    straight", MVA 13, 2001 (plumb-line distortion).

    Examples
    --------
    >>> from study import Intrinsics, calibrate, refine, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=8, seed=1, noise_px=0.2)
    >>> r = refine(v.corners, calibrate(v.corners, 4), 4)
    >>> bool(abs(r.intrinsics.kx - 2499.9) < 3 * r.stderr["kx"]), bool(r.stderr["kx"] < 0.01 * 2499.9)
    (True, True)
    """
    model = check_model(model)
    c = _check_corners(corners, 3)
    n_in = len(c)
    k4 = _as_k4(initial).astype(float)
    if model != 4:
        k4[:2] = 0.5 * (k4[0] + k4[1])
    dfree, dist0 = _distortion_spec(distortion)
    rho_fix = _check_aspect(aspect)
    if sigma_px is not None and not (np.isfinite(sigma_px) and sigma_px > 0):
        raise InputError(f"sigma_px: expected a positive number or None, got {sigma_px!r}")
    if not (np.isfinite(edge_sigma_ratio) and edge_sigma_ratio > 0):
        raise InputError(f"edge_sigma_ratio: expected a positive number, got {edge_sigma_ratio!r}")
    if not (0 < alpha < 1):
        raise InputError(f"alpha: expected a level in (0, 1), got {alpha!r}")
    groups, line_keys = _parse_edges(edge_points, n_in)
    sig = float(sigma_px) if sigma_px is not None else None

    # --- screening before the fit
    rejected: list[tuple[int, str]] = []
    H_all, quad_ok, ext = _homographies(c)
    min_ext = max(float(min_extent_px), 20.0 * (sig or 0.0))
    good = quad_ok & (ext >= min_ext)
    if not good.all():
        for i in np.flatnonzero(~good):
            if not quad_ok[i]:
                rejected.append((int(i), "corners are no convex quadrilateral in the order P1..P4 (degenerate, crossed "
                                         "or not the image of a rectangle in front of the camera)"))
            else:
                rejected.append((int(i), f"too small: extent sqrt(area) = {ext[i]:.3g} px < {min_ext:.3g} px "
                                         "(max(min_extent_px, 20 sigma)): carries no information on the intrinsics"))
    keep = np.flatnonzero(good).tolist()
    tol = duplicate_px if duplicate_px is not None else max(1.0, 4.0 * (sig or 0.0))
    dups = _duplicates(c, keep, tol)
    if dups:
        rejected += dups
        gone = {i for i, _ in dups}
        keep = [i for i in keep if i not in gone]
    used = np.array(keep, dtype=int)
    n = len(used)
    pb = _Problem(c=c[used][None], model=model, dfree=dfree, dist_on=bool(dfree) or bool(np.any(dist0)),
                  rho_free=rho_fix is None)
    lk_used = []
    if groups is not None:
        lk_used = _attach_edges(pb, groups, line_keys, used, edge_sigma_ratio) or []
    erows = (lambda a: int(np.sum(pb.e_w[a] > 0))) if pb.edges else (lambda a: 0)

    min_views = max(MIN_VIEWS[model], 2)

    def need(a):
        """May the views ``a`` remain after a rejection? At least the model's minimum number of views
        (``MIN_VIEWS`` of the closed forms, 2 for model 1) and 3 residual degrees of freedom: a nearly
        saturated fit (e.g. 3 views for model 4: 1 dof) fits its corners almost exactly and reports error bars
        that mean nothing."""
        na_ = int(np.count_nonzero(a))
        return na_ >= min_views and 2 * na_ + erows(a) - pb.g >= 3

    if n == 0 or 2 * n + (int(np.sum(pb.e_w > 0)) if pb.edges else 0) <= pb.g:
        rej = (f" ({len(rejected)} rejected: " + "; ".join(f"view {i}: {w}" for i, w in rejected[:3]) + ")") if rejected else ""
        raise DegenerateGeometryError(f"corners: {n} usable views leave no redundancy for the model-{model} "
                                      f"refinement (needs 8 n > 6 n + {pb.g} parameters){rej}")

    # --- start: poses and aspect from each view's homography with the initial intrinsics
    k0 = k4[None]
    R0, t0, rhos, _ = _initial_poses(pb.c, k0, dist0 if pb.dist_on else None, (H_all[used][None], quad_ok[used][None]))
    if rho_fix is None:
        rs = np.sort(rhos[0])
        rho0 = float(0.5 * (rs[(n - 1) // 2] + rs[n // 2]))  # the median, as in refine_batch
    else:
        rho0 = rho_fix
    st0 = _State(k0.copy(), np.array([rho0]), dist0[None].copy(), np.zeros((1, pb.nl)), R0, t0)
    if pb.edges:
        _init_edges(pb, st0)

    def run(alive_, st_):
        return _lm(pb, st_.copy(), alive_[None].astype(float), k0, max_nfev, ftol, max_change)

    alive = np.ones(n, dtype=bool)
    fit = run(alive, st0)
    total_nfev = int(fit.nfev[0])
    if pb.edges:  # the corner rows of the start
        r0 = _evaluate(pb, st0, np.ones((1, n)))[0][0, :, :8, -1]
        init_rms = float(np.sqrt(np.sum(r0 * r0) / (4 * n)))
    else:
        init_rms = float(np.sqrt(fit.cost0[0] / (4 * n)))
    notes: list[str] = []
    if fit.status[0] in (_MAXIT, _RANOFF, _STALL):  # a second start (see _second_starts)
        k2, v2 = _second_starts(pb.c, k0, model)
        if v2[0]:
            R2, t2, rh2, _ = _initial_poses(pb.c, k2, dist0 if pb.dist_on else None)
            rho2 = float(np.median(rh2[0])) if rho_fix is None else rho_fix
            st2 = _State(k2.copy(), np.array([rho2]), dist0[None].copy(), np.zeros((1, pb.nl)), R2, t2)
            if pb.edges:
                _init_edges(pb, st2)
            f2 = _lm(pb, st2.copy(), alive[None].astype(float), k2, max_nfev, ftol, max_change)
            total_nfev += int(f2.nfev[0])
            if f2.status[0] == _CONV:
                notes.append(f"the refinement from the start (kx, ky = {k0[0, 0]:.4g}, {k0[0, 1]:.4g}, u0, v0 = "
                             f"{k0[0, 2]:.4g}, {k0[0, 3]:.4g}) failed ({STATUS[int(fit.status[0])].split(':')[0]}); it "
                             "converged from model 1 with the principal point at the corners' centroid instead")
                fit, k0, st0 = f2, k2, st2
    info = None  # (S, Si, C, p) of ``fit``

    for _round in range(n):
        if fit.status[0] == _CONV:
            S, Si, C = _information(fit.Ga, fit.vw, fit.schur)
            covs = _covariance(S, C)
            if not reject_outliers:
                info = (covs, None)
                break
            rss, dof, p = _view_stats(fit, pb, covs[0] if covs[1][0] else None, Si)
            info = (covs, p)
            rows = 8.0 + (np.sum(pb.e_w > 0, -1) if pb.edges else 0.0)
            pm = np.where(alive & (rss > rows * RESIDUAL_FLOOR_PX ** 2), p, 1.0)
            worst = int(np.argmin(pm))
            if not pm[worst] < alpha / alive.sum():
                break
            trial = alive.copy()
            trial[worst] = False
            if not need(trial):
                notes.append(f"view {int(used[worst])} fails the residual test (p = {pm[worst]:.2g}) but cannot be "
                             "spared (too few views left)")
                break
            s2w = float((rss[alive].sum() - rss[worst]) / max(dof[alive].sum() - dof[worst], 1e-9))
            mi = 8 + erows(np.eye(n, dtype=bool)[worst])
            rejected.append((int(used[worst]),
                             f"disagrees with the other views: RMS residual {np.sqrt(rss[worst] / mi):.3g} px vs "
                             f"{np.sqrt(s2w):.3g} px of the others ({dof[worst]:.2g} degrees of freedom, p = {pm[worst]:.2g} < "
                             f"alpha / n = {alpha / alive.sum():.2g})"))
            alive = trial
            fit = run(alive, fit.st)
            total_nfev += int(fit.nfev[0])
            continue
        # the plain fit ran off, hit the iteration limit or started invalid
        info = None
        if not reject_outliers:
            break
        rfit, w = _robust_fit(pb, st0, alive[None].astype(float), k0, max_nfev, max_change)
        total_nfev += int(rfit.nfev[0])
        out = alive & (w < 0.1)
        if rfit.status[0] == _CONV and out.any() and need(alive & ~out):
            for i in np.flatnonzero(out):
                rejected.append((int(used[i]), f"disagrees with the other views (robust fit weight {w[i]:.2g} < 0.1; "
                                               f"the fit with it: {STATUS[int(fit.status[0])]})"))
            alive &= ~out
            fit = run(alive, rfit.st)
            total_nfev += int(fit.nfev[0])
            continue
        # last resort: leave one view out at a time, keep the omission that converges with the lowest cost
        best = None
        for i in np.flatnonzero(alive):
            trial = alive.copy()
            trial[i] = False
            if not need(trial):
                continue
            f = run(trial, st0)
            total_nfev += int(f.nfev[0])
            if f.status[0] == _CONV and (best is None or f.cost[0] < best[1].cost[0]):
                best = (i, f)
        if best is None:
            break
        i, f = best
        rejected.append((int(used[i]), f"with it the fit: {STATUS[int(fit.status[0])]}; without it the fit converges "
                                       f"(kx = {f.st.kin[0, 0]:.5g}, ky = {f.st.kin[0, 1]:.5g})"))
        if not notes or "runs off" not in notes[-1]:
            notes.append("the fit with all views runs off: the views may disagree with the model as a whole "
                         "(unmodelled lens distortion? try distortion='k1' or 'k1k2'), not only the rejected one")
        alive[i] = False
        fit = f

    st = fit.st
    kin = st.kin[0]
    if fit.status[0] == _MAXIT and np.any(np.abs(np.log(kin[:2] / k0[0, :2])) > 0.99 * np.log(max_change)):
        fit.status[0] = _RANOFF  # crawled along the kx / ky bound: the likelihood grows beyond it
    if fit.status[0] != _CONV:
        if fit.status[0] == _RANOFF:
            msg = (f"corners: the likelihood has no maximum near the start (kx, ky ran from {k4[0]:.4g}, {k4[1]:.4g} "
                   f"to {kin[0]:.4g}, {kin[1]:.4g}, the bound of a factor {max_change:g}): these views do not determine "
                   "the intrinsics")
        elif fit.status[0] == _STALL:
            msg = (f"corners: the maximum-likelihood refinement stalled at kx, ky = {kin[0]:.4g}, {kin[1]:.4g} (start "
                   f"{k4[0]:.4g}, {k4[1]:.4g}): no step lowers the cost although the gradient does not vanish; a poor "
                   "start (check the closed form)")
        elif fit.status[0] == _MAXIT:
            msg = (f"corners: the maximum-likelihood refinement did not converge in {max_nfev} iterations (kx, ky "
                   f"moved from {k4[0]:.4g}, {k4[1]:.4g} to {kin[0]:.4g}, {kin[1]:.4g}): the likelihood is too flat "
                   "here; these views do not determine the intrinsics")
        else:
            msg = "corners: the start is invalid (a corner behind the camera or a non-finite value)"
        if rejected:
            msg += f" ({len(rejected)} view(s) rejected first: " + "; ".join(f"{i}: {w}" for i, w in rejected[:3]) + ")"
        raise DegenerateGeometryError(msg)

    # --- error bars
    if info is None:
        S, Si, C = _information(fit.Ga, fit.vw, fit.schur)
        info = (_covariance(S, C), None)
    (cov_u, iok, why, cond, _), pv = info
    if not iok[0]:
        raise DegenerateGeometryError("geometry: the Fisher information is singular (intrinsics not observable from "
                                      f"these views: {why})")
    na = int(alive.sum())
    dof_tot = 8 * na + erows(alive) - (pb.g + 6 * na)
    s2_hat = float(fit.cost[0]) / dof_tot
    s2 = sig ** 2 if sig is not None else s2_hat
    cov = cov_u[0] * s2
    sd = np.sqrt(np.maximum(cov.diagonal(), 0.0))
    named = _named_sd(sd, model, dfree, pb.rho_free)
    stderr = {k: float(v) for k, v in named.items()}
    quant = 1.959963984540054 if sig is not None else float(special.stdtrit(max(dof_tot, 1), 0.975))
    vals = {"kx": kin[0], "ky": kin[1], "u0": kin[2], "v0": kin[3], "aspect": float(st.rho[0])}
    vals.update({_DIST_NAMES[i]: float(st.dist[0, i]) for i in dfree})
    ci = {k: (float(vals[k] - quant * stderr[k]), float(vals[k] + quant * stderr[k])) for k in vals}
    off_l = _NQ[model] + pb.rho_free + len(dfree)
    lo_ = {key: float(st.lines[0, j]) for j, key in enumerate(lk_used)}
    ls_ = {key: float(sd[off_l + j]) for j, key in enumerate(lk_used)}

    warns = notes + _warnings(pb, st, alive, stderr, dfree, pb.c[0][alive], ext[used][alive], s2, float(cond[0]), pb.edges,
                              model, sig, s2_hat, dof_tot)
    if rejected:
        warns.append(f"{len(rejected)} of {n_in} views rejected (see rejected_views)")

    # --- residuals
    rr = fit.r[0]
    erms = None
    if not pb.edges:
        rms = float(np.sqrt(fit.cost[0] / (4 * na)))
    else:
        rms = float(np.sqrt(np.sum(rr[alive, :8] ** 2) / (4 * na)))
        ee = rr[alive, 8:][pb.e_w[alive] > 0] * edge_sigma_ratio
        erms = float(np.sqrt(np.mean(ee ** 2))) if ee.size else None
    rejected.sort()
    return RefinementResult(
        intrinsics=Intrinsics(float(kin[0]), float(kin[1]), float(kin[2]), float(kin[3])), stderr=stderr,
        rms_reprojection_px=rms, initial_rms_px=init_rms, R=st.R[0][alive], t=st.t[0][alive], aspect=float(st.rho[0]),
        model=model, views_used=used[alive].tolist(), nfev=total_nfev, distortion=st.dist[0].copy(), warnings=warns,
        rejected_views=rejected, sigma_px=float(np.sqrt(s2)), sigma_given=sig is not None, dof=int(dof_tot), ci95=ci,
        cov=cov, param_names=_param_names(model, dfree, lk_used, pb.rho_free), line_offsets=lo_, line_stderr=ls_,
        edge_rms_px=erms, view_pvalues=None if pv is None else pv[alive])
