"""Lens distortion (beyond the paper): OpenCV's model, and its radial part estimated from straightness.

The paper's camera model (1) is distortion-free: ``u = kx x + u0, v = ky y + v0`` with the normalized
coordinates ``x = x_c / z_c, y = y_c / z_c``. Real lenses bend straight edges by several pixels near the image
border, enough to move the closed forms (15)-(21) by several percent. OpenCV's model (``cv2.projectPoints``)
inserts, between the normalized and the pixel coordinates,

    r^2 = x^2 + y^2,   c = 1 + k1 r^2 + k2 r^4 + k3 r^6,
    x_d = x c + 2 p1 x y + p2 (r^2 + 2 x^2),   y_d = y c + p1 (r^2 + 2 y^2) + 2 p2 x y,
    u = kx x_d + u0,   v = ky y_d + v0.

Coefficients are always given and returned in OpenCV's order ``[k1, k2, p1, p2, k3]`` (shorter inputs are
padded with zeros: ``[k1]``, ``[k1, k2]`` or four numbers; :func:`as_coefficients`).

The model: :func:`distort_normalized` and its Jacobian :func:`distortion_jacobian` (normalized coordinates),
:func:`undistort_normalized` (their inverse, Newton's method), and the pixel versions :func:`distort` /
:func:`undistort` (through ``K``). :func:`undistort` inverts the map by Newton's method on the 2 x 2 Jacobian
(quadratic convergence; OpenCV's ``undistortPoints`` uses a fixed-point iteration that needs more steps for
strong distortion: its default 5 steps are off by more than 1e-3 px for a barrel lens with k1 = -0.3).
Points beyond the fold of the map (where the Jacobian's determinant changes sign, e.g. far outside the image of
a barrel lens) have no unique preimage: :func:`undistort_normalized` flags them, :func:`undistort` raises.

Estimation: the maximum-likelihood refinement (:func:`study.geometry.refine.refine`, ``distortion=``) estimates k1
or k1, k2 jointly with the intrinsics from the corners and points along the straight sides.
:func:`estimate_plumbline` estimates ``k1`` (and ``k2``) and the distortion centre from point sets that are
straight lines in space (edges of a sheet, chessboard rows) before any calibration; straightness fixes only
``k_i f^(2i)``, never the focal length ``f``, so the estimate runs with a nominal ``f`` and :func:`rescale_radial`
converts it. :func:`fit_coefficients` re-expresses a distortion map about another camera ``K`` (a radial
distortion about a centre offset from the principal point is, to first order, OpenCV's tangential form, so
``p1, p2`` absorb the offset).

References
----------
Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 1966, and "Close-range camera
calibration", Photogramm. Eng. 37(8), 1971 (the model, plumb-line); Devernay, Faugeras, "Straight lines have to be
straight", Mach. Vis. Appl. 13, 2001 (plumb-line estimation); Bradski, Kaehler, *Learning OpenCV*, O'Reilly, 2008,
ch. 11, and OpenCV's calib3d documentation (the form and order of the coefficients).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from study.errors import DegenerateGeometryError, InputError
from study.geometry.camera import Intrinsics, as_k

__all__ = ["as_coefficients", "distort_normalized", "distortion_jacobian", "undistort_normalized",
           "distort", "undistort", "undistortion_stretch", "rescale_radial", "PlumbLineResult", "line_residuals",
           "estimate_plumbline", "fit_coefficients"]


def as_coefficients(coeffs: object, name: str = "distortion") -> np.ndarray:
    """OpenCV's distortion coefficients as a float array ``[k1, k2, p1, p2, k3]`` (5,).

    Parameters
    ----------
    coeffs : None or sequence of 1, 2, 4 or 5 numbers
        ``None`` (no distortion: zeros), ``[k1]``, ``[k1, k2]``, ``[k1, k2, p1, p2]`` or ``[k1, k2, p1, p2, k3]``
        (any array shape holding that many numbers).
    name : str
        Named in the error message.

    Returns
    -------
    (5,) ndarray
        The coefficients, zero-padded.

    Raises
    ------
    InputError
        Another count of numbers, or a non-finite one.
    """
    if coeffs is None:
        return np.zeros(5)
    try:
        c = np.asarray(coeffs, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected up to 5 numbers [k1, k2, p1, p2, k3], got {coeffs!r}") from None
    if c.size > 5 or c.size == 0 or c.size == 3 or not np.all(np.isfinite(c)):
        raise InputError(f"{name}: expected 1, 2, 4 or 5 finite numbers [k1, k2, p1, p2, k3] (OpenCV's rational and "
                         f"thin-prism terms are not modelled), got {coeffs!r}")
    out = np.zeros(5)
    out[: c.size] = c
    return out


def distort_normalized(xy: np.ndarray, coeffs: object) -> np.ndarray:
    """Distorted normalized coordinates of undistorted ones, OpenCV's model.

    Parameters
    ----------
    xy : (..., 2) array
        Undistorted normalized coordinates ``(x_c / z_c, y_c / z_c)``.
    coeffs : sequence of numbers
        ``[k1, k2, p1, p2, k3]`` or a prefix of it (:func:`as_coefficients`).

    Returns
    -------
    (..., 2) ndarray
        ``(x_d, y_d)`` of the module docstring.
    """
    d = as_coefficients(coeffs)
    xy = np.asarray(xy, dtype=float)
    x, y = xy[..., 0], xy[..., 1]
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    c = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * c + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * c + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([xd, yd], -1)


def distortion_jacobian(xy: np.ndarray, coeffs: object) -> np.ndarray:
    """Jacobian ``d(x_d, y_d) / d(x, y)`` of :func:`distort_normalized`.

    Parameters
    ----------
    xy : (..., 2) array
        Undistorted normalized coordinates.
    coeffs : sequence of numbers
        ``[k1, k2, p1, p2, k3]`` or a prefix of it.

    Returns
    -------
    (..., 2, 2) ndarray
        ``[[dx_d/dx, dx_d/dy], [dy_d/dx, dy_d/dy]]`` (symmetric for this model).
    """
    d = as_coefficients(coeffs)
    xy = np.asarray(xy, dtype=float)
    x, y = xy[..., 0], xy[..., 1]
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    c = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    cp = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # dc / d r^2
    a11 = c + 2.0 * x * x * cp + 2.0 * p1 * y + 6.0 * p2 * x
    a12 = 2.0 * x * y * cp + 2.0 * p1 * x + 2.0 * p2 * y
    a22 = c + 2.0 * y * y * cp + 6.0 * p1 * y + 2.0 * p2 * x
    return np.stack([np.stack([a11, a12], -1), np.stack([a12, a22], -1)], -2)


def undistort_normalized(xyd: np.ndarray, coeffs: object, iterations: int = 20,
                         tol: float = 1e-14) -> tuple[np.ndarray, np.ndarray]:
    """Undistorted normalized coordinates of distorted ones (the inverse of :func:`distort_normalized`).

    Parameters
    ----------
    xyd : (..., 2) array
        Distorted normalized coordinates ``(x_d, y_d)``.
    coeffs : sequence of numbers
        ``[k1, k2, p1, p2, k3]`` or a prefix of it.
    iterations : int
        Largest number of Newton steps.
    tol : float
        Convergence threshold on the step (normalized units; 1e-14 is ~1e-11 px for kx ~ 1000 px).

    Returns
    -------
    xy : (..., 2) ndarray
        ``(x, y)`` with ``distort_normalized(xy) = xyd``; the last iterate where ``ok`` is False (finite,
        never NaN).
    ok : (...,) bool ndarray
        Converged with a positive Jacobian determinant (False: no unique preimage, the point lies beyond
        the fold of the distortion map).

    Notes
    -----
    Newton's method from ``(x, y) = (x_d, y_d)``; each step solves the 2 x 2 system of
    :func:`distortion_jacobian` and is limited to half the point's radius plus a constant, so that no
    iterate escapes. 3-5 steps for the distortion of real lenses inside the image.
    """
    d = as_coefficients(coeffs)
    q = np.asarray(xyd, dtype=float)
    if q.shape[-1:] != (2,):
        raise InputError(f"points: expected shape (..., 2), got {list(q.shape)}")
    if not np.any(d):
        return q.copy(), np.ones(q.shape[:-1], dtype=bool)
    # the model and its Jacobian (distort_normalized, distortion_jacobian) written out on the two coordinates: the
    # same arithmetic, without the per-step stacking and coefficient checks (this loop runs inside every fit)
    k1, k2, p1, p2, k3 = (float(v) for v in d)
    qx, qy = q[..., 0], q[..., 1]
    qn = np.sqrt(qx * qx + qy * qy)

    def model(x, y):
        r2 = x * x + y * y
        c = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        cp = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
        ex = x * c + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) - qx
        ey = y * c + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y - qy
        a11 = c + 2.0 * x * x * cp + 2.0 * p1 * y + 6.0 * p2 * x
        a12 = 2.0 * x * y * cp + 2.0 * p1 * x + 2.0 * p2 * y
        a22 = c + 2.0 * y * y * cp + 6.0 * p1 * y + 2.0 * p2 * x
        return ex, ey, a11, a12, a22, a11 * a22 - a12 * a12

    x, y = qx.copy(), qy.copy()
    for _ in range(iterations):
        ex, ey, a11, a12, a22, det = model(x, y)
        good = det > 1e-12
        sdet = np.where(good, det, 1.0)
        dx = np.where(good, (a22 * ex - a12 * ey) / sdet, 0.0)
        dy = np.where(good, (a11 * ey - a12 * ex) / sdet, 0.0)
        # limit a step to the point's own radius (+ a constant), so that no iterate escapes to infinity
        lim = 0.5 * (1.0 + np.sqrt(x * x + y * y))
        sn = np.sqrt(dx * dx + dy * dy)
        f = np.where(sn > lim, lim / np.where(sn > 0, sn, 1.0), 1.0)
        x = x - dx * f
        y = y - dy * f
        if np.all(good & (sn < tol * (1.0 + np.sqrt(x * x + y * y)))):
            break
    ex, ey, *_, det = model(x, y)
    ok = (det > 0) & (np.sqrt(ex * ex + ey * ey) < 1e3 * tol * (1.0 + qn))
    return np.stack([x, y], -1), ok


def _pixels_to_normalized(uv: object, k: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(uv, dtype=float)
    if p.shape[-1:] != (2,):
        raise InputError(f"{name}: expected shape (..., 2), got {list(p.shape)}")
    return np.stack([(p[..., 0] - k[..., 2]) / k[..., 0], (p[..., 1] - k[..., 3]) / k[..., 1]], -1)


def distort(uv: np.ndarray, K: Intrinsics | np.ndarray, coeffs: object) -> np.ndarray:
    """Where a distorted camera images the points that the distortion-free model (1) puts at ``uv``.

    Parameters
    ----------
    uv : (..., 2) array
        Pixels of the distortion-free model ``K [x, y, 1]``.
    K : Intrinsics or (..., 4) array
        ``[kx, ky, u0, v0]`` (broadcast against the points).
    coeffs : sequence of numbers
        ``[k1, k2, p1, p2, k3]`` or a prefix of it.

    Returns
    -------
    (..., 2) ndarray
        ``K [x_d, y_d, 1]``: equal to ``cv2.projectPoints`` of the same rays.
    """
    k = as_k(K)
    if not np.any(as_coefficients(coeffs)):
        return np.array(uv, dtype=float)  # no distortion: the points themselves, exactly
    xd = distort_normalized(_pixels_to_normalized(uv, k, "uv"), coeffs)
    return np.stack([k[..., 0] * xd[..., 0] + k[..., 2], k[..., 1] * xd[..., 1] + k[..., 3]], -1)


def undistort(uv: np.ndarray, K: Intrinsics | np.ndarray, coeffs: object, iterations: int = 20, *,
              check: bool = True) -> np.ndarray:
    """Observed (distorted) pixels to pixels of the distortion-free model (1): the inverse of :func:`distort`.

    Parameters
    ----------
    uv : (..., 2) array
        Observed pixels.
    K : Intrinsics or (..., 4) array
        ``[kx, ky, u0, v0]``.
    coeffs : sequence of numbers
        ``[k1, k2, p1, p2, k3]`` or a prefix of it.
    iterations : int
        Largest number of Newton steps (:func:`undistort_normalized`).
    check : bool
        Refuse points beyond the fold (default); without it they are returned as the last iterate (finite,
        unreliable), e.g. for a least-squares fit that only needs most points.

    Returns
    -------
    (..., 2) ndarray
        Equal to ``cv2.undistortPoints(uv, K, coeffs, P=K)`` run to convergence.

    Raises
    ------
    InputError
        Malformed or non-finite points.
    DegenerateGeometryError
        With ``check``, a point beyond the fold of the distortion map, where the model is not invertible (no
        unique undistorted point): the coefficients do not describe it.
    """
    k = as_k(K)
    p = np.asarray(uv, dtype=float)
    if not np.all(np.isfinite(p)):
        raise InputError("uv: contains a non-finite number")
    if not np.any(as_coefficients(coeffs)):
        return p.copy()  # no distortion: the points themselves, exactly
    xy, ok = undistort_normalized(_pixels_to_normalized(p, k, "uv"), coeffs, iterations)
    if check and not np.all(ok):
        i = int(np.flatnonzero(~np.broadcast_to(ok, p.shape[:-1]).ravel())[0])
        u, v = p.reshape(-1, 2)[i]
        raise DegenerateGeometryError(f"distortion {np.round(as_coefficients(coeffs), 5).tolist()}: {int(np.sum(~ok))} "
                                      f"point(s), e.g. ({u:.1f}, {v:.1f}), lie beyond the fold of the distortion map, "
                                      "where the model is not invertible")
    return np.stack([k[..., 0] * xy[..., 0] + k[..., 2], k[..., 1] * xy[..., 1] + k[..., 3]], -1)


def undistortion_stretch(uv: object, K: object, coeffs: object, normals: object) -> np.ndarray:
    """``|J_u^T n|`` at measured pixels ``uv`` (n, 2) for unit image directions ``normals`` (n, 2).

    ``J_u`` is the Jacobian of the undistortion map (pixels to pixels). A distance ``d`` to a line of normal
    ``n`` in the undistorted image is, to first order, ``d / |J_u^T n|`` in the measured image: dividing by
    this stretch turns undistorted residuals into image-space ones (no pull of a fit toward a shrinking map).
    """
    k = as_k(K)
    xy, _ = undistort_normalized(_pixels_to_normalized(uv, k, "uv"), coeffs)
    return _stretch(distortion_jacobian(xy, coeffs), k, np.asarray(normals, dtype=float))


def _stretch(J: np.ndarray, k: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``|J_u^T n|`` from the normalized distortion Jacobian ``J`` (..., 2, 2) at the undistorted points."""
    a, b, c = J[..., 0, 0], J[..., 0, 1], J[..., 1, 1]
    sx, sy = k[..., 0], k[..., 1]
    D11, D12, D21, D22 = a, b * sx / sy, b * sy / sx, c  # pixel Jacobian of the distortion: S J S^-1
    det = D11 * D22 - D12 * D21
    det = np.where(np.abs(det) > 1e-12, det, 1e-12)
    tx = (D22 * n[..., 0] - D21 * n[..., 1]) / det  # J_u^T n with J_u = D^-1
    ty = (-D12 * n[..., 0] + D11 * n[..., 1]) / det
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
        """``[f, f, cx, cy]``: the camera the coefficients refer to (for :func:`undistort`)."""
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
    xy, ok = undistort_normalized(_pixels_to_normalized(L.P, K, "lines"), d)
    Q = np.stack([K[0] * xy[:, 0] + K[2], K[1] * xy[:, 1] + K[3]], -1)
    n, mu = L.normals(Q)
    n = n * np.where(np.sum(n * L.nref, -1) < 0, -1.0, 1.0)[:, None]
    ns = n[L.seg]
    r = np.sum((Q - mu[L.seg]) * ns, -1)
    if image_space:
        r = r / _stretch(distortion_jacobian(xy, d), K, ns)
    return r, ok


def line_residuals(lines: Sequence[np.ndarray], K: object, coeffs: object, *, image_space: bool = True
                   ) -> list[np.ndarray]:
    """Per line, the signed distances (px) of its undistorted points to their total-least-squares line.

    With ``image_space`` the distances are divided by :func:`undistortion_stretch` (residuals in the measured
    image, module doc). The sign follows the normal of the line through the measured points, so the
    residuals are smooth functions of the coefficients.
    """
    L = _Lines(_check_lines(lines))
    r, _ = _residuals(L, _one_camera(K), as_coefficients(coeffs), image_space)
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
    (MINPACK's Levenberg-Marquardt, ``method="lm"``: fewer evaluations than ``"trf"`` on these small problems)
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
    all_lines = _Lines(L)
    counts = np.bincount(all_lines.seg, minlength=all_lines.m).astype(float)
    stacks[tuple(use)] = all_lines
    rejected: list[tuple[int, str]] = []
    for attempt in range(2):
        p = np.zeros(npar)
        stages = [[0]] + ([[0, n_coeffs, n_coeffs + 1]] if fit_centre else []) + ([list(range(npar))] if npar > 1 else [])
        for free in stages[:-1] if stages[-1] == list(range(npar)) else stages:
            def sub(q, free=free, p=p):
                full = p.copy()
                full[free] = q
                return fun(full, use)

            p[free] = least_squares(sub, p[free], method="lm", x_scale="jac").x
        res = least_squares(fun, p, args=(use,), method="lm", x_scale="jac")  # the last stage: all unknowns
        K, d = unpack(res.x)
        r_all = _residuals(all_lines, K, d)[0]
        rms_l = np.sqrt(np.bincount(all_lines.seg, r_all * r_all, all_lines.m) / counts)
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
    b_all = _residuals(all_lines, np.array([f, f, c0[0], c0[1]]), np.zeros(5), image_space=False)[0]
    used_pt = np.isin(all_lines.seg, use)
    return PlumbLineResult(
        k=np.array([d[0], d[1]]), centre=K[2:].copy(), f=float(f),
        rms_before=float(np.sqrt(np.mean(b_all[used_pt] ** 2))),
        rms_after=float(np.sqrt(np.mean(r_all[used_pt] ** 2))),
        line_rms_before=np.sqrt(np.bincount(all_lines.seg, b_all * b_all, all_lines.m) / counts), line_rms=rms_l,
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
    kt = _one_camera(K_to)
    p = np.asarray(uv, dtype=float).reshape(-1, 2)
    q = undistort(p, K_from, coeffs_from, check=False)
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


def _one_camera(K: object) -> np.ndarray:
    k = as_k(K, "K")
    if k.shape != (4,):
        raise InputError(f"K: expected one camera [kx, ky, u0, v0], got shape {list(k.shape)}")
    return k
