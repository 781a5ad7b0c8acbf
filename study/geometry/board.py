"""Maximum-likelihood calibration from the points of a planar pattern of known layout (beyond the paper).

The joint refinement of the intrinsics, OpenCV's lens distortion and every view's pose on *all* detected points
of a pattern whose plane coordinates are known (a chessboard's inner corners at ``(c, r, 0)`` squares), started
from the paper's closed form (Sec. III) and the plumb-line distortion estimate. The measurement model is the
paper's (1)-(3) with OpenCV's distortion (:mod:`study.geometry.distortion`) between the normalized and the
pixel coordinates:

    x_c = R_i X_j + t_i,  (x, y) = (x_c / z_c, y_c / z_c),  (x_d, y_d) = dist(x, y; k1, k2, p1, p2, k3),
    u = kx x_d + u0,  v = ky y_d + v0,

with i.i.d. Gaussian noise on ``(u, v)``: the likelihood OpenCV's ``calibrateCamera`` maximizes, so the
reprojection RMS (:attr:`BoardCalibration.rms_px`, the RMS of the 2-D distances between the detected and the
reprojected points, overall and per view) is comparable with OpenCV's figure.

Unknowns: the intrinsics of ``model`` (4: kx, ky, u0, v0; 3: k, u0, v0; 1: k, principal point fixed), the
distortion terms chosen (:data:`TERMS`: none, k1, k1 k2, k1 k2 p1 p2, k1 k2 p1 p2 k3; the others zero), and per
view a rotation (``R <- exp([w]x) R``) and ``t`` (units of the object points). Levenberg-Marquardt with the
analytic Jacobian; the per-view pose blocks are eliminated by the Schur complement (as in
:mod:`study.geometry.refine`). Standard errors ``sqrt(diag(s^2 S^-1))`` with ``s^2`` the residual variance on
``2 N - p`` degrees of freedom; 95 % intervals with Student's t.

:func:`select_distortion` fits every candidate distortion model and chooses by the Bayesian information
criterion ``BIC = N_res ln(SSR / N_res) + p ln(N_res)`` (smallest wins): a term enters only when it lowers the
residual more than noise would; on a lens-free camera the choice is "none" (or a term whose estimate is
consistent with zero), so the intrinsics are not biased by a model the data do not support.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from study.errors import DegenerateGeometryError, InputError
from study.geometry.calibration import check_model
from study.geometry.camera import Intrinsics
from study.geometry.distortion import as_coefficients, undistort_normalized
from study.geometry.so3 import exp as so3_exp
from study.geometry.uncertainty import t_quantile

__all__ = ["TERMS", "BoardCalibration", "DistortionChoice", "refine_board", "select_distortion", "board_poses"]

#: Candidate distortion models: the indices of ``[k1, k2, p1, p2, k3]`` each estimates.
TERMS = {"none": (), "k1": (0,), "k1k2": (0, 1), "k1k2p1p2": (0, 1, 2, 3), "k1k2p1p2k3": (0, 1, 2, 3, 4)}
_DNAMES = ("k1", "k2", "p1", "p2", "k3")
_INAMES = {4: ("kx", "ky", "u0", "v0"), 3: ("k", "u0", "v0"), 1: ("k",)}


@dataclass
class BoardCalibration:
    """Result of :func:`refine_board`.

    ``intrinsics``; ``distortion`` ``[k1, k2, p1, p2, k3]`` (the terms not in ``terms`` are 0);
    ``R`` (n, 3, 3), ``t`` (n, 3): ``x_c = R X + t`` per view, ``t`` in the object points' unit;
    ``stderr`` / ``ci95``: per estimated parameter (``kx, ky, u0, v0`` always present, ``None`` for a fixed
    one; the distortion terms of ``terms``); ``rms_px``: RMS 2-D reprojection error over every point;
    ``per_view_rms_px`` (n,); ``residuals`` (n, m, 2) detected minus reprojected (px); ``sigma_px``: the
    estimated noise per coordinate; ``dof``: residual degrees of freedom; ``cov``: covariance of
    ``param_names``; ``ssr``: residual sum of squares; ``converged``, ``nfev``.
    """

    intrinsics: Intrinsics
    distortion: np.ndarray
    terms: str
    model: int
    R: np.ndarray
    t: np.ndarray
    stderr: dict[str, float | None]
    ci95: dict[str, tuple[float, float] | None]
    rms_px: float
    per_view_rms_px: np.ndarray
    residuals: np.ndarray
    sigma_px: float
    dof: int
    cov: np.ndarray
    param_names: tuple[str, ...]
    ssr: float
    converged: bool
    nfev: int
    warnings: list[str] = field(default_factory=list)

    @property
    def n_params(self) -> int:
        """Estimated parameters: the global ones and 6 per view."""
        return len(self.param_names) + 6 * len(self.R)

    @property
    def bic(self) -> float:
        """``N_res ln(SSR / N_res) + p ln(N_res)`` (module doc)."""
        n = self.residuals.size
        return float(n * np.log(max(self.ssr, 1e-300) / n) + self.n_params * np.log(n))


def _check_points(image_points: object, object_points: object) -> tuple[np.ndarray, np.ndarray]:
    try:
        x = np.asarray(image_points, dtype=float)
        X = np.asarray(object_points, dtype=float)
    except (TypeError, ValueError):
        raise InputError("image_points, object_points: expected numeric arrays") from None
    if x.ndim != 3 or x.shape[-1] != 2 or x.shape[1] < 4:
        raise InputError(f"image_points: expected (n views, m >= 4 points, 2), got shape {list(x.shape)}")
    if X.ndim != 2 or X.shape[0] != x.shape[1] or X.shape[1] not in (2, 3):
        raise InputError(f"object_points: expected ({x.shape[1]}, 2) or ({x.shape[1]}, 3) plane points, got "
                         f"shape {list(X.shape)}")
    if X.shape[1] == 3:
        if np.any(np.abs(X[:, 2]) > 1e-12 * max(1.0, float(np.abs(X).max()))):
            raise InputError("object_points: the pattern must be planar (z = 0)")
        X = X[:, :2]
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(X))):
        raise InputError("image_points, object_points: expected finite numbers")
    return x, X


def _homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """DLT homographies (n, 3, 3) mapping ``src`` (m, 2) to ``dst`` (n, m, 2), Hartley-normalized."""
    def norm(p):
        mu = p.mean(-2, keepdims=True)
        s = np.sqrt(2.0) / np.maximum(np.sqrt(np.sum((p - mu) ** 2, -1)).mean(-1), 1e-12)
        T = np.zeros(p.shape[:-2] + (3, 3))
        T[..., 0, 0] = T[..., 1, 1] = s
        T[..., 0, 2] = -s * mu[..., 0, 0]
        T[..., 1, 2] = -s * mu[..., 0, 1]
        T[..., 2, 2] = 1.0
        return (p - mu) * s[..., None, None], T
    a, Ta = norm(src)
    b, Tb = norm(dst)
    n, m = dst.shape[:2]
    A = np.zeros((n, 2 * m, 9))
    x, y = a[:, 0], a[:, 1]
    u, v = b[..., 0], b[..., 1]
    A[:, 0::2, 0], A[:, 0::2, 1], A[:, 0::2, 2] = x, y, 1.0
    A[:, 0::2, 6], A[:, 0::2, 7], A[:, 0::2, 8] = -u * x, -u * y, -u
    A[:, 1::2, 3], A[:, 1::2, 4], A[:, 1::2, 5] = x, y, 1.0
    A[:, 1::2, 6], A[:, 1::2, 7], A[:, 1::2, 8] = -v * x, -v * y, -v
    h = np.linalg.svd(A, full_matrices=False)[2][:, -1].reshape(n, 3, 3)
    return np.linalg.inv(Tb) @ h @ Ta


def board_poses(image_points: object, object_points: object, K: object, distortion: object = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Each view's pose ``(R (n, 3, 3), t (n, 3))`` from the homography of its undistorted points (Zhang's
    ``[r1 r2 t] ~ K^-1 H``, the rotation projected onto SO(3)): the start of :func:`refine_board`."""
    x, X = _check_points(image_points, object_points)
    k = np.asarray(K, dtype=float).ravel()
    xn = np.stack([(x[..., 0] - k[2]) / k[0], (x[..., 1] - k[3]) / k[1]], -1)
    d = as_coefficients(distortion)
    if np.any(d):
        xn = undistort_normalized(xn, d)[0]
    H = _homography(X, xn)
    s = 2.0 / (np.linalg.norm(H[:, :, 0], axis=-1) + np.linalg.norm(H[:, :, 1], axis=-1))
    H = H * s[:, None, None]
    H = H * np.where(H[:, 2, 2] < 0, -1.0, 1.0)[:, None, None]  # board in front of the camera
    M = np.stack([H[:, :, 0], H[:, :, 1], np.cross(H[:, :, 0], H[:, :, 1])], -1)
    U, _, Vt = np.linalg.svd(M)
    D = np.ones((len(M), 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    return (U * D[:, None, :]) @ Vt, H[:, :, 2]


def _project(X: np.ndarray, R: np.ndarray, t: np.ndarray, k4: np.ndarray, d: np.ndarray, jac: bool = False):
    """Pixels (n, m, 2) and, with ``jac``, the Jacobians w.r.t. the pose (n, m, 2, 6), k4 (n, m, 2, 4) and the
    distortion (n, m, 2, 5)."""
    Xc = X @ np.swapaxes(R[:, :, :2], 1, 2) + t[:, None, :]
    z = Xc[..., 2]
    x, y = Xc[..., 0] / z, Xc[..., 1] / z
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    c = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * c + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * c + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    uv = np.stack([k4[0] * xd + k4[2], k4[1] * yd + k4[3]], -1)
    if not jac:
        return uv, z
    cp = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
    a11 = c + 2.0 * x * x * cp + 2.0 * p1 * y + 6.0 * p2 * x
    a12 = 2.0 * x * y * cp + 2.0 * p1 * x + 2.0 * p2 * y
    a22 = c + 2.0 * y * y * cp + 6.0 * p1 * y + 2.0 * p2 * x
    # d(u, v)/d x_c = diag(kx, ky) A P, P = [[1/z, 0, -x/z], [0, 1/z, -y/z]]; d x_c/d w = -[R X]x, so the
    # rotation columns of each row g are (R X) x g. Every block is built by one stack of its columns.
    iz = 1.0 / z
    X0, X1, X2 = Xc[..., 0] - t[:, None, 0], Xc[..., 1] - t[:, None, 1], Xc[..., 2] - t[:, None, 2]
    cols = []
    for b1, b2, kk in ((a11, a12, k4[0]), (a12, a22, k4[1])):
        g0, g1 = kk * b1 * iz, kk * b2 * iz
        g2 = -(g0 * x + g1 * y)
        cols += [X1 * g2 - X2 * g1, X2 * g0 - X0 * g2, X0 * g1 - X1 * g0, g0, g1, g2]
    Jp = np.stack(cols, -1).reshape(x.shape + (2, 6))
    zero, one = np.zeros_like(x), np.ones_like(x)
    Jk = np.stack([xd, zero, one, zero, zero, yd, zero, one], -1).reshape(x.shape + (2, 4))
    r4 = r2 * r2
    xy2 = 2.0 * x * y
    kx, ky = k4[0], k4[1]
    Jd = np.stack([kx * (x * r2), kx * (x * r4), kx * xy2, kx * (r2 + 2.0 * x * x), kx * (x * r4 * r2),
                   ky * (y * r2), ky * (y * r4), ky * (r2 + 2.0 * y * y), ky * xy2, ky * (y * r4 * r2)],
                  -1).reshape(x.shape + (2, 5))
    return uv, z, Jp, Jk, Jd


def _intrinsic_map(model: int) -> np.ndarray:
    """(4, q) matrix taking the model's intrinsic unknowns to d[kx, ky, u0, v0]."""
    return {4: np.eye(4), 3: np.array([[1.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]),
            1: np.array([[1.0], [1.0], [0.0], [0.0]])}[model]


def refine_board(image_points: object, object_points: object, initial: object, model: int = 4, *,
                 terms: str = "k1k2", distortion: object = None, R: object = None, t: object = None,
                 max_iter: int = 100, tol: float = 1e-8) -> BoardCalibration:
    """Maximum-likelihood intrinsics, distortion and poses from the points of a known planar pattern (module doc).

    Parameters
    ----------
    image_points : (n, m, 2) array
        Detected points (pixels, as measured) of the same m pattern points in each of n views.
    object_points : (m, 2) or (m, 3) array
        Their plane coordinates (z = 0), e.g. a chessboard's ``(c, r)`` in squares.
    initial : Intrinsics or (4,) array
        The start ``[kx, ky, u0, v0]`` (the closed form); model 1 keeps its principal point.
    model : {1, 3, 4}
        4: kx, ky, u0, v0; 3: k, u0, v0 (kx = ky); 1: k (principal point fixed).
    terms : str
        The distortion terms estimated, a key of :data:`TERMS`.
    distortion : array of up to 5 numbers, optional
        The start of the distortion (e.g. the plumb-line estimate re-expressed about ``initial``); the terms
        not estimated are held at these values (0 by default: a known distortion is passed with ``terms="none"``).
    R, t : (n, 3, 3), (n, 3), optional
        Start poses (default: :func:`board_poses`).
    max_iter, tol : int, float
        Levenberg-Marquardt's iteration limit and relative cost decrease at which it stops (1e-8: on OpenCV's 14
        sample boards the parameters are then within 4e-4 of their standard errors of the fit run to 1e-10, in one
        to four fewer iterations per candidate model).

    Returns
    -------
    BoardCalibration

    Raises
    ------
    InputError
        Malformed input or an unknown ``terms``.
    DegenerateGeometryError
        Fewer residuals than unknowns, singular information (e.g. all views fronto-parallel), or a point
        behind the camera at the start.
    """
    model = check_model(model)
    x, X = _check_points(image_points, object_points)
    if terms not in TERMS:
        raise InputError(f"terms: expected one of {', '.join(TERMS)}, got {terms!r}")
    k4 = np.asarray(initial.array if isinstance(initial, Intrinsics) else initial, dtype=float).ravel()
    if k4.shape != (4,) or not np.all(np.isfinite(k4)) or not (k4[0] > 0 and k4[1] > 0):
        raise InputError(f"initial: expected [kx, ky, u0, v0] with kx, ky > 0, got {k4.tolist()}")
    k4 = k4.copy()
    if model != 4:
        k4[:2] = 0.5 * (k4[0] + k4[1])
    free = list(TERMS[terms])
    d = as_coefficients(distortion)
    n, m = x.shape[:2]
    q = _intrinsic_map(model)
    g = q.shape[1] + len(free)
    if 2 * n * m <= g + 6 * n:
        raise DegenerateGeometryError(f"image_points: {2 * n * m} residuals for {g + 6 * n} unknowns")
    if R is None or t is None:
        R, t = board_poses(x, X, k4, d)
    R, t = np.array(R, dtype=float), np.array(t, dtype=float)

    def cost(R_, t_, k_, d_):
        """Cost, residuals and the Jacobians at a trial point (a step is usually accepted: they are then reused)."""
        uv, z, *J = _project(X, R_, t_, k_, d_, jac=True)
        if not np.all(z > 0):
            return np.inf, None, None
        r = x - uv
        return float(np.sum(r * r)), r, J

    f, r, J = cost(R, t, k4, d)
    if not np.isfinite(f):
        raise DegenerateGeometryError("image_points: a pattern point lies behind the camera at the start")
    lam, nfev, converged = 1e-3, 1, False
    for _ in range(max_iter):
        Jp, Jk, Jd = J
        Jg = np.concatenate([Jk @ q, Jd[..., free]], -1).reshape(n, 2 * m, g)
        Jp = Jp.reshape(n, 2 * m, 6)
        rr = r.reshape(n, 2 * m)
        JpT = np.swapaxes(Jp, 1, 2)
        D = JpT @ Jp
        B = JpT @ Jg
        Jg2 = Jg.reshape(-1, g)
        C = Jg2.T @ Jg2
        bp = (JpT @ rr[:, :, None])[..., 0]
        bg = Jg2.T @ rr.ravel()
        dD, dC = np.einsum("nii->ni", D), np.diag(C).copy()
        while True:
            Dl = D + lam * dD[:, :, None] * np.eye(6)
            Cl = C + lam * np.diag(dC)
            try:
                Di = np.linalg.inv(Dl)
                BtDi = np.swapaxes(B, 1, 2) @ Di
                S = Cl - np.sum(BtDi @ B, axis=0)
                rhs = bg - np.sum((BtDi @ bp[:, :, None])[..., 0], axis=0)
                dg = np.linalg.solve(S, rhs)
            except np.linalg.LinAlgError:
                lam *= 10.0
                if lam > 1e12:
                    break
                continue
            dp = (Di @ (bp - B @ dg)[:, :, None])[..., 0]
            dk = q @ dg[:q.shape[1]]
            dd = np.zeros(5)
            dd[free] = dg[q.shape[1]:]
            Rn = so3_exp(dp[:, :3]) @ R
            tn = t + dp[:, 3:]
            fn, rn, Jn = cost(Rn, tn, k4 + dk, d + dd)
            nfev += 1
            if fn < f:
                rel = (f - fn) / max(f, 1e-300)
                R, t, k4, d, f, r, J = Rn, tn, k4 + dk, d + dd, fn, rn, Jn
                lam = max(lam / 10.0, 1e-12)
                break
            lam *= 10.0
            if lam > 1e12:
                rel = 0.0
                break
        if lam > 1e12 or rel < tol:
            converged = True
            break
    # information at the optimum
    Jp, Jk, Jd = J
    Jg = np.concatenate([Jk @ q, Jd[..., free]], -1).reshape(n, 2 * m, g)
    Jp = Jp.reshape(n, 2 * m, 6)
    JpT = np.swapaxes(Jp, 1, 2)
    B = JpT @ Jg
    C = Jg.reshape(-1, g).T @ Jg.reshape(-1, g)
    try:
        S = C - np.sum(np.swapaxes(B, 1, 2) @ np.linalg.inv(JpT @ Jp) @ B, axis=0)
        sc = np.sqrt(np.maximum(np.diag(S), 1e-300))
        Sn = S / np.outer(sc, sc)
        if np.linalg.cond(Sn) > 1e12:
            raise np.linalg.LinAlgError
        Sinv = np.linalg.inv(Sn) / np.outer(sc, sc)
    except np.linalg.LinAlgError:
        raise DegenerateGeometryError("image_points: the intrinsics are not observable from these views (singular "
                                      "information; e.g. all views parallel to the image plane)") from None
    dof = 2 * n * m - g - 6 * n
    s2 = f / dof
    cov = s2 * Sinv
    names = _INAMES[model] + tuple(_DNAMES[i] for i in free)
    sd = np.sqrt(np.diag(cov))
    tq = t_quantile(0.975, dof)
    src = {4: {"kx": "kx", "ky": "ky", "u0": "u0", "v0": "v0"}, 3: {"kx": "k", "ky": "k", "u0": "u0", "v0": "v0"},
           1: {"kx": "k", "ky": "k"}}[model]
    stderr: dict[str, float | None] = {k: (float(sd[names.index(src[k])]) if k in src else None)
                                       for k in ("kx", "ky", "u0", "v0")}
    for i in free:
        stderr[_DNAMES[i]] = float(sd[names.index(_DNAMES[i])])
    allv = {"kx": k4[0], "ky": k4[1], "u0": k4[2], "v0": k4[3], **{_DNAMES[i]: d[i] for i in range(5)}}
    ci = {k: (None if s is None else (float(allv[k] - tq * s), float(allv[k] + tq * s))) for k, s in stderr.items()}
    e2 = np.sum(r * r, -1)
    return BoardCalibration(intrinsics=Intrinsics(*(float(v) for v in k4)), distortion=d.copy(), terms=terms,
                            model=model, R=R, t=t, stderr=stderr, ci95=ci, rms_px=float(np.sqrt(e2.mean())),
                            per_view_rms_px=np.sqrt(e2.mean(-1)), residuals=r, sigma_px=float(np.sqrt(s2)), dof=dof,
                            cov=cov, param_names=names, ssr=f, converged=converged, nfev=nfev)


@dataclass
class DistortionChoice:
    """Result of :func:`select_distortion`: the ``chosen`` fit, every candidate's fit (``fits``, by terms; a
    candidate that failed maps to its reason) and ``reason``, a sentence saying why."""

    chosen: BoardCalibration
    fits: dict[str, BoardCalibration | str]
    reason: str


def select_distortion(image_points: object, object_points: object, initial: object, model: int = 4, *,
                      candidates: tuple[str, ...] = ("none", "k1", "k1k2", "k1k2p1p2", "k1k2p1p2k3"),
                      distortion: object = None) -> DistortionChoice:
    """Fit each candidate distortion model with :func:`refine_board` and choose the smallest BIC (module doc).

    Each candidate starts from ``initial`` and ``distortion`` (the plumb-line estimate) restricted to its
    terms; the poses of the previous candidate's fit seed the next. Raises
    :class:`DegenerateGeometryError` when no candidate can be fitted.
    """
    for c in candidates:
        if c not in TERMS:
            raise InputError(f"candidates: expected keys of {', '.join(TERMS)}, got {c!r}")
    if not candidates:
        raise InputError("candidates: none given")
    fits: dict[str, BoardCalibration | str] = {}
    d0 = as_coefficients(distortion)
    prev: BoardCalibration | None = None
    for c in sorted(candidates, key=lambda c: (len(TERMS[c]) == 0, len(TERMS[c]))):
        # nested models warm-started from the next smaller one (its K, distortion and poses); "none" from the start
        free = list(TERMS[c])
        dc = np.zeros(5)
        if prev is not None and set(TERMS[prev.terms]) <= set(free) and free:
            k0, dc[list(TERMS[prev.terms])], R, t = prev.intrinsics.array, prev.distortion[list(TERMS[prev.terms])], prev.R, prev.t
        else:
            k0, R, t = initial, (prev.R if prev is not None else None), (prev.t if prev is not None else None)
            dc[free] = d0[free]
        try:
            fit = refine_board(image_points, object_points, k0, model, terms=c, distortion=dc, R=R, t=t)
        except DegenerateGeometryError as exc:
            fits[c] = str(exc)
            continue
        fits[c] = fit
        if free:
            prev = fit
    fits = {c: fits[c] for c in candidates if c in fits}
    ok = {c: f for c, f in fits.items() if isinstance(f, BoardCalibration)}
    if not ok:
        raise DegenerateGeometryError("distortion: no candidate model could be fitted (" +
                                      "; ".join(f"{c}: {f}" for c, f in fits.items()) + ")")
    best = min(ok, key=lambda c: ok[c].bic)
    order = sorted(ok, key=lambda c: ok[c].bic)
    runner = order[1] if len(order) > 1 else None
    reason = (f"distortion model {best} by the Bayesian information criterion (BIC {ok[best].bic:.1f}"
              + (f"; next {runner}: {ok[runner].bic:.1f}" if runner else "") + ")")
    return DistortionChoice(chosen=ok[best], fits=fits, reason=reason)
