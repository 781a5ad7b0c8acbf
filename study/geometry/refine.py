"""Maximum-likelihood refinement of the closed-form intrinsics, and the Cramer-Rao bound (beyond the paper).

The measurement model is the paper's (1)-(3): corner ``j`` of view ``i`` is ``proj(K, R_i X_j + t_i)`` plus
i.i.d. Gaussian pixel noise, with ``X_j = [s_j, rho t_j, 0]``, ``(s_j, t_j)`` = (1,1), (-1,1), (-1,-1),
(1,-1) for P1..P4 (Fig. 1 with the half-width ``a`` as the unit of length, so translations are in units of
``a``) and one unknown aspect ratio ``rho = b / a`` shared by all views. The parameters are the
intrinsics (model 4: kx, ky, u0, v0; model 3: k, u0, v0; model 1: k, principal point fixed), ``rho``, and
per view a rotation vector ``w_i`` (``R_i = exp([w_i]x) R0_i`` about the start ``R0_i``) and ``t_i``.
Minimizing the corner reprojection error is the maximum-likelihood estimate under that noise model. It is
solved by variable projection (``_solve_varpro``: the poses are optimized per view inside every evaluation,
scipy's Levenberg-Marquardt handles the 2-5 global unknowns). The Jacobian is analytic:

    d x_c / d w = -[R X]x J_l(w),  d x_c / d t = I,  d x_c / d rho = R[:, 1] t_j,
    d u / d x_c = [kx / z, 0, -kx x / z^2],  d v / d x_c = [0, ky / z, -ky y / z^2],

with ``J_l`` the left Jacobian of SO(3). The Cramer-Rao bound of the intrinsics for a given geometry is
the intrinsics block of ``sigma^2 (J^T J)^-1`` at the true parameters, taken through the Schur complement
of the block-diagonal pose part.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from study.geometry.calibration import CalibrationResult, check_corners, check_model, screen_views
from study.geometry.camera import Intrinsics, as_k
from study.geometry.so3 import exp_and_left_jacobian, skew
from study.errors import DegenerateGeometryError, InputError

_S = np.array([1.0, -1.0, -1.0, 1.0])
_T = np.array([1.0, 1.0, -1.0, -1.0])
_NAMES = {4: ("kx", "ky", "u0", "v0"), 3: ("k", "u0", "v0"), 1: ("k",)}
#: Largest accepted condition number of the unit-diagonal information matrix of the global unknowns
#: (intrinsics and aspect, poses eliminated). The study's cells reach 1.5e5 (4 views, or level horizons
#: that leave v0 nearly unobservable); exactly unobservable geometry gives ~1e16 or an indefinite matrix.
INFO_COND_MAX = 1e10
#: Smallest accepted fraction of a global unknown's information that survives the elimination of the poses
#: (``S_ii / A_ii``). The study's cells keep at least 5e-6; exactly unobservable parameters keep only the
#: rounding error of the subtraction, 1e-16 to 1e-12.
INFO_RETAINED_MIN = 1e-10


def _intr_from_params(p: np.ndarray, model: int, pp: np.ndarray | None) -> np.ndarray:
    if model == 4:
        return p[..., :4]
    if model == 3:
        return np.stack([p[..., 0], p[..., 0], p[..., 1], p[..., 2]], -1)
    return np.stack([p[..., 0], p[..., 0], np.broadcast_to(pp[..., 0], p[..., 0].shape),
                     np.broadcast_to(pp[..., 1], p[..., 0].shape)], -1)


def _residual_parts(k4: np.ndarray, rho: np.ndarray, w: np.ndarray, t: np.ndarray, R0: np.ndarray,
                    model: int, jac: bool = True):
    """Projections (..., n, 4, 2) and their Jacobian blocks, batched over a leading trial shape.

    ``k4`` (..., 4), ``rho`` (...,), ``w``, ``t`` (..., n, 3), ``R0`` (..., n, 3, 3). Returns ``uv`` and, with
    ``jac``, ``Jg`` (..., n, 4, 2, q + 1) (intrinsics of the model, then rho) and ``Jp`` (..., n, 4, 2, 6)
    (w, t of the view).
    """
    E, Jl = exp_and_left_jacobian(w)
    R = E @ R0
    X = np.stack([np.broadcast_to(_S, rho.shape + (4,)), rho[..., None] * _T, np.zeros(rho.shape + (4,))], -1)
    RX = np.einsum("...nij,...kj->...nki", R, X)  # (..., n, 4, 3)
    Xc = RX + t[..., None, :]
    x, y, z = Xc[..., 0], Xc[..., 1], Xc[..., 2]
    if np.any(~(z > 0)):
        return None
    kx, ky, u0, v0 = (k4[..., i][..., None, None] for i in range(4))
    xn, yn = x / z, y / z
    uv = np.stack([kx * xn + u0, ky * yn + v0], -1)
    if not jac:
        return uv
    D = np.zeros(z.shape + (2, 3))  # d(u, v) / d x_c, (..., n, 4, 2, 3)
    D[..., 0, 0] = kx / z
    D[..., 0, 2] = -kx * xn / z
    D[..., 1, 1] = ky / z
    D[..., 1, 2] = -ky * yn / z
    dw = -skew(RX) @ Jl[..., None, :, :]  # (..., n, 4, 3, 3)
    Jw = D @ dw
    Jt = D
    dr = R[..., :, 1][..., None, :] * _T[:, None]  # (..., n, 4, 3)
    Jr = D @ dr[..., None]
    Jk = np.zeros(z.shape + (2, {4: 4, 3: 3, 1: 1}[model]))
    if model == 4:
        Jk[..., 0, 0], Jk[..., 1, 1], Jk[..., 0, 2], Jk[..., 1, 3] = xn, yn, 1.0, 1.0
    elif model == 3:
        Jk[..., 0, 0], Jk[..., 1, 0], Jk[..., 0, 1], Jk[..., 1, 2] = xn, yn, 1.0, 1.0
    else:
        Jk[..., 0, 0], Jk[..., 1, 0] = xn, yn
    return uv, np.concatenate([Jk, Jr], -1), np.concatenate([Jw, Jt], -1)


def _schur_cov(Jg: np.ndarray, Jp: np.ndarray) -> np.ndarray:
    """Global block of ``(J^T J)^-1`` for J = [Jg | blockdiag(Jp_i)], batched: (..., g, g).

    ``Jg`` (..., n, m, g), ``Jp`` (..., n, m, 6) with ``m`` residuals per view. Raises when singular.

    Singular means numerically singular, not only exactly: the Schur complement ``S`` (the information on
    the global unknowns after the poses are eliminated) is scaled to unit diagonal, ``S_ij / sqrt(S_ii S_jj)``
    (which removes the units of kx, u0, rho, ...), and its condition number must stay below
    :data:`INFO_COND_MAX`; and each ``S_ii`` must keep more than :data:`INFO_RETAINED_MIN` of the
    information ``A_ii`` the parameter has with the poses held fixed (else ``S_ii`` is the rounding error
    of ``A_ii - B D^-1 B^T``, which the unit-diagonal scaling would hide). Without these tests, views that
    do not determine the intrinsics (all of them fronto-parallel: no vanishing point, the magnification
    trades off against the distances) gave an indefinite rounded ``S^-1`` whose negative variances were
    clipped to a standard deviation of 0, and :func:`refine` returned a camera with a near-zero error bar.
    """
    A = np.einsum("...nmi,...nmj->...ij", Jg, Jg)
    B = np.einsum("...nmi,...nmj->...nij", Jg, Jp)
    D = np.einsum("...nmi,...nmj->...nij", Jp, Jp)
    msg = "geometry: the Fisher information is singular (intrinsics not observable from these views"
    try:
        DinvBt = np.linalg.solve(D, np.swapaxes(B, -1, -2))
    except np.linalg.LinAlgError:
        raise DegenerateGeometryError(msg + ")") from None
    S = A - np.einsum("...nij,...njk->...ik", B, DinvBt)
    d = np.einsum("...ii->...i", S)
    dA = np.einsum("...ii->...i", A)
    ok = np.all(np.isfinite(S), axis=(-2, -1)) & np.all(d > INFO_RETAINED_MIN * dA, axis=-1)
    sd = np.sqrt(np.where(ok[..., None], d, 1.0))
    Sn = S / sd[..., :, None] / sd[..., None, :]
    Sn = np.where(ok[..., None, None], 0.5 * (Sn + np.swapaxes(Sn, -1, -2)), np.eye(S.shape[-1]))
    ev = np.linalg.eigvalsh(Sn)
    cond = ev[..., -1] / np.where(ev[..., 0] > 0, ev[..., 0], np.nan)
    ok &= ev[..., 0] > 0
    ok &= np.where(ok, cond, np.inf) < INFO_COND_MAX
    if not np.all(ok):
        bad = tuple(int(i) for i in np.argwhere(~ok)[0]) if ok.ndim else ()
        where = f"; trial {list(bad)}" if bad else ""
        with np.errstate(divide="ignore", invalid="ignore"):
            ret = float(np.min(d[bad] / dA[bad]))
        if not ret > INFO_RETAINED_MIN:
            why = f"a parameter keeps {ret:.2g} of its information once the poses are free"
        elif not ev[bad][0] > 0:
            why = "the information matrix is not positive definite"
        else:
            why = f"scaled condition number {float(cond[bad]):.3g} >= {INFO_COND_MAX:g}"
        raise DegenerateGeometryError(msg + f": {why}{where})")
    return np.linalg.inv(Sn) / sd[..., :, None] / sd[..., None, :]


@dataclass
class RefinementResult:
    """Maximum-likelihood intrinsics with standard errors (from ``s^2 (J^T J)^-1``, ``s^2`` the residual
    variance), RMS corner reprojection error before (closed form + per-view poses) and after, the per-view
    poses (``R`` (n, 3, 3), ``t`` (n, 3) in units of the rectangle's half-width ``a``) and ``aspect = b / a``."""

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


def _initial_poses(H: np.ndarray, k4: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-view ``R0 (n,3,3)``, ``t0 (n,3)`` (units of a) and aspect ``b/a`` from ``H' ~ K [r1, rho r2, t]``."""
    Kinv = np.linalg.inv(np.array([[k4[0], 0, k4[2]], [0, k4[1], k4[3]], [0, 0, 1.0]]))
    G = Kinv @ H
    g1, g2, g3 = G[..., 0], G[..., 1], G[..., 2]
    n1 = np.linalg.norm(g1, axis=-1)
    n2 = np.linalg.norm(g2, axis=-1)
    M = np.stack([g1 / n1[:, None], g2 / n2[:, None], np.cross(g1 / n1[:, None], g2 / n2[:, None])], -1)
    U, _, Vt = np.linalg.svd(M)
    dU = np.linalg.det(U @ Vt)
    U[..., -1] *= dU[:, None]
    R0 = U @ Vt
    return R0, g3 / n1[:, None], n2 / n1


def _as_k4(initial: object, name: str = "initial") -> np.ndarray:
    """One camera's ``[kx, ky, u0, v0]`` (4,) from an Intrinsics, a calibration result or an array."""
    k = as_k(initial, name)
    if k.shape != (4,):
        raise InputError(f"{name}: expected one camera [kx, ky, u0, v0], got shape {list(k.shape)}")
    return k


def _pose_step(k4, rho, w, t, R0, cu, model, lam):
    """Cost per view and a damped Gauss-Newton step of each view's pose (w, t) at fixed intrinsics."""
    out = _residual_parts(k4, rho, w, t, R0, model)
    if out is None:
        return None
    uv, Jg, Jp = out
    n = len(w)
    r = (uv - cu).reshape(n, 8)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(Jp)) and np.max(np.abs(r)) < 1e7):
        return None  # diverged (a trial pose far outside the image)
    Jp = Jp.reshape(n, 8, 6)
    N = np.einsum("nmi,nmj->nij", Jp, Jp)
    gvec = np.einsum("nmi,nm->ni", Jp, r)
    Nd = N + lam[:, None, None] * (np.einsum("nii->ni", N)[:, :, None] * np.eye(6))
    d = -np.linalg.solve(Nd, gvec[..., None])[..., 0]
    return np.sum(r * r, -1), d, r, Jg.reshape(n, 8, -1), Jp


def _optimal_poses(k4, rho, w, t, R0, cu, model, max_iter=100):
    """Per-view least-squares poses at fixed intrinsics and aspect: batched Levenberg-Marquardt on the 6
    pose parameters of each view (independent problems), warm-started from ``w, t``. Returns
    ``(w, t, r (n, 8), Jg (n, 8, g), Jp (n, 8, 6))`` at the optimum, or None if a corner is behind the camera."""
    n = len(w)
    lam = np.full(n, 1e-6)
    step = _pose_step(k4, rho, w, t, R0, cu, model, lam)
    if step is None:
        return None
    cost, d, r, Jg, Jp = step
    for _ in range(max_iter):
        w2, t2 = w + d[:, :3], t + d[:, 3:]
        trial = _residual_parts(k4, rho, w2, t2, R0, model, jac=False)
        new = np.full(n, np.inf) if trial is None else np.sum(((trial - cu).reshape(n, 8)) ** 2, -1)
        new = np.where(np.isfinite(new), new, np.inf)
        better = new <= cost
        scale = 1.0 + np.max(np.abs(np.concatenate([w, t], -1)), -1)
        # converged: a negligible step, or a cost change at the rounding level (either sign)
        done = (np.max(np.abs(d), -1) < 1e-11 * scale) | (np.abs(cost - new) <= 1e-10 * cost + 1e-28)
        w = np.where(better[:, None], w2, w)
        t = np.where(better[:, None], t2, t)
        lam = np.clip(np.where(better, lam / 10.0, lam * 10.0), 1e-12, 1e8)
        step = _pose_step(k4, rho, w, t, R0, cu, model, lam)
        if step is None:
            return None
        cost, d, r, Jg, Jp = step
        if np.all(done):
            break
    return w, t, r, Jg, Jp


def _solve_varpro(cu, H, k4, model, pp, q, n, max_nfev, ftol):
    """The refinement as a separable least-squares problem (variable projection).

    The outer unknowns are the intrinsics of ``model`` (magnifications as logarithms) and log rho; for each
    value the per-view poses are the exact least-squares poses (:func:`_optimal_poses`), so the outer
    residual is the reprojection error minimized over the poses, and its Jacobian is Kaufman's
    ``(I - Jp (Jp^T Jp)^-1 Jp^T) Jg`` per view. This removes the long, curved valley between the
    magnifications and the views' distances in which a joint Levenberg-Marquardt over all 6 n + 5
    unknowns crawls (tens to hundreds of evaluations from a poor closed form); the outer problem (2 to 5
    unknowns) is solved by ``scipy.optimize.least_squares`` (Levenberg-Marquardt).
    """
    from scipy.optimize import least_squares

    R0, t0, rhos = _initial_poses(H, k4)
    mags = [0, 1] if model == 4 else [0]
    kq0 = k4.copy() if model == 4 else (np.array([0.5 * (k4[0] + k4[1]), k4[2], k4[3]]) if model == 3
                                        else np.array([0.5 * (k4[0] + k4[1])]))
    rho0 = float(np.median(rhos))
    phi0 = np.concatenate([kq0, [rho0]])
    phi0[mags] = np.log(phi0[mags])
    phi0[q] = np.log(phi0[q])
    # inner solves are warm-started from the poses of the best outer point so far, never from a rejected
    # trial step, so that every evaluation at the same intrinsics finds the same pose minimum
    state = {"w": np.zeros((n, 3)), "t": t0, "best": np.inf, "phi": None, "sol": None}

    def natural(phi):
        kq = phi[:q].copy()
        kq[mags] = np.exp(kq[mags])
        return _intr_from_params(kq, model, pp), np.asarray(np.exp(phi[q]))

    def solve_inner(phi):
        if state["phi"] is not None and np.array_equal(phi, state["phi"]):
            return state["sol"]
        kk, rho = natural(phi)
        try:
            sol = _optimal_poses(kk, rho, state["w"], state["t"], R0, cu, model)
        except np.linalg.LinAlgError:  # a pose Jacobian lost rank at an extreme trial point
            sol = None
        state["phi"], state["sol"] = phi.copy(), sol
        if sol is not None:
            cost = float(np.sum(sol[2] ** 2))
            if cost < state["best"]:
                state["best"], state["w"], state["t"] = cost, sol[0], sol[1]
        return sol

    def fun(phi):
        sol = solve_inner(phi)
        if sol is None:  # a corner behind the camera: a large, finite residual
            return np.full(8 * n, 1e6)
        return sol[2].ravel()

    def jac(phi):
        sol = solve_inner(phi)
        if sol is None:
            return np.zeros((8 * n, q + 1))
        kk, rho = natural(phi)
        Jg, Jp = sol[3].copy(), sol[4]
        Jg[..., mags] *= kk[mags]  # d / d log k = k d / dk
        Jg[..., q] *= rho
        N = np.einsum("nmi,nmj->nij", Jp, Jp)
        try:
            proj = Jg - Jp @ np.linalg.solve(N, np.einsum("nmi,nmj->nij", Jp, Jg))
        except np.linalg.LinAlgError:
            return np.zeros((8 * n, q + 1))
        return proj.reshape(8 * n, q + 1)

    r_init = _residual_parts(k4, np.asarray(rho0), np.zeros((n, 3)), t0, R0, model, jac=False)
    r_init = np.full(8 * n, 1e6) if r_init is None else (r_init - cu).ravel()
    res = least_squares(fun, phi0, jac=jac, method="lm", x_scale="jac", max_nfev=max_nfev, ftol=ftol)
    kk, rho = natural(res.x)
    sol = solve_inner(res.x)
    return res, kk, rho, sol, R0, r_init


def refine(corners: np.ndarray, initial: CalibrationResult | Intrinsics | np.ndarray, model: int = 4,
           max_nfev: int = 200, ftol: float = 1e-10, max_change: float = 10.0) -> RefinementResult:
    """Maximum-likelihood intrinsics from rectangle corners (beyond the paper: the refinement of its closed forms).

    Parameters
    ----------
    corners : (n, 4, 2) array
        Image corners P1..P4 of Fig. 1 of one rectangle in each of n views (pixels).
    initial : CalibrationResult, Intrinsics or (4,) array
        The start, normally the closed form of :func:`study.geometry.calibration.calibrate`.
    model : {1, 3, 4}
        The intrinsics estimated (model 1 keeps the initial principal point fixed).
    max_nfev, ftol : int, float
        Limits of the outer Levenberg-Marquardt iteration.
    max_change : float
        Largest accepted factor between the refined and the initial kx, ky.

    Returns
    -------
    RefinementResult
        The refined :class:`Intrinsics`, their standard errors (from the Schur complement of the Fisher
        information, scaled by the residual variance), the RMS reprojection error, each view's pose ``R`` (n, 3, 3)
        and ``t`` (n, 3) in units of the half-width a, the aspect ``b / a`` and the views used.

    Raises
    ------
    DegenerateGeometryError
        No convergence within ``max_nfev``, kx or ky moving by more than ``max_change`` (the likelihood then runs
        toward a degenerate camera: 4-6 views at 0.5 px), or a singular information matrix.

    Notes
    -----
    Every view with a valid quadrilateral is used (also those the closed form rejected for parallel sides: the
    likelihood needs no vanishing point); poses and the aspect start from each view's homography
    ``H' ~ K [r1, rho r2, t]`` (eq. (3) divided by m34). The corner reprojection error of (1)-(3) is minimized by
    ``scipy.optimize.least_squares`` (Levenberg-Marquardt, analytic Jacobian, variable projection over the poses:
    ``_solve_varpro``).

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, eqs. (1)-(3); Golub, Pereyra, "Separable nonlinear least
    squares", Inverse Problems 19, 2003 (variable projection).
    """
    model = check_model(model)
    c = check_corners(corners)
    if c.ndim != 3:
        raise InputError(f"corners: expected shape (n, 4, 2), got {list(c.shape)}")
    k4 = _as_k4(initial)
    scr = screen_views(c, 1e-12)
    # every view whose homography exists: unlike (15), the likelihood needs no vanishing point, so views
    # the closed form rejected for parallel sides still carry information here
    used = [int(i) for i in np.flatnonzero(scr.homography_ok)]
    n = len(used)
    q = {4: 4, 3: 3, 1: 1}[model]
    if 8 * n <= q + 1 + 6 * n:
        raise DegenerateGeometryError(f"corners: {n} usable views leave no redundancy for the model-{model} "
                                      "refinement (needs 8 n > 6 n + parameters)")
    cu = c[used]
    H = scr.terms.homography[used]
    pp = k4[2:] if model == 1 else None
    g = q + 1
    opt, kk, rho, sol, R0, r0 = _solve_varpro(cu, H, k4, model, pp, q, n, max_nfev, ftol)
    if opt.status <= 0 or sol is None:
        raise DegenerateGeometryError(f"corners: the maximum-likelihood refinement did not converge in "
                                      f"{opt.nfev} evaluations")
    w, t = sol[0], sol[1]
    out = _residual_parts(kk, rho, w, t, R0, model)
    if out is None or rho <= 0 or kk[0] <= 0 or kk[1] <= 0:
        raise DegenerateGeometryError("corners: the maximum-likelihood refinement did not converge to a valid camera")
    total_nfev = int(opt.nfev)
    change = np.max(np.abs(np.log(kk[:2] / k4[:2])))
    if not change <= np.log(max_change):
        # with few views and much noise the likelihood can grow toward a degenerate camera (kx, ky -> 0 or
        # -> infinity, the views' distances with them): no maximum near the closed form exists
        raise DegenerateGeometryError(
            f"corners: the likelihood has no maximum near the start (kx, ky ran from {k4[0]:.4g}, {k4[1]:.4g} to "
            f"{kk[0]:.4g}, {kk[1]:.4g}): these views do not determine the intrinsics")
    uv, Jg, Jp = out
    res = (uv - cu).ravel()
    dof = 8 * n - (g + 6 * n)
    s2 = float(res @ res) / dof
    cov = _schur_cov(Jg.reshape(n, 8, g), Jp.reshape(n, 8, 6)) * s2
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    if not (np.all(np.isfinite(sd)) and np.all(np.isfinite(res))):
        raise DegenerateGeometryError("corners: the refined intrinsics are not observable from these views "
                                      "(singular information matrix)")
    names = _NAMES[model]
    stderr = {nm: float(sd[i]) for i, nm in enumerate(names)}
    if model in (1, 3):
        stderr = {"kx": stderr["k"], "ky": stderr["k"], **{k: v for k, v in stderr.items() if k != "k"}}
    if model == 1:
        stderr.update(u0=0.0, v0=0.0)
    stderr["aspect"] = float(sd[q])
    Rf = exp_and_left_jacobian(w)[0] @ R0
    return RefinementResult(intrinsics=Intrinsics(*(float(x) for x in kk)), stderr=stderr,
                            rms_reprojection_px=float(np.sqrt(np.mean(res.reshape(-1, 2) ** 2 @ [1, 1]))),
                            initial_rms_px=float(np.sqrt(np.mean(r0.reshape(-1, 2) ** 2 @ [1, 1]))),
                            R=Rf, t=t, aspect=float(rho), model=model, views_used=used, nfev=total_nfev)


def cramer_rao_bound(K: Intrinsics | np.ndarray, R: np.ndarray, t: np.ndarray, a: float, b: float,
                     sigma_px: float, model: int = 4) -> dict[str, np.ndarray | float]:
    """First-order Cramer-Rao bound ``sigma^2 (J^T J)^-1`` on the intrinsics (standard deviations).

    Parameters
    ----------
    K : Intrinsics or (4,) array
        The true camera.
    R : (..., n, 3, 3) array
        True poses (rotations) ``x_c = R x_w + t`` (2) of the rectangle in n views.
    t : (..., n, 3) array
        True translations (mm).
    a, b : float
        The rectangle's half-sides (mm).
    sigma_px : float
        i.i.d. Gaussian corner noise per coordinate (px).
    model : {1, 3, 4}
        The unknowns are those of :func:`refine` (intrinsics of ``model``, the aspect ratio, every view's pose;
        the rectangle's size is not known), so the bound is the limit any unbiased estimator from the same
        corners can reach.

    Returns
    -------
    dict
        ``{"kx", "ky", "u0", "v0", "aspect"}`` standard deviations (arrays of the leading shape; 0 for the
        principal point of model 1) and ``"cov"`` (..., g, g), the covariance of the global unknowns.

    References
    ----------
    Kay, *Fundamentals of Statistical Signal Processing: Estimation Theory*, 1993, ch. 3 (the bound);
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, eqs. (1)-(3) (the measurement model).
    """
    model = check_model(model)
    k4 = _as_k4(K, "K")
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    if R.shape[-2:] != (3, 3) or t.shape != R.shape[:-1] or R.ndim < 3:
        raise InputError(f"R, t: expected shapes (..., n, 3, 3) and (..., n, 3), got {list(R.shape)}, {list(t.shape)}")
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        raise InputError("R, t: contain a non-finite number")
    if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
        raise InputError(f"a, b: expected positive half-sides, got {a!r}, {b!r}")
    if not (np.isfinite(sigma_px) and sigma_px >= 0):
        raise InputError(f"sigma_px: expected a non-negative number, got {sigma_px!r}")
    n = R.shape[-3]
    if n < {4: 4, 3: 3, 1: 1}[model]:
        raise DegenerateGeometryError(f"R: {n} views cannot determine model {model}")
    lead = R.shape[:-3]
    rho = np.full(lead, b / a)
    out = _residual_parts(np.broadcast_to(k4, lead + (4,)), rho, np.zeros(t.shape), t / a, R, model)
    if out is None:
        raise InputError("R, t: a rectangle corner lies behind the camera")
    _, Jg, Jp = out
    g = Jg.shape[-1]
    cov = _schur_cov(Jg.reshape(lead + (n, 8, g)), Jp.reshape(lead + (n, 8, 6))) * sigma_px ** 2
    d = np.sqrt(np.clip(np.diagonal(cov, axis1=-2, axis2=-1), 0.0, None))
    if model == 4:
        res = {"kx": d[..., 0], "ky": d[..., 1], "u0": d[..., 2], "v0": d[..., 3], "aspect": d[..., 4]}
    elif model == 3:
        res = {"kx": d[..., 0], "ky": d[..., 0], "u0": d[..., 1], "v0": d[..., 2], "aspect": d[..., 3]}
    else:
        z = np.zeros(lead)
        res = {"kx": d[..., 0], "ky": d[..., 0], "u0": z, "v0": z, "aspect": d[..., 1]}
    if not all(np.all(np.isfinite(v)) for v in res.values()):
        raise DegenerateGeometryError("geometry: the Cramer-Rao bound is not finite (intrinsics not observable)")
    res["cov"] = cov
    return res
