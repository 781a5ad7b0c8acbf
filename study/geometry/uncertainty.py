"""First-order uncertainty of the paper's estimators (beyond the paper): every estimate with an error bar.

Propagations of i.i.d. Gaussian corner noise (``sigma`` px per image coordinate) to the answers, each a pure
numpy function of image coordinates:

* :func:`closed_form_uncertainty`: the closed forms (12)-(21) of Sec. III (models 1, 3, 4). Per view the two
  vanishing points are intersections of image lines, ``vp_h = (P1 x P2) x (P4 x P3)`` and ``vp_v = (P2 x P3) x
  (P1 x P4)`` in homogeneous coordinates (the same points as ``[m'11/m'31, m'21/m'31]`` and ``[m'12/m'32,
  m'22/m'32]`` of (20): the homography of (3) maps the rectangle's sides onto these lines), so their Jacobian
  with respect to the 8 corner coordinates is a product of cross-product matrices. The stacked least squares
  (17) (model 4), (21) (model 3) or the mean of (19) (model 1) is differentiated by the implicit-function
  theorem: with the normal equations ``A^T (A y - b) = 0``, ``dy = -(A^T A)^-1 [dA^T (A y - b) + A^T (dA y -
  db)]``; each view's vanishing points move only its own row. ``cov = sigma^2 J J^T`` then holds the first-order
  covariance of ``[kx, ky, u0, v0]``. ``sigma`` is given, or estimated from the residuals of the stacked system:
  to first order ``r = (I - P_A) G dc`` with ``G`` the (block-diagonal) derivative of each row's residual at fixed
  unknowns, so ``E[r^T r] = sigma^2 tr(W)``, ``W = (I - P_A) G G^T (I - P_A)``, and ``s^2 = r^T r / tr(W)`` (a
  method-of-moments estimate with the Satterthwaite effective degrees of freedom ``tr(W)^2 / tr(W^2)``; the 95 %
  interval then uses Student's t with those degrees of freedom).
* :func:`rotation_uncertainty`: the rotation ``R_cw`` of a rectangle (27)-(29) (Sec. IV-A), by central differences
  of the estimator (it is smooth in the corners), as the covariance of the rotation vector ``dtheta`` with
  ``R_hat = exp([dtheta]x) R``; ``R_12 = R_1w R_2w^T`` of two independent cameras has
  ``dtheta_12 = dtheta_1 - R_12 dtheta_2``. With the rectangle's half-sides known, the translation follows by
  linear least squares at the estimated rotation (the algebraic form of a perspective-n-point solution), with its
  covariance from the same differences.
* :func:`line_direction_uncertainty`: the direction ``1L_p12`` of a line from two cameras (30)-(35), with the
  Jacobian of the Sec. VI-A model (48)-(57) (:func:`study.geometry.sensitivity.direction_jacobian`) where
  ``L_z`` is not small, and the equivalent general form ``dL = (I - L L^T)(dc1 x c2 + c1 x dc2) / |c1 x c2|``
  (``L = c1 x c2 / |c1 x c2|``, ``c1``, ``c2`` the normals of (32) and (34)) where it is. The error angle is
  ``atan(|dx_perp| / |x + dx_par|)`` with ``x = c1 x c2``: when the two interpretation planes nearly coincide,
  ``|x|`` is itself uncertain and the first order misses the tail, so the 95 % bound is widened to
  ``atan(tan(b) / (1 - 1.645 s_par / |x|))`` (``s_par`` the standard deviation of ``|x|``; a Fieller-type
  correction), which holds 94-96 % of the errors up to 60 deg in the coverage study (without it, 87-91 % above
  10 deg).

* :func:`plane_normal_uncertainty`: the normal of a plane through points seen by two cameras (Sec. IV-B2), by
  the implicit-function theorem on the weighted fit of :func:`study.geometry.pose.plane_normal_from_points`, with
  the noise-free information ``M - N`` and its signal-to-noise ratio (the near-singular regime).

A direction or rotation error is reported as an angle: ``std`` is ``sqrt(trace(cov))`` (the RMS angle) and the 95 %
bound is the quantile of ``|dtheta|`` for ``dtheta ~ N(0, cov)``, a weighted sum of chi-square variables
approximated by ``g chi2_h`` (Satterthwaite-Patnaik: ``g = sum l^2 / sum l``, ``h = (sum l)^2 / sum l^2`` over the
eigenvalues ``l``).

The quantiles of the normal, Student's t and chi-square distributions are computed here (:func:`normal_quantile`,
:func:`t_quantile`, :func:`chi2_quantile`) so that the module needs numpy only.

References
----------
Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Secs. III (eqs. (12)-(21)), IV (27)-(35) and VI-A (48)-(57);
Hartley, Zisserman, *Multiple View Geometry*, 2nd ed., 2003, Sec. 5.2 (forward propagation of covariance);
Satterthwaite, Biometrics Bulletin 2, 1946; Patnaik, Biometrika 36, 1949 (weighted chi-square sums).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from study.errors import DegenerateGeometryError, InputError
from study.geometry import sensitivity
from study.geometry.calibration import CalibrationResult, check_corners, screen_views
from study.geometry.camera import Intrinsics, as_k, back_project, rectangle_corners
from study.geometry.pose import plane_fit, rays, rotation_from_rectangle
from study.geometry.so3 import cross, skew

NAMES = ("kx", "ky", "u0", "v0")
#: Central-difference step (px) of the numerical Jacobians (the estimators are smooth; the truncation error is
#: O(h^2) relative to the curvature, far below the noise).
FD_STEP_PX = 1e-3


# ------------------------------------------------------------------------------------------------ quantiles
def normal_quantile(p: float) -> float:
    """``z`` with ``P(Z <= z) = p`` for a standard normal Z (bisection on ``math.erf``, to 1e-12)."""
    if not 0.0 < p < 1.0:
        raise InputError(f"probability: expected a number in (0, 1), got {p!r}")
    lo, hi = -40.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if 0.5 * (1.0 + math.erf(mid / math.sqrt(2.0))) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-13:
            break
    return 0.5 * (lo + hi)


def _t_cdf_abs(t: float, nu: int) -> float:
    """``P(|T| <= t)`` for Student's t with integer ``nu`` degrees of freedom (closed-form finite series)."""
    th = math.atan(t / math.sqrt(nu))
    c2 = math.cos(th) ** 2
    if nu % 2 == 1:
        s, term = 0.0, math.cos(th)
        for k in range(1, (nu - 1) // 2 + 1):
            s += term
            term *= c2 * (2 * k) / (2 * k + 1)
        return 2.0 / math.pi * (th + math.sin(th) * s)
    s, term = 0.0, 1.0
    for k in range(1, nu // 2 + 1):
        s += term
        term *= c2 * (2 * k - 1) / (2 * k)
    return math.sin(th) * s


def _real(x: object, what: str) -> float:
    try:
        return float(x)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected a real number, got {x!r}") from None


def t_quantile(p: float, dof: float) -> float:
    """``t`` with ``P(T <= t) = p`` (p > 0.5) for Student's t; ``dof`` is rounded down to an integer >= 1
    (conservative), and ``dof = inf`` (or above 1e4) gives the normal quantile."""
    p, dof = _real(p, "probability"), _real(dof, "degrees of freedom")
    if not 0.5 < p < 1.0:
        raise InputError(f"probability: expected a number in (0.5, 1), got {p!r}")
    if not dof >= 1:
        raise InputError(f"degrees of freedom: expected >= 1, got {dof!r}")
    if not math.isfinite(dof) or dof > 1e4:
        return normal_quantile(p)
    return _t_quantile_nu(p, int(math.floor(dof)))


@functools.lru_cache(maxsize=4096)  # a few (p, nu) pairs recur in every sweep
def _t_quantile_nu(p: float, nu: int) -> float:
    """Newton's method on :func:`_t_cdf_abs` from the normal quantile (4-6 evaluations of the series, which has
    ``nu / 2`` terms: a calibration's ``nu`` is in the thousands); bisection (:func:`_invert_cdf`) if it does not
    converge to the same relative width, 1e-12."""
    q = 2.0 * p - 1.0
    logc = math.lgamma(0.5 * (nu + 1)) - math.lgamma(0.5 * nu) - 0.5 * math.log(nu * math.pi)
    x = normal_quantile(p)
    for _ in range(30):
        dens = 2.0 * math.exp(logc - 0.5 * (nu + 1) * math.log1p(x * x / nu))  # d P(|T| <= x) / dx
        step = (_t_cdf_abs(x, nu) - q) / dens
        x -= step
        if not (x > 0.0 and math.isfinite(x)):
            break
        if abs(step) < 1e-12 * max(1.0, x):
            return x
    return _invert_cdf(lambda y: _t_cdf_abs(y, nu), q, 1.0)


def _invert_cdf(cdf: Callable[[float], float], p: float, hi: float) -> float:
    """``x >= 0`` with ``cdf(x) = p`` for an increasing ``cdf`` on ``[0, inf)``: double ``hi`` until it brackets,
    then bisect to a relative width of 1e-12."""
    lo = 0.0
    while cdf(hi) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if cdf(mid) < p:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


def _gamma_p(a: float, x: float) -> float:
    """Regularized lower incomplete gamma ``P(a, x)`` (series for x < a + 1, Lentz continued fraction otherwise)."""
    if x <= 0:
        return 0.0
    lg = math.lgamma(a)
    if x < a + 1.0:
        term = s = 1.0 / a
        ap = a
        for _ in range(1000):
            ap += 1.0
            term *= x / ap
            s += term
            if abs(term) < abs(s) * 1e-15:
                break
        return s * math.exp(-x + a * math.log(x) - lg)
    b = x + 1.0 - a
    c = 1.0 / 1e-300
    d = 1.0 / b
    h = d
    for i in range(1, 1000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = 1e-300 if abs(d) < 1e-300 else d
        c = b + an / c
        c = 1e-300 if abs(c) < 1e-300 else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return 1.0 - math.exp(-x + a * math.log(x) - lg) * h


def chi2_quantile(p: float, dof: float) -> float:
    """``x`` with ``P(X <= x) = p`` for a chi-square variable with (possibly non-integer) ``dof > 0``."""
    p, dof = _real(p, "probability"), _real(dof, "degrees of freedom")
    if not 0.0 < p < 1.0:
        raise InputError(f"probability: expected a number in (0, 1), got {p!r}")
    if not dof > 0:
        raise InputError(f"degrees of freedom: expected > 0, got {dof!r}")
    return _chi2_quantile(p, dof)


@functools.lru_cache(maxsize=4096)  # a few (p, dof) pairs recur in every sweep
def _chi2_quantile(p: float, dof: float) -> float:
    return _invert_cdf(lambda x: _gamma_p(0.5 * dof, 0.5 * x), p, max(1.0, dof))


def angle_bound(cov: np.ndarray, level: float = 0.95) -> np.ndarray:
    """Quantile ``level`` of ``|d|`` for ``d ~ N(0, cov)`` (..., k, k): the radius that holds ``level`` of the
    errors, by the Satterthwaite-Patnaik approximation ``|d|^2 ~ g chi2_h`` (module docstring). Units of ``d``."""
    cov = np.asarray(cov, dtype=float)
    lam = np.clip(np.linalg.eigvalsh(0.5 * (cov + np.swapaxes(cov, -1, -2))), 0.0, None)
    s1 = lam.sum(-1)
    s2 = (lam * lam).sum(-1)
    out = np.zeros(s1.shape)
    flat_s1, flat_s2, flat = s1.reshape(-1), s2.reshape(-1), out.reshape(-1)
    cache: dict[float, float] = {}
    for i, (a, b) in enumerate(zip(flat_s1, flat_s2)):
        if not a > 0:
            flat[i] = 0.0
            continue
        g, h = b / a, a * a / b
        key = round(h, 3)
        if key not in cache:
            cache[key] = chi2_quantile(level, key)
        flat[i] = math.sqrt(g * cache[key])
    return out


# ------------------------------------------------------------------------------------ vanishing points (20)
def _hom(c: np.ndarray) -> np.ndarray:
    return np.concatenate([c, np.ones(c.shape[:-1] + (1,))], -1)


def vanishing_point_jacobian(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vanishing points ``[u_hv, v_hv, u_vv, v_vv]`` (n, 4) of views (n, 4, 2) and their Jacobian (n, 4, 8).

    ``vp_h = (P1 x P2) x (P4 x P3)`` (the sides along the world x axis) and ``vp_v = (P2 x P3) x (P1 x P4)``,
    homogeneous (module docstring); the Jacobian columns are ``(u1, v1, u2, v2, u3, v3, u4, v4)``. The points
    must exist (finite): the views screened by :func:`study.geometry.calibration.screen_views`.
    """
    c = np.asarray(corners, dtype=float)
    # scale the homogeneous coordinates to O(1) first: the cross products are then well-conditioned; the
    # dehomogenized points do not depend on the scale, the chain rule carries it
    P = _hom(c)  # (n, 4, 3)
    P1, P2, P3, P4 = (P[:, i] for i in range(4))
    E = np.zeros((3, 2))
    E[0, 0] = E[1, 1] = 1.0

    def meet(A, B, C, D, ia, ib, ic, id_):
        """x = (A x B) x (C x D) and dx/d(corners) (n, 3, 8)."""
        l1 = cross(A, B)
        l2 = cross(C, D)
        x = cross(l1, l2)
        J = np.zeros(x.shape[:-1] + (3, 8))
        dx_dl1 = -skew(l2)  # d(l1 x l2)/dl1 = -[l2]x
        dx_dl2 = skew(l1)
        for P_, other, idx, dxdl, first in ((A, B, ia, dx_dl1, True), (B, A, ib, dx_dl1, False),
                                            (C, D, ic, dx_dl2, True), (D, C, id_, dx_dl2, False)):
            # d(A x B)/dA = -[B]x, d(A x B)/dB = [A]x
            dl = -skew(other) if first else skew(other)
            J[..., :, 2 * idx:2 * idx + 2] += dxdl @ dl @ E
        return x, J

    xh, Jh = meet(P1, P2, P4, P3, 0, 1, 3, 2)
    xv, Jv = meet(P2, P3, P1, P4, 1, 2, 0, 3)
    out = np.zeros((len(c), 4))
    J = np.zeros((len(c), 4, 8))
    for k, (x, Jx) in enumerate(((xh, Jh), (xv, Jv))):
        w = x[..., 2]
        if np.any(~(np.abs(w) > 0)):
            raise DegenerateGeometryError("corners: a group of sides is parallel in the image (no vanishing point)")
        pt = x[..., :2] / w[..., None]
        # d(x/w) = (dx - (x/w) dw) / w
        Jp = (Jx[..., :2, :] - pt[..., :, None] * Jx[..., 2:3, :]) / w[..., None, None]
        out[:, 2 * k:2 * k + 2] = pt
        J[:, 2 * k:2 * k + 2] = Jp
    return out, J


# ------------------------------------------------------------------------------------------ Sec. III closed forms
@dataclass
class IntrinsicsUncertainty:
    """First-order uncertainty of intrinsics ``[kx, ky, u0, v0]``.

    ``cov`` (4, 4) (zero rows/columns for parameters held fixed: model 1's principal point); ``stderr`` (4,) with
    NaN for a fixed parameter; ``sigma_px`` the corner noise used and ``sigma_source`` ("given", "estimated" or
    "unknown": no noise given and no redundancy to estimate it, then ``cov`` is NaN); ``dof`` the (effective)
    degrees of freedom of an estimated sigma (inf when given); ``quantile`` the factor of the 95 % interval
    (1.96, or Student's t at ``dof``); ``ci95`` (4, 2); ``fixed`` (4,) bool; ``residual_rms`` the RMS residual of
    the stacked system (its units: px^2 for models 3, 4 in normalized form, px^2 for model 1).
    """

    values: np.ndarray
    cov: np.ndarray
    stderr: np.ndarray
    sigma_px: float
    sigma_source: str
    dof: float
    quantile: float
    ci95: np.ndarray
    fixed: np.ndarray
    jacobian: np.ndarray = field(repr=False, default=None)  # (4, n, 8): d[kx, ky, u0, v0] / d corners (views used)
    design_noise_ratio: float = 0.0
    design_bias: np.ndarray | None = None
    #: an estimated sigma raised to a floor (:data:`study.geometry.assessed.NOISE_FLOOR_PX`) was this (NaN: not floored)
    floored_from_px: float = math.nan

    def as_dict(self) -> dict[str, dict[str, float | None]]:
        """``{"stderr": {kx..v0}, "ci95": {kx: [lo, hi], ...}}`` with None for fixed or unknown values."""
        se, ci = {}, {}
        for j, nm in enumerate(NAMES):
            ok = not self.fixed[j] and np.isfinite(self.stderr[j])
            se[nm] = float(self.stderr[j]) if ok else None
            ci[nm] = [float(self.ci95[j, 0]), float(self.ci95[j, 1])] if ok else None
        return {"stderr": se, "ci95": ci}


def _natural_jacobian_m4(y: np.ndarray, sc: float) -> tuple[np.ndarray, np.ndarray]:
    """``[kx, ky, u0n, v0n]`` (before the un-normalization of u0, v0) and d/dy, y = [u0n, h2, h3n, cn]."""
    u0n, h2, h3, cn = y
    v0n = h3 / h2
    h1 = cn - u0n ** 2 - h3 * h3 / h2
    kx = sc * math.sqrt(h1)
    ky = kx / math.sqrt(h2)
    dh1 = np.array([-2 * u0n, h3 * h3 / h2 ** 2, -2 * h3 / h2, 1.0])
    dkx = sc / (2 * math.sqrt(h1)) * dh1
    dky = dkx / math.sqrt(h2) - kx / (2 * h2 ** 1.5) * np.array([0, 1.0, 0, 0])
    du0 = np.array([sc, 0, 0, 0.0])
    dv0 = sc * np.array([0, -h3 / h2 ** 2, 1 / h2, 0.0])
    return np.array([kx, ky, u0n, v0n]), np.stack([dkx, dky, du0, dv0])


def _stacked_rows(q: np.ndarray, model: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows ``a`` (n, p), right sides ``b`` (n,) of (17)/(21) in augmented form (see calibration._solve_batch) at
    normalized vanishing points ``q = [uh, vh, uv, vv]`` (n, 4), and their derivatives da/dq (n, p, 4), db/dq (n, 4)."""
    uh, vh, uv, vv = q.T
    n = len(q)
    if model == 4:
        a = np.stack([-(uh + uv), vh * vv, -(vh + vv), np.ones(n)], -1)
        b = -uh * uv
        da = np.zeros((n, 4, 4))
        da[:, 0, 0] = da[:, 0, 2] = -1.0  # d a0 / d uh, d uv
        da[:, 1, 1], da[:, 1, 3] = vv, vh  # d a1 / d vh, d vv
        da[:, 2, 1] = da[:, 2, 3] = -1.0
        db = np.stack([-uv, np.zeros(n), -uh, np.zeros(n)], -1)
    else:
        a = np.stack([-(uh + uv), -(vh + vv), np.ones(n)], -1)
        b = -(uh * uv + vh * vv)
        da = np.zeros((n, 3, 4))
        da[:, 0, 0] = da[:, 0, 2] = -1.0
        da[:, 1, 1] = da[:, 1, 3] = -1.0
        db = -np.stack([uv, vv, uh, vh], -1)
    return a, b, da, db


def closed_form_uncertainty(corners: np.ndarray, result: CalibrationResult, noise_px: float | None = None,
                            level: float = 0.95) -> IntrinsicsUncertainty:
    """First-order uncertainty of a closed-form calibration (models 1, 3, 4 of Sec. III).

    Parameters
    ----------
    corners : (n, 4, 2) array
        All the views given to :func:`study.geometry.calibration.calibrate` (P1..P4 of Fig. 1, pixels).
    result : CalibrationResult
        Its single-problem result; ``result.views_used`` selects the views of the least squares.
    noise_px : float, optional
        The corner noise sigma (px per coordinate). Without it, sigma is estimated from the residuals of the
        stacked system (module docstring); with no redundancy (as many views as unknowns) it is unknown and the
        covariance is NaN (``sigma_source == "unknown"``).
    level : float
        Coverage of the reported interval ``ci95`` (default 95 %).

    Returns
    -------
    IntrinsicsUncertainty

    Notes
    -----
    The estimate is recomputed here from the dehomogenized vanishing points (normalized, like ``calibrate``, by the
    mean corner and a scale; the least-squares solution does not depend on either) and checked against
    ``result``; the derivation of the Jacobian is in the module docstring. First order: valid while the
    standard errors are small against the values (the caller warns otherwise).
    """
    c = check_corners(corners)
    if c.ndim != 3:
        raise InputError(f"corners: expected shape (n, 4, 2), got {list(c.shape)}")
    if result.valid is not None:
        raise InputError("result: expected a single-problem CalibrationResult, not a batched one")
    if noise_px is not None and not (math.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    model = result.model
    used = list(result.views_used)
    cu = c[used]
    n = len(used)
    vp, Jvp = vanishing_point_jacobian(cu)  # (n, 4), (n, 4, 8)
    values = result.array.astype(float)
    fixed = np.zeros(4, dtype=bool)
    if model == 1:
        d = values[2:]
        ph, pv = vp[:, :2] - d, vp[:, 2:] - d
        k2v = -np.sum(ph * pv, -1)
        k2 = float(np.mean(k2v))
        # dk2v/dq = [-(pv), -(ph)] per view; k2 = mean
        dk2v = np.concatenate([-pv, -ph], -1)  # (n, 4) w.r.t. [uh, vh, uv, vv]
        g = np.einsum("ni,nij->nj", dk2v, Jvp)  # (n, 8): d k2v_i / d corners_i
        dk = g / (2.0 * math.sqrt(k2) * n)  # d k / d corners_i
        J = np.zeros((4, n, 8))
        J[0] = J[1] = dk
        fixed[2:] = True
        resid = k2v - k2
        p_unknown = 1
        W_diag = np.sum(g * g, -1)  # |G_i|^2
        Pm = np.full((n, 1), 1.0 / math.sqrt(n))  # orthonormal basis of the design (a column of ones)
        recomputed = np.array([math.sqrt(k2), math.sqrt(k2), d[0], d[1]])
        eiv1 = 0.0
        bias1 = np.zeros(4)
    else:
        cen = cu.reshape(-1, 2).mean(0)
        sc = float(np.sqrt(np.mean(np.linalg.norm(vp[:, :2] - cen, axis=-1) * np.linalg.norm(vp[:, 2:] - cen, axis=-1))))
        sc = sc if sc > 0 else 1.0
        q = (vp - np.tile(cen, 2)) / sc
        Jq = Jvp / sc
        a, b, da, db = _stacked_rows(q, model)
        cn = np.linalg.norm(a, axis=0)
        cn = np.where(cn > 0, cn, 1.0)
        ae = a / cn
        ye, *_ = np.linalg.lstsq(ae, b, rcond=None)
        y = ye / cn
        resid = b - a @ y
        N = a.T @ a
        Ninv = np.linalg.inv(N)
        # d(normal equations)/dq_i = da_i^T (a_i y - b_i) + a_i (da_i y - db_i)   (p, 4) per view
        rowres = -resid  # a_i y - b_i
        dF = da * rowres[:, None, None] + a[:, :, None] * (np.einsum("npk,p->nk", da, y) - db)[:, None, :]
        dy = -np.einsum("pq,nqk->npk", Ninv, dF)  # (n, p, 4)
        dy_c = np.einsum("npk,nkj->pnj", dy, Jq)  # (p, n, 8)
        if model == 4:
            nat, T = _natural_jacobian_m4(y, sc)
            recomputed = np.array([nat[0], nat[1], nat[2] * sc + cen[0], nat[3] * sc + cen[1]])
        else:
            u0n, v0n, cc = y
            k2n = cc - u0n ** 2 - v0n ** 2
            if not k2n > 0:
                raise DegenerateGeometryError("corners: (19) gives k^2 <= 0 at the recomputed estimate")
            k = sc * math.sqrt(k2n)
            dk = sc / (2 * math.sqrt(k2n)) * np.array([-2 * u0n, -2 * v0n, 1.0])
            T = np.stack([dk, dk, np.array([sc, 0, 0.0]), np.array([0, sc, 0.0])])
            recomputed = np.array([k, k, u0n * sc + cen[0], v0n * sc + cen[1]])
        J = np.einsum("ap,pnj->anj", T, dy_c)
        # residual derivative at fixed y: dr_i = (db_i - da_i y) dq_i
        gq = db - np.einsum("npk,p->nk", da, y)
        g = np.einsum("nk,nkj->nj", gq, Jq)
        W_diag = np.sum(g * g, -1)
        Pm = np.linalg.qr(a)[0]  # orthonormal basis of the design's columns (projection a N^-1 a^T = Q Q^T)
        p_unknown = a.shape[1]
        # errors in the design matrix: the noise of the rows a_i (per unit sigma^2) against their spread
        dac = np.einsum("npk,nkj->npj", da, Jq)  # (n, p, 8)
        SA = np.einsum("npj,nqj->pq", dac, dac)
        Lc = np.linalg.cholesky(N)
        Li = np.linalg.inv(Lc)
        eiv1 = float(np.max(np.linalg.eigvalsh(Li @ SA @ Li.T)))
        dbc = np.einsum("nk,nkj->nj", db, Jq)
        SAb = np.einsum("npj,nj->p", dac, dbc)
        bias1 = T @ (Ninv @ (SAb - SA @ y))  # per unit sigma^2
    if not np.allclose(recomputed, values, rtol=1e-6, atol=1e-6 * max(1.0, float(np.max(np.abs(values))))):
        raise DegenerateGeometryError(
            f"corners: the closed form is too ill-conditioned to linearize (recomputed {recomputed.round(3).tolist()} "
            f"against {values.round(3).tolist()})")
    Jf = J.reshape(4, -1)
    cov1 = Jf @ Jf.T  # covariance per unit sigma^2
    red = n - p_unknown
    if noise_px is not None:
        sigma, source, dof = float(noise_px), "given", math.inf
    elif red >= 1:
        # W = (I - P) D (I - P), D = diag(W_diag), P = Q Q^T (Q an orthonormal basis of the design's columns):
        # tr W = sum d_i (1 - h_i) and tr W^2 = sum d_i^2 - 2 sum d_i^2 h_i + |Q^T D Q|_F^2 (h_i = |Q_i|^2), in
        # memory linear in the views (the n x n matrices would take 0.8 GB each at 10,000 views)
        Q = Pm
        hlev = np.sum(Q * Q, -1)
        QDQ = Q.T @ (W_diag[:, None] * Q)
        trW = float(np.sum(W_diag * (1.0 - hlev)))
        trW2 = float(np.sum(W_diag ** 2) - 2.0 * np.sum(W_diag ** 2 * hlev) + np.sum(QDQ * QDQ))
        if not trW > 0:
            raise DegenerateGeometryError("corners: the residuals carry no information on the noise")
        sigma = math.sqrt(float(resid @ resid) / trW)
        source = "estimated"
        dof = max(1.0, trW * trW / trW2) if trW2 > 0 else float(red)
        dof = min(dof, float(red))
    else:
        sigma, source, dof = math.nan, "unknown", 0.0
    cov = cov1 * sigma * sigma
    cov[fixed] = 0.0
    cov[:, fixed] = 0.0
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    se = np.where(fixed, np.nan, se)
    qf = normal_quantile(0.5 + level / 2) if source == "given" else (
        t_quantile(0.5 + level / 2, dof) if source == "estimated" else math.nan)
    ci = np.stack([values - qf * se, values + qf * se], -1)
    return IntrinsicsUncertainty(values=values, cov=cov, stderr=se, sigma_px=sigma, sigma_source=source, dof=dof,
                                 quantile=qf, ci95=ci, fixed=fixed, jacobian=J,
                                 design_noise_ratio=eiv1 * sigma * sigma if math.isfinite(sigma) else math.nan,
                                 design_bias=bias1 * sigma * sigma)


# ------------------------------------------------------------------------------------------------ Sec. IV-A
def _rotvec_small(dR: np.ndarray) -> np.ndarray:
    """The rotation vector of ``dR`` (..., 3, 3) near I (first order: the skew part)."""
    return 0.5 * np.stack([dR[..., 2, 1] - dR[..., 1, 2], dR[..., 0, 2] - dR[..., 2, 0],
                           dR[..., 1, 0] - dR[..., 0, 1]], -1)


@dataclass
class PoseUncertainty:
    """First-order uncertainty of a rectangle's pose in one camera.

    ``R`` (3, 3) the estimate; ``cov_rot`` (3, 3) of the rotation vector (rad^2, ``R_hat = exp([d]x) R``);
    ``std_deg`` = sqrt(trace) in degrees; ``bound95_deg`` the 95 % quantile of the rotation error angle;
    ``aspect`` (b / a from the homography) and ``aspect_std``; ``t`` (3,) and ``cov_t`` (3, 3) when the rectangle's
    half-sides were given (else None); ``J_rot`` (3, 8) and ``J_t`` the derivatives with respect to the corners.
    """

    R: np.ndarray
    cov_rot: np.ndarray
    std_deg: float
    bound95_deg: float
    aspect: float
    aspect_std: float
    t: np.ndarray | None = None
    cov_t: np.ndarray | None = None
    J_rot: np.ndarray = field(repr=False, default=None)


def rectangle_aspect(corners: np.ndarray, K: Intrinsics | np.ndarray) -> np.ndarray:
    """The rectangle's aspect ``b / a`` from each view's homography ``H' ~ K [r1, (b/a) r2, t/a]`` (..., 4, 2)."""
    k = as_k(K)
    H = screen_views(corners, 0.0).terms.homography  # no vanishing point needed: a fronto-parallel view has an aspect
    G = np.stack([(H[..., 0, :] - k[..., 2, None] * H[..., 2, :]) / k[..., 0, None],
                  (H[..., 1, :] - k[..., 3, None] * H[..., 2, :]) / k[..., 1, None], H[..., 2, :]], -2)
    return np.linalg.norm(G[..., :, 1], axis=-1) / np.linalg.norm(G[..., :, 0], axis=-1)


def translation_from_rectangle(corners: np.ndarray, K: Intrinsics | np.ndarray, R: np.ndarray, a: float,
                               b: float) -> np.ndarray:
    """``t`` (..., 3) with ``x_c = R x_w + t`` given the rotation and the half-sides ``a, b`` (mm), by linear least
    squares: each corner's normalized ray ``[x', y', 1]`` is parallel to ``R X_j + t``, i.e.
    ``[[1, 0, -x'], [0, 1, -y']] (R X_j + t) = 0`` (8 equations, 3 unknowns)."""
    k = as_k(K)
    P = back_project(corners, k[..., None, :] if k.ndim > 1 else k)  # (..., 4, 3)
    X = rectangle_corners(a, b)
    RX = np.einsum("...ij,kj->...ki", R, X)  # (..., 4, 3)
    A = np.zeros(P.shape[:-1] + (2, 3))
    A[..., 0, 0] = 1.0
    A[..., 0, 2] = -P[..., 0]
    A[..., 1, 1] = 1.0
    A[..., 1, 2] = -P[..., 1]
    rhs = -np.einsum("...kij,...kj->...ki", A, RX)
    A2 = A.reshape(A.shape[:-3] + (8, 3))
    r2 = rhs.reshape(rhs.shape[:-2] + (8,))
    N = np.swapaxes(A2, -1, -2) @ A2
    return np.linalg.solve(N, (np.swapaxes(A2, -1, -2) @ r2[..., None]))[..., 0]


def rotation_uncertainty(corners: np.ndarray, K: Intrinsics | np.ndarray, noise_px: float, method: str = "svd",
                         half_sides: tuple[float, float] | None = None, K_cov: np.ndarray | None = None,
                         level: float = 0.95) -> PoseUncertainty:
    """First-order uncertainty of ``R_cw`` of a rectangle (Sec. IV-A), its aspect and (with ``half_sides``) ``t``.

    ``corners`` (4, 2) P1..P4 in pixels; ``noise_px`` the corner noise sigma; ``K_cov`` (4, 4), optional, the
    covariance of the intrinsics ``[kx, ky, u0, v0]`` (e.g. from the calibration), propagated too. Central
    differences of :func:`study.geometry.pose.rotation_from_rectangle` (step :data:`FD_STEP_PX`).
    """
    c = np.asarray(corners, dtype=float)
    if c.shape != (4, 2):
        raise InputError(f"corners: expected shape (4, 2), got {list(c.shape)}")
    k = as_k(K)
    if not (math.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    R0 = rotation_from_rectangle(c, k, method)
    h = FD_STEP_PX
    eye8 = np.eye(8).reshape(8, 4, 2)
    cp = np.concatenate([c + h * eye8, c - h * eye8])  # (16, 4, 2)
    Rp = rotation_from_rectangle(cp, k, method)
    d = _rotvec_small(np.einsum("nij,kj->nik", Rp, R0))  # R_hat R0^T ~ I + [d]x
    J = (d[:8] - d[8:]).T / (2 * h)  # (3, 8)
    asp = rectangle_aspect(np.concatenate([c[None], cp]), k)
    Ja = (asp[1:9] - asp[9:]) / (2 * h)
    cov = noise_px ** 2 * J @ J.T
    var_a = noise_px ** 2 * float(Ja @ Ja)
    t = cov_t = None
    Jt = None
    if half_sides is not None:
        a, b = half_sides
        t = translation_from_rectangle(c, k, R0, a, b)
        tp = translation_from_rectangle(cp, k, Rp, a, b)
        Jt = (tp[:8] - tp[8:]).T / (2 * h)
        cov_t = noise_px ** 2 * Jt @ Jt.T
    if K_cov is not None:
        Kc = np.asarray(K_cov, dtype=float)
        if Kc.shape != (4, 4) or not np.all(np.isfinite(Kc)):
            raise InputError("K_cov: expected a finite 4x4 covariance of [kx, ky, u0, v0]")
        hk = np.array([1e-6 * k[0], 1e-6 * k[1], 1e-3, 1e-3])
        kp = np.concatenate([k + np.diag(hk), k - np.diag(hk)])  # (8, 4)
        Rk = np.stack([rotation_from_rectangle(c, kk, method) for kk in kp])
        dk = _rotvec_small(np.einsum("nij,kj->nik", Rk, R0))
        JK = ((dk[:4] - dk[4:]) / (2 * hk[:, None])).T  # (3, 4)
        cov = cov + JK @ Kc @ JK.T
        ak = rectangle_aspect(np.broadcast_to(c, (8, 4, 2)), kp)
        JaK = (ak[:4] - ak[4:]) / (2 * hk)
        var_a += float(JaK @ Kc @ JaK)
        if half_sides is not None:
            tk = np.stack([translation_from_rectangle(c, kk, Rr, *half_sides) for kk, Rr in zip(kp, Rk)])
            JtK = ((tk[:4] - tk[4:]) / (2 * hk[:, None])).T
            cov_t = cov_t + JtK @ Kc @ JtK.T
    std = math.degrees(math.sqrt(max(float(np.trace(cov)), 0.0)))
    bound = math.degrees(float(angle_bound(cov, level)))
    return PoseUncertainty(R=R0, cov_rot=cov, std_deg=std, bound95_deg=bound, aspect=float(asp[0]),
                           aspect_std=math.sqrt(max(var_a, 0.0)), t=t, cov_t=cov_t, J_rot=J)


def relative_rotation_cov(cov1: np.ndarray, cov2: np.ndarray, R12: np.ndarray) -> np.ndarray:
    """Covariance of the rotation vector of ``R_12 = R_1w R_2w^T`` from independent ``R_1w``, ``R_2w``:
    ``d_12 = d_1 - R_12 d_2`` (module docstring)."""
    R12 = np.asarray(R12, dtype=float)
    return np.asarray(cov1) + R12 @ np.asarray(cov2) @ R12.T


# ------------------------------------------------------------------------------------------------ Sec. IV-B
@dataclass
class DirectionUncertainty:
    """First-order uncertainty of line directions: ``cov`` (m, 3, 3) of the unit vector, ``std_deg`` (m,) the RMS
    angle, ``bound95_deg`` (m,) the 95 % quantile of the angle (first order, widened for the uncertainty of
    ``|c1 x c2|``: :func:`line_direction_uncertainty`), ``jacobian`` (m, 3, 8) with respect to
    ``(u11, v11, u12, v12, u21, v21, u22, v22)``."""

    cov: np.ndarray
    std_deg: np.ndarray
    bound95_deg: np.ndarray
    jacobian: np.ndarray = field(repr=False, default=None)
    #: ``|c1 x c2|`` over its first-order standard deviation (m,): how far from coincident the two interpretation
    #: planes are, in units of the noise (inf without noise); below about 5 the first-order bound does not hold
    snr: np.ndarray | None = None


def _direction_jacobian_general(points1, points2, K1, K2, R12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``L = c1 x c2 / |c1 x c2|`` (m, 3), ``dL/d pixels`` (m, 3, 8), any L_z, and the relative first-order standard
    deviation (per unit pixel noise) of ``|c1 x c2|`` (m,)."""
    k1, k2 = as_k(K1), as_k(K2)
    P1 = rays(points1, k1)  # (m, 2, 3)
    P2 = np.einsum("ij,mpj->mpi", R12, rays(points2, k2))
    c1 = cross(P1[:, 0], P1[:, 1])
    c2 = cross(P2[:, 0], P2[:, 1])
    x = cross(c1, c2)
    nx = np.linalg.norm(x, axis=-1)
    L = x / nx[:, None]
    e = np.eye(3)
    tu1, tv1 = e[0] / k1[0], e[1] / k1[1]
    tu2, tv2 = R12[:, 0] / k2[0], R12[:, 1] / k2[1]
    m = len(L)
    J = np.zeros((m, 3, 8))
    proj = np.eye(3) - L[:, :, None] * L[:, None, :]
    cols = []
    along = []
    for pt, tu, tv, cam in ((0, tu1, tv1, 1), (1, tu1, tv1, 1), (0, tu2, tv2, 2), (1, tu2, tv2, 2)):
        P = P1 if cam == 1 else P2
        for tvec in (tu, tv):
            if pt == 0:
                dc = cross(np.broadcast_to(tvec, (m, 3)), P[:, 1])
            else:
                dc = cross(P[:, 0], np.broadcast_to(tvec, (m, 3)))
            dx = cross(dc, c2) if cam == 1 else cross(c1, dc)
            cols.append(np.einsum("mij,mj->mi", proj, dx) / nx[:, None])
            along.append(np.einsum("mi,mi->m", L, dx) / nx)
    J[:] = np.stack(cols, -1)
    return L, J, np.sqrt(np.sum(np.square(np.stack(along, -1)), -1))


def line_direction_uncertainty(points1: np.ndarray, points2: np.ndarray, K1: Intrinsics | np.ndarray,
                               K2: Intrinsics | np.ndarray, R12: np.ndarray, noise_px: float,
                               level: float = 0.95) -> DirectionUncertainty:
    """First-order uncertainty of line directions (30)-(35) from two cameras, the Sec. VI-A model.

    ``points1``, ``points2`` (m, 2, 2) two image points of each line per camera; ``noise_px`` the point noise sigma.
    Uses :func:`study.geometry.sensitivity.direction_jacobian` ((48)-(57), in the ratios ``L_x/L_z``, ``L_y/L_z``)
    where ``|L_z| > 0.1`` and the general form otherwise (module docstring); both give the same derivative of the
    unit direction (the tests check it), up to its sign, which follows the estimate's orientation.
    """
    p1 = np.asarray(points1, dtype=float)
    p2 = np.asarray(points2, dtype=float)
    if p1.ndim != 3 or p1.shape[1:] != (2, 2) or p2.shape != p1.shape:
        raise InputError(f"points1/points2: expected shapes (m, 2, 2), got {list(p1.shape)}, {list(p2.shape)}")
    if not (math.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    R = np.asarray(R12, dtype=float)
    L, J, rel = _direction_jacobian_general(p1, p2, K1, K2, R)
    good = np.abs(L[:, 2]) > 0.1
    if np.any(good):
        Js = sensitivity.direction_jacobian(p1[good], p2[good], K1, K2, R)
        # (56) orients L with L_z > 0; the general form with the sign of c1 x c2: match the sign of L
        sgn = np.sign(L[good, 2])[:, None, None]
        J[good] = Js * sgn
    cov = noise_px ** 2 * np.einsum("mij,mkj->mik", J, J)
    std = np.degrees(np.sqrt(np.clip(np.einsum("mii->m", cov), 0.0, None)))
    # the error angle is atan(|dx_perp| / |x + dx_par|) with x = c1 x c2: when |x| itself is uncertain (planes
    # nearly coincident) the first order underestimates the tail; divide by its one-sided 95 % lower value
    lin = angle_bound(cov, level)
    shrink = 1.0 - normal_quantile(level) * noise_px * rel
    bound = np.degrees(np.where(shrink > 0, np.arctan(np.tan(np.minimum(lin, 1.5)) / np.where(shrink > 0, shrink, 1.0)),
                                math.pi / 2))
    with np.errstate(divide="ignore"):
        snr = np.where(noise_px * rel > 0, 1.0 / np.where(noise_px * rel > 0, noise_px * rel, 1.0), np.inf)
    return DirectionUncertainty(cov=cov, std_deg=std, bound95_deg=bound, jacobian=J, snr=snr)


def distinct_pose_groups(corners: np.ndarray, K: Intrinsics | np.ndarray, noise_px: float,
                         chi2_max: float = 400.0, enough: int | None = None) -> np.ndarray:
    """Group views (n, 4, 2) whose rectangle rotations agree within their noise: labels (n,) (0, 1, ...).

    Each view's rotation ``R_cw`` (27)-(29) at intrinsics ``K`` and its first-order covariance at ``noise_px``
    (:func:`rotation_uncertainty`, batched); a view is the same pose as a group's first view (its leader) when the
    Mahalanobis distance of their relative rotation vector under the summed covariances is below ``chi2_max``
    (default 400: poses closer than about 20 of their combined standard deviations). The groups are made greedily in
    the views' order: the first view not yet in a group leads a new group, which takes every later view close to
    it. So the leaders are pairwise distinct poses, and the count does not grow or shrink with the number of views
    between them (a transitive closure of "close" would chain many distinct views into a few groups). With
    ``enough``, the grouping stops at that many groups (the views not yet grouped get the label -1): the callers only
    need to know whether there are enough distinct poses, and the work and memory are then O(n * enough).

    The default ``chi2_max`` is set by the coverage study (:mod:`study.experiments.coverage`): views jittered by
    0.05 deg about 2-3 poses pass a 99 % chi-square test (11.3) at 0.05 px of noise and still give closed forms
    5-40 standard errors off, while no well-posed scene of the study has two views that close. Views of one group
    carry the information of a single pose (plus averaging of the noise): the closed forms need as many groups as
    unknowns, and views that differ only by a jitter within the noise make them confidently wrong (the estimate is
    strongly biased while its local error bar looks small).
    """
    c = np.asarray(corners, dtype=float)
    n = len(c)
    k = as_k(K)
    R0 = rotation_from_rectangle(c, k)
    h = FD_STEP_PX
    eye8 = np.eye(8).reshape(8, 4, 2)
    J = np.zeros((n, 3, 8))
    for s in range(0, n, 4096):  # chunks: the (n, 16, 4, 2) perturbed views of 10,000 views are 10 MB each
        cs = c[s:s + 4096]
        cp = np.concatenate([cs[:, None] + h * eye8, cs[:, None] - h * eye8], 1)  # (m, 16, 4, 2)
        Rp = rotation_from_rectangle(cp.reshape(-1, 4, 2), k).reshape(len(cs), 16, 3, 3)
        d = _rotvec_small(np.einsum("nmij,nkj->nmik", Rp, R0[s:s + 4096]))
        J[s:s + 4096] = np.swapaxes(d[:, :8] - d[:, 8:], 1, 2) / (2 * h)
    cov = noise_px ** 2 * np.einsum("nij,nkj->nik", J, J) + 1e-18 * np.eye(3)
    label = -np.ones(n, dtype=int)
    g = 0
    for i in range(n):
        if label[i] >= 0:
            continue
        if enough is not None and g >= enough:
            break
        rest = np.flatnonzero(label < 0)  # i and the later views not yet grouped
        dR = np.einsum("ij,mkj->mik", R0[i], R0[rest])  # R_i R_j^T
        w = np.stack([dR[:, 2, 1] - dR[:, 1, 2], dR[:, 0, 2] - dR[:, 2, 0], dR[:, 1, 0] - dR[:, 0, 1]], -1) / 2
        S = cov[i] + cov[rest]
        m2 = np.einsum("mi,mi->m", w, np.linalg.solve(S, w[..., None])[..., 0])
        label[rest[m2 < chi2_max]] = g
        label[i] = g
        g += 1
    return label


# ------------------------------------------------------------------------------------------ generic (numerical)
def numeric_cov(fun, x: np.ndarray, noise_px: float, kind: str = "unit") -> np.ndarray:
    """First-order covariance of ``fun(x)`` for i.i.d. noise ``noise_px`` on every element of ``x`` (pixels), by
    central differences (step :data:`FD_STEP_PX`): ``kind="unit"``: ``fun`` returns a unit vector (3,), the
    covariance (3, 3) of the vector; ``"rotation"``: a rotation (3, 3), the covariance of its rotation vector
    (``R_hat = exp([d]x) R``). For the estimators without a closed-form Jacobian (plane normal, cuboid rotation)."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(fun(x), dtype=float)
    flat = x.reshape(-1)
    cols = []
    for k in range(flat.size):
        e = np.zeros_like(flat)
        e[k] = FD_STEP_PX
        fp = np.asarray(fun((flat + e).reshape(x.shape)), dtype=float)
        fm = np.asarray(fun((flat - e).reshape(x.shape)), dtype=float)
        if kind == "rotation":
            d = _rotvec_small(fp @ f0.T) - _rotvec_small(fm @ f0.T)
        else:
            d = fp - fm
        cols.append(d / (2 * FD_STEP_PX))
    J = np.stack(cols, -1)
    return noise_px ** 2 * J @ J.T


#: The second-order term of the plane normal's covariance, relative to the first: ``cov = cov_1 (1 + c / snr)``.
#: The first order takes the noisy information ``M - N`` for the noise-free one; its own noise adds a term of
#: relative size ``1 / snr`` (the ``M0^+ N M0^+`` term of the second-order covariance of such eigen-estimators,
#: Kanatani), and at small snr the angle's distribution has heavier tails than a Gaussian's. The constant is
#: measured by Monte Carlo (scripts/coverage.py's plane kinds at other seeds, 1,500 short-baseline and 800 general
#: point sets: c = 0 covered 0.89 of the answers with snr below 50, c = 8 covers 0.94-0.95; the snr-50+ answers do
#: not move) and checked on the coverage study's own seeds (tests/geometry/test_plane_second_order.py).
PLANE_SECOND_ORDER = 8.0


def plane_normal_uncertainty(points1: np.ndarray, points2: np.ndarray, K1: Intrinsics | np.ndarray,
                             K2: Intrinsics | np.ndarray, R12: np.ndarray, noise_px: float, use=None,
                             min_plane_angle_deg: float = 0.0, level: float = 0.95
                             ) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """The plane normal of :func:`study.geometry.pose.plane_normal_from_points` and its first-order uncertainty:
    ``(n, cov (3, 3), std_deg, bound95_deg, snr)``; ``snr`` is the information of the weakest direction of the
    normal against the noise's (the smallest eigenvalue of ``M - N`` relative to ``N`` in the plane orthogonal to
    n): the first order holds only when it is well above 1.

    The estimate solves ``M n = l N n`` (``M = sum w_i x_i x_i^T`` of the rows ``x_i = c1 x c2`` of the segments
    P0->Pi, ``N = sum w_i S_i``); at fixed weights (their change moves n only through the residuals ``n . x_i``, a
    higher order), ``dn = -(M - N)^+ (dM n - dl N n)`` (``M - N``: the noise-free information, see below) in the
    plane orthogonal to n, ``dM n = sum w_i (dx_i (x_i . n) + x_i (dx_i . n))``, ``dl = n^T dM n / n^T N n``, with
    ``dx_i = A_i dp`` (pixels of P0 and Pi in both images): the shared point P0 correlates the segments, and the
    Jacobian over all ``4 k`` coordinates keeps that. ``cov = noise_px^2 J J^T (1 + c / snr)`` with the second-order
    factor ``c`` = :data:`PLANE_SECOND_ORDER`.
    """
    n, idx, w, x, A, S = plane_fit(points1, points2, K1, K2, R12, min_plane_angle_deg, max(float(noise_px), 1e-6),
                                   use)
    k = len(np.asarray(points1))
    M = np.einsum("m,mi,mj->ij", w, x, x)
    N = np.einsum("m,mij->ij", w, S)
    nNn = float(n @ N @ n)
    lam = float(n @ M @ n) / nNn
    # M n = l N n at fixed weights and S: (M - l N) dn = -(dM n - dl N n), dl = n^T dM n / n^T N n, dn . n = 0
    P = np.eye(3) - np.outer(n, n)
    # the information: at noisy rows E[M] = M0 + N (the noise of the rows looks like information), so the tangent
    # part of M - N estimates M0; its smallest eigenvalue against N's is the signal-to-noise ratio of the weakest
    # direction (below a few, the first order does not hold: the near-singular regime)
    E = np.linalg.svd(P)[0][:, :2]  # an orthonormal basis of the tangent plane
    T = E.T @ (M - N) @ E
    Nt = E.T @ N @ E
    Lc = np.linalg.cholesky(Nt)
    Li = np.linalg.inv(Lc)
    snr = float(np.linalg.eigvalsh(Li @ T @ Li.T)[0])
    lt, Vt_ = np.linalg.eigh(T)
    lt = np.maximum(lt, 1e-12 * max(float(np.max(np.abs(lt))), 1e-300))
    Ainv = E @ (Vt_ / lt) @ Vt_.T @ E.T
    xn = x @ n  # (m,)
    An = np.einsum("mci,i->mc", A, n)  # (m, 8)
    G = w[:, None, None] * (A * xn[:, None, None] + x[:, None, :] * An[:, :, None])  # (m, 8, 3): dM n per pixel
    dl = 2.0 * w[:, None] * xn[:, None] * An / nNn  # (m, 8)
    G = G - dl[..., None] * (N @ n)
    Jseg = -np.einsum("ij,mcj->mci", Ainv @ P, G)  # (m, 8, 3): dn / d pixels of segment i
    J = np.zeros((3, 4 * k))  # columns: points1 (u, v) x k, then points2
    for m, i in enumerate(idx):
        for cam, off in ((0, 0), (1, 2 * k)):
            J[:, off:off + 2] += Jseg[m, 4 * cam:4 * cam + 2].T  # P0
            J[:, off + 2 * i:off + 2 * i + 2] += Jseg[m, 4 * cam + 2:4 * cam + 4].T  # Pi
    cov = noise_px ** 2 * J @ J.T
    if snr > 0:  # the second order (see PLANE_SECOND_ORDER): relative 1 / snr
        cov = cov * (1.0 + PLANE_SECOND_ORDER / snr)
    std = math.degrees(math.sqrt(max(float(np.trace(cov)), 0.0)))
    return n, cov, std, math.degrees(float(angle_bound(cov, level))), snr

