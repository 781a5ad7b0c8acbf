"""Lens distortion: OpenCV's model, and its radial part estimated from straightness (plumb-line; beyond the paper).

The paper's camera (1) has no distortion; real lenses bend straight edges by several pixels near the image
border, enough to move the closed forms (15)-(21) by several percent. This module holds the pieces the
real-image chain needs, as pure numpy functions of pixel coordinates:

* :func:`distort_points` / :func:`undistort_points`: OpenCV's model with coefficients in OpenCV's order
  ``[k1, k2, p1, p2, k3]`` about the camera ``K = [kx, ky, u0, v0]``: for an undistorted normalized point
  ``x = (u - u0) / kx``, ``y = (v - v0) / ky``, ``r^2 = x^2 + y^2``,

      x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
      y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y

  and the measured pixel is ``u_d = kx x_d + u0``, ``v_d = ky y_d + v0`` (``cv2.projectPoints``;
  ``cv2.undistortPoints`` is the inverse, here by Newton's method to 1e-12).
* :func:`estimate_plumbline`: ``k1`` (and ``k2``) and the distortion centre from point sets that are straight
  lines in space (edges of a sheet, chessboard rows), before any calibration. Straightness fixes only
  ``k_i f^(2i)``, never the focal length ``f`` (the undistorted *pixel* image does not depend on the ``f``
  used), so the estimate runs with a nominal ``f`` and :func:`rescale_radial` converts it.
* :func:`fit_coefficients`: the OpenCV coefficients about a given camera ``K`` that reproduce another
  distortion map (e.g. the plumb-line's, whose centre is not the principal point) over given pixels, by linear
  least squares. A radial distortion about a centre offset from the principal point is, to first order in the
  offset, OpenCV's tangential (decentering) form, so ``p1, p2`` absorb the offset.

Every bad input raises :class:`~study.errors.InputError`; points beyond the radius where a model stops being
invertible raise :class:`~study.errors.DegenerateGeometryError`.

References
----------
Brown, "Close-range camera calibration", Photogramm. Eng. 37(8), 1971 (the model, plumb-line);
Devernay, Faugeras, "Straight lines have to be straight", Mach. Vis. Appl. 13, 2001 (plumb-line estimation);
OpenCV, ``calib3d`` documentation (coefficient order).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from study.errors import DegenerateGeometryError, InputError
from study.geometry.camera import as_k

#: Smallest accepted Jacobian determinant of the distortion map (normalized units): below it the model folds
#: over (barrel distortion beyond its monotonic radius) and has no inverse there.
MIN_JACOBIAN = 1e-3


def check_coefficients(coeffs: object, name: str = "distortion") -> np.ndarray:
    """``[k1, k2, p1, p2, k3]`` (5,) from 0-5 finite numbers in OpenCV's order (missing ones are 0)."""
    try:
        d = np.asarray(coeffs, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers [k1, k2, p1, p2, k3]") from None
    if d.size > 5:
        if np.any(d[5:] != 0):
            raise InputError(f"{name}: only OpenCV's k1, k2, p1, p2, k3 are modelled (the rational and prism "
                             f"terms must be 0), got {d.size} coefficients")
        d = d[:5]
    if not np.all(np.isfinite(d)):
        raise InputError(f"{name}: contains a non-finite coefficient")
    return np.concatenate([d, np.zeros(5 - d.size)])


def _k4(K: object) -> np.ndarray:
    k = as_k(K, "K")
    if k.shape != (4,) or not (k[0] > 0 and k[1] > 0):
        raise InputError(f"K: expected one camera [kx, ky, u0, v0] with kx, ky > 0, got {np.asarray(k).tolist()}")
    return k


def _model(x: np.ndarray, y: np.ndarray, d: np.ndarray, jac: bool = False):
    """Distorted normalized ``(x_d, y_d)`` of undistorted ``(x, y)``, and with ``jac`` the 2x2 Jacobian entries."""
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    rad = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    if not jac:
        return xd, yd
    g = 2 * k1 + r2 * (4 * k2 + 6 * k3 * r2)  # d rad / d(x, y) = g (x, y)
    a = rad + g * x * x + 2 * p1 * y + 6 * p2 * x
    b = g * x * y + 2 * p1 * x + 2 * p2 * y
    c = rad + g * y * y + 6 * p1 * y + 2 * p2 * x
    return xd, yd, a, b, c  # J = [[a, b], [b, c]] (symmetric)


def distort_points(uv: object, K: object, coeffs: object) -> np.ndarray:
    """Measured (distorted) pixels of undistorted pixels ``uv`` (..., 2): OpenCV's model (module doc).

    Parameters
    ----------
    uv : (..., 2) array
        Undistorted pixels (what the pinhole camera (1) would see).
    K : Intrinsics or [kx, ky, u0, v0]
        The camera the coefficients refer to.
    coeffs : sequence of up to 5 numbers
        ``[k1, k2, p1, p2, k3]`` (OpenCV's order; missing trailing ones are 0).
    """
    k = _k4(K)
    d = check_coefficients(coeffs)
    p = np.asarray(uv, dtype=float)
    if p.shape[-1:] != (2,):
        raise InputError(f"uv: expected points (..., 2), got shape {list(p.shape)}")
    xd, yd = _model((p[..., 0] - k[2]) / k[0], (p[..., 1] - k[3]) / k[1], d)
    return np.stack([k[0] * xd + k[2], k[1] * yd + k[3]], -1)


def _undistort_normalized(xd: np.ndarray, yd: np.ndarray, d: np.ndarray, iterations: int = 50):
    """Newton's method for ``(x, y)`` with ``model(x, y) = (xd, yd)``, from ``(x, y) = (xd, yd)``.

    Returns ``(x, y, a, b, c, ok)``: the solution, the Jacobian entries of the model there, and which points
    converged to an invertible place of the model (Jacobian determinant > :data:`MIN_JACOBIAN`)."""
    x, y = xd.copy(), yd.copy()
    if not np.any(d):
        one = np.ones_like(x)
        return x, y, one, np.zeros_like(x), one, np.ones(x.shape, bool)
    for _ in range(iterations):
        fx, fy, a, b, c = _model(x, y, d, jac=True)
        ex, ey = fx - xd, fy - yd
        det = a * c - b * b
        det = np.where(np.abs(det) > 1e-12, det, 1e-12)
        sx, sy = (c * ex - b * ey) / det, (a * ey - b * ex) / det
        step = np.sqrt(sx * sx + sy * sy)
        sc = np.minimum(1.0, 0.5 / np.maximum(step, 1e-300))  # damped: never more than 0.5 (normalized) a step
        x, y = x - sc * sx, y - sc * sy
        if not np.max(step, initial=0.0) > 1e-13:
            break
    fx, fy, a, b, c = _model(x, y, d, jac=True)
    ok = (np.hypot(fx - xd, fy - yd) < 1e-9) & (a * c - b * b > MIN_JACOBIAN) & np.isfinite(x) & np.isfinite(y)
    return x, y, a, b, c, ok


def undistort_points(uv: object, K: object, coeffs: object, *, check: bool = True) -> np.ndarray:
    """Undistorted pixels of measured pixels ``uv`` (..., 2): the inverse of :func:`distort_points`.

    Solved per point by Newton's method (to 1e-12 in normalized units; ``cv2.undistortPoints`` with its
    default 5 fixed-point iterations is off by up to 0.02 px in the image corners of a strong barrel lens).

    Raises
    ------
    DegenerateGeometryError
        With ``check``, a point lies beyond the radius where the model folds over (its Jacobian determinant
        <= :data:`MIN_JACOBIAN`) or Newton's method did not converge: the coefficients do not describe it.
        Without ``check`` such points are returned as they are (finite, unreliable).
    """
    k = _k4(K)
    d = check_coefficients(coeffs)
    p = np.asarray(uv, dtype=float)
    if p.shape[-1:] != (2,) or not np.all(np.isfinite(p)):
        raise InputError(f"uv: expected finite points (..., 2), got shape {list(p.shape)}")
    x, y, _, _, _, ok = _undistort_normalized((p[..., 0] - k[2]) / k[0], (p[..., 1] - k[3]) / k[1], d)
    if check and not np.all(ok):
        i = int(np.flatnonzero(~ok.ravel())[0])
        u, v = p.reshape(-1, 2)[i]
        raise DegenerateGeometryError(f"distortion {np.round(d, 5).tolist()}: the pixel ({u:.1f}, {v:.1f}) lies "
                                      "beyond the radius where the model is invertible")
    x = np.where(np.isfinite(x), x, (p[..., 0] - k[2]) / k[0])
    y = np.where(np.isfinite(y), y, (p[..., 1] - k[3]) / k[1])
    return np.stack([k[0] * x + k[2], k[1] * y + k[3]], -1)


def undistortion_stretch(uv: object, K: object, coeffs: object, normals: object) -> np.ndarray:
    """``|J_u^T n|`` at measured pixels ``uv`` (n, 2) for unit image directions ``normals`` (n, 2).

    ``J_u`` is the Jacobian of the undistortion map (pixels to pixels). A distance ``d`` to a line of normal
    ``n`` in the undistorted image is, to first order, ``d / |J_u^T n|`` in the measured image: dividing by
    this stretch turns undistorted residuals into image-space ones (no pull of a fit toward a shrinking map).
    """
    k = _k4(K)
    d = check_coefficients(coeffs)
    p = np.asarray(uv, dtype=float)
    n = np.asarray(normals, dtype=float)
    _, _, a, b, c, _ = _undistort_normalized((p[..., 0] - k[2]) / k[0], (p[..., 1] - k[3]) / k[1], d)
    # pixel Jacobian of the distortion: D = S J S^-1 with S = diag(kx, ky); J_u = D^-1
    sx, sy = k[0], k[1]
    D11, D12, D21, D22 = a, b * sx / sy, b * sy / sx, c
    det = D11 * D22 - D12 * D21
    det = np.where(np.abs(det) > 1e-12, det, 1e-12)
    U11, U12, U21, U22 = D22 / det, -D12 / det, -D21 / det, D11 / det
    tx = U11 * n[..., 0] + U21 * n[..., 1]  # J_u^T n
    ty = U12 * n[..., 0] + U22 * n[..., 1]
    return np.sqrt(tx * tx + ty * ty)


def rescale_radial(k: Sequence[float], f_from: float, f_to: float) -> np.ndarray:
    """Radial coefficients for focal length ``f_to`` of ``[k1, k2(, k3)]`` estimated with ``f_from``:
    ``k_i (f_to / f_from)^(2 i)`` (the same map in pixels)."""
    ka = np.asarray(k, dtype=float).ravel()
    if not (np.isfinite(f_from) and np.isfinite(f_to) and f_from > 0 and f_to > 0):
        raise InputError(f"f_from, f_to: expected positive focal lengths, got {f_from!r}, {f_to!r}")
    s = (f_to / f_from) ** 2
    return ka * s ** np.arange(1, ka.size + 1)


# ------------------------------------------------------------------------------------------- plumb-line
@dataclass
class PlumbLineResult:
    """Radial distortion from straightness (:func:`estimate_plumbline`).

    ``k`` = [k1, k2] (OpenCV order, for the nominal focal length ``f`` and the distortion centre ``centre``:
    the camera ``K = [f, f, cx, cy]`` of :meth:`camera`); ``stderr`` of k and of the centre when fitted (from
    the residual variance; optimistic when the residuals along an edge are correlated); RMS point-to-line
    distance (px) over all used points as measured (``rms_before``) and after correction (``rms_after``), per
    line before and after; ``rejected_lines``: ``(index, reason)`` of lines left out as not straight.
    """

    k: np.ndarray
    centre: np.ndarray
    f: float
    rms_before: float
    rms_after: float
    line_rms_before: np.ndarray
    line_rms: np.ndarray
    n_lines: int
    n_points: int
    stderr: dict = field(default_factory=dict)
    rejected_lines: list = field(default_factory=list)

    @property
    def camera(self) -> np.ndarray:
        """``[f, f, cx, cy]``: the camera the coefficients refer to (for :func:`undistort_points`)."""
        return np.array([self.f, self.f, self.centre[0], self.centre[1]])

    @property
    def coefficients(self) -> np.ndarray:
        """``[k1, k2, 0, 0, 0]`` in OpenCV's order, about :attr:`camera`."""
        return np.array([self.k[0], self.k[1], 0.0, 0.0, 0.0])


def _check_lines(lines: Sequence[object]) -> list[np.ndarray]:
    out = []
    for i, p in enumerate(lines):
        a = np.asarray(p, dtype=float)
        if a.ndim != 2 or a.shape[1] != 2 or not np.all(np.isfinite(a)):
            raise InputError(f"lines[{i}]: expected finite points (n, 2)")
        if len(a) < 3:
            raise InputError(f"lines[{i}]: a line needs at least 3 points for straightness, got {len(a)}")
        out.append(a)
    if len(out) < 2:
        raise InputError(f"lines: the plumb-line estimate needs at least two lines, got {len(out)}")
    return out


def _normal(p: np.ndarray) -> np.ndarray:
    """Unit normal of the total-least-squares line through points (n, 2)."""
    return np.linalg.svd(p - p.mean(axis=0), full_matrices=False)[2][1]


class _Lines:
    """Point sets of many lines stacked once: ``P`` (N, 2), the line index ``seg`` (N,) of every point, and the
    normals ``nref`` (m, 2) of the lines through the measured points (the sign reference of the residuals)."""

    def __init__(self, lines: Sequence[np.ndarray]):
        self.P = np.concatenate(lines)
        self.m = len(lines)
        self.seg = np.repeat(np.arange(self.m), [len(p) for p in lines])
        self.nref = self.normals(self.P)[0]

    def normals(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-line total-least-squares unit normals (m, 2) and centroids (m, 2) of points ``Q`` (N, 2)."""
        cnt = np.bincount(self.seg, minlength=self.m)
        mu = np.stack([np.bincount(self.seg, Q[:, k], self.m) for k in range(2)], -1) / cnt[:, None]
        d = Q - mu[self.seg]
        sxx = np.bincount(self.seg, d[:, 0] * d[:, 0], self.m)
        syy = np.bincount(self.seg, d[:, 1] * d[:, 1], self.m)
        sxy = np.bincount(self.seg, d[:, 0] * d[:, 1], self.m)
        th = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # direction of the major axis
        return np.stack([-np.sin(th), np.cos(th)], -1), mu


def _residuals(L: _Lines, K: np.ndarray, d: np.ndarray, image_space: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances (N,) of every undistorted point to its line's total-least-squares line (see
    :func:`line_residuals`), and which points lie where the model is invertible (N,)."""
    x, y, a, b, c, ok = _undistort_normalized((L.P[:, 0] - K[2]) / K[0], (L.P[:, 1] - K[3]) / K[1], d)
    Q = np.stack([K[0] * x + K[2], K[1] * y + K[3]], -1)
    n, mu = L.normals(Q)
    n = n * np.where(np.sum(n * L.nref, -1) < 0, -1.0, 1.0)[:, None]
    ns = n[L.seg]
    r = np.sum((Q - mu[L.seg]) * ns, -1)
    if image_space:
        sx, sy = K[0], K[1]
        D11, D12, D21, D22 = a, b * sx / sy, b * sy / sx, c  # pixel Jacobian of the distortion
        det = D11 * D22 - D12 * D21
        det = np.where(np.abs(det) > 1e-12, det, 1e-12)
        tx = (D22 * ns[:, 0] - D21 * ns[:, 1]) / det  # J_u^T n with J_u = D^-1
        ty = (-D12 * ns[:, 0] + D11 * ns[:, 1]) / det
        r = r / np.sqrt(tx * tx + ty * ty)
    return r, ok


def line_residuals(lines: Sequence[np.ndarray], K: object, coeffs: object, *, image_space: bool = True
                   ) -> list[np.ndarray]:
    """Per line, the signed distances (px) of its undistorted points to their total-least-squares line.

    With ``image_space`` the distances are divided by :func:`undistortion_stretch` (residuals in the measured
    image, module doc). The sign follows the normal of the line through the measured points, so the
    residuals are smooth functions of the coefficients.
    """
    L = _Lines(_check_lines(lines))
    r, _ = _residuals(L, _k4(K), check_coefficients(coeffs), image_space)
    return np.split(r, np.cumsum([np.sum(L.seg == i) for i in range(L.m)])[:-1])


def estimate_plumbline(lines: Sequence[object], centre: Sequence[float], f: float, *, n_coeffs: int = 2,
                       fit_centre: bool = True, reject: bool = True) -> PlumbLineResult:
    """Radial distortion ``k1`` (``n_coeffs=1``) or ``k1, k2`` from point sets straight in space (plumb-line).

    Parameters
    ----------
    lines : sequence of (n_i, 2) arrays
        Measured pixels, one array per line that is straight in space (an edge's points, a chessboard row);
        n_i >= 3.
    centre : (2,)
        The distortion centre, or its start with ``fit_centre`` (e.g. the image centre).
    f : float
        Nominal focal length in px (any reasonable value, e.g. the image's larger side; see
        :func:`rescale_radial`).
    n_coeffs : {1, 2}
        Radial coefficients estimated (k1; k1 and k2).
    fit_centre : bool
        Also estimate the centre (needs many long lines spread over the image; otherwise it is weakly
        determined and its standard error says so).
    reject : bool
        Lines whose RMS after the fit exceeds 4 times the median line RMS (and 0.5 px) are left out once and
        the fit repeated (a bent sheet, a false edge); they are listed in ``rejected_lines``.

    Returns
    -------
    PlumbLineResult

    Notes
    -----
    Each line's own parameters are eliminated by a total-least-squares fit; the unknowns (k and the centre)
    minimize the sum of squared image-space distances (:func:`line_residuals`) by ``scipy.optimize.least_squares``
    from a staged start (k1 with the centre fixed, then k1 and the centre, then all): the joint fit from
    k = 0 can run into a distant local minimum.
    """
    L = _check_lines(lines)
    if n_coeffs not in (1, 2) or isinstance(n_coeffs, bool):
        raise InputError(f"n_coeffs: expected 1 or 2, got {n_coeffs!r}")
    c0 = np.asarray(centre, dtype=float).reshape(-1)
    if c0.shape != (2,) or not np.all(np.isfinite(c0)):
        raise InputError(f"centre: expected two finite numbers, got {centre!r}")
    if not (np.isfinite(f) and f > 0):
        raise InputError(f"f: expected a positive focal length, got {f!r}")
    scale = float(max(np.ptp(np.concatenate(L), axis=0)))  # the centre's unknowns in units of the points' extent
    npar = n_coeffs + (2 if fit_centre else 0)

    def unpack(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cen = c0 + (p[n_coeffs:n_coeffs + 2] * scale if fit_centre else 0.0)
        K = np.array([f, f, cen[0], cen[1]])
        d = np.zeros(5)
        d[:n_coeffs] = p[:n_coeffs]
        return K, d

    stacks: dict[tuple[int, ...], _Lines] = {}

    def fun(p: np.ndarray, use: list[int]) -> np.ndarray:
        key = tuple(use)
        if key not in stacks:
            stacks[key] = _Lines([L[i] for i in use])
        st = stacks[key]
        K, d = unpack(p)
        with np.errstate(all="ignore"):
            r, ok = _residuals(st, K, d)
        if not np.all(ok) or not np.all(np.isfinite(r)):
            return np.full(len(r), 1e3)  # outside the model's invertible range: a large finite residual
        return r

    use = list(range(len(L)))
    rejected: list[tuple[int, str]] = []
    for attempt in range(2):
        p = np.zeros(npar)
        stages = [[0]] + ([[0, n_coeffs, n_coeffs + 1]] if fit_centre else []) + ([list(range(npar))] if npar > 1 else [])
        for free in stages:
            def sub(q, free=free, p=p):
                full = p.copy()
                full[free] = q
                return fun(full, use)

            p[free] = least_squares(sub, p[free], method="trf", x_scale="jac").x
        res = least_squares(fun, p, args=(use,), method="trf", x_scale="jac")
        K, d = unpack(res.x)
        per = np.split(_residuals(_Lines(L), K, d)[0], np.cumsum([len(x) for x in L])[:-1])
        rms_l = np.array([np.sqrt(np.mean(r ** 2)) for r in per])
        if not reject or attempt == 1:
            break
        med = float(np.median(rms_l[use]))
        bad = [i for i in use if rms_l[i] > max(4.0 * med, 0.5)]
        if not bad:
            break
        rejected = [(i, f"line RMS {rms_l[i]:.2f} px after correction > 4 x the median {med:.2f} px (not straight)")
                    for i in bad]
        use = [i for i in use if i not in bad]
        if len(use) < 2:
            raise DegenerateGeometryError("lines: fewer than two straight lines left after rejecting the bent ones")
    r = res.fun
    dof = max(len(r) - npar - 2 * len(use), 1)
    try:
        cov = np.linalg.inv(res.jac.T @ res.jac) * float(r @ r) / dof
    except np.linalg.LinAlgError:
        raise DegenerateGeometryError("lines: the distortion is not determined by these lines (singular)") from None
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    names = ["k1", "k2"][:n_coeffs] + (["cx", "cy"] if fit_centre else [])
    units = [1.0] * n_coeffs + ([scale, scale] if fit_centre else [])
    before = line_residuals(L, [f, f, c0[0], c0[1]], np.zeros(5), image_space=False)
    return PlumbLineResult(
        k=np.array([d[0], d[1]]), centre=K[2:].copy(), f=float(f),
        rms_before=float(np.sqrt(np.mean(np.concatenate([before[i] for i in use]) ** 2))),
        rms_after=float(np.sqrt(np.mean(np.concatenate([per[i] for i in use]) ** 2))),
        line_rms_before=np.array([np.sqrt(np.mean(b ** 2)) for b in before]), line_rms=rms_l,
        n_lines=len(use), n_points=int(sum(len(L[i]) for i in use)),
        stderr={nm: float(s * u) for nm, s, u in zip(names, sd, units)}, rejected_lines=rejected)


def fit_coefficients(uv: object, K_from: object, coeffs_from: object, K_to: object, terms: str = "k1k2p1p2"
                     ) -> tuple[np.ndarray, float]:
    """OpenCV coefficients about camera ``K_to`` reproducing the distortion ``(K_from, coeffs_from)`` at pixels ``uv``.

    The measured pixels ``uv`` (n, 2) are undistorted with ``(K_from, coeffs_from)``; the coefficients about
    ``K_to`` are then the linear least-squares solution of ``distort(undistorted; K_to) = uv`` (the model is
    linear in them). ``terms``: ``"k1"``, ``"k1k2"``, ``"k1k2p1p2"`` or ``"k1k2p1p2k3"``. Returns
    ``([k1, k2, p1, p2, k3], largest residual in px)``: the residual says how well the requested terms about
    ``K_to`` describe the given map (a centre offset needs ``p1, p2``, module doc).
    """
    opts = {"k1": [0], "k1k2": [0, 1], "k1p1p2": [0, 2, 3], "k1k2p1p2": [0, 1, 2, 3], "k1k2p1p2k3": [0, 1, 2, 3, 4]}
    if terms not in opts:
        raise InputError(f"terms: expected one of {sorted(opts)}, got {terms!r}")
    kt = _k4(K_to)
    p = np.asarray(uv, dtype=float).reshape(-1, 2)
    q = undistort_points(p, K_from, coeffs_from, check=False)
    x, y = (q[:, 0] - kt[2]) / kt[0], (q[:, 1] - kt[3]) / kt[1]
    xd, yd = (p[:, 0] - kt[2]) / kt[0], (p[:, 1] - kt[3]) / kt[1]
    r2 = x * x + y * y
    # columns: d(x_d, y_d) / d(k1, k2, p1, p2, k3), scaled to pixels
    cols_x = [x * r2, x * r2 ** 2, 2 * x * y, r2 + 2 * x * x, x * r2 ** 3]
    cols_y = [y * r2, y * r2 ** 2, r2 + 2 * y * y, 2 * x * y, y * r2 ** 3]
    A = np.concatenate([kt[0] * np.stack(cols_x, -1), kt[1] * np.stack(cols_y, -1)])[:, opts[terms]]
    b = np.concatenate([kt[0] * (xd - x), kt[1] * (yd - y)])
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    out = np.zeros(5)
    out[opts[terms]] = sol
    res = (A @ sol - b).reshape(2, -1)
    return out, float(np.max(np.hypot(res[0], res[1]), initial=0.0))
