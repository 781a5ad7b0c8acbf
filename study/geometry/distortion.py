"""OpenCV's lens-distortion model (radial k1, k2, k3 and tangential p1, p2) on image points (beyond the paper).

The paper's camera model (1) is distortion-free: ``u = kx x + u0, v = ky y + v0`` with the normalized
coordinates ``x = x_c / z_c, y = y_c / z_c``. OpenCV's model (``cv2.projectPoints``) inserts, between the
normalized and the pixel coordinates,

    r^2 = x^2 + y^2,   c = 1 + k1 r^2 + k2 r^4 + k3 r^6,
    x_d = x c + 2 p1 x y + p2 (r^2 + 2 x^2),   y_d = y c + p1 (r^2 + 2 y^2) + 2 p2 x y,
    u = kx x_d + u0,   v = ky y_d + v0.

Coefficients are always given and returned in OpenCV's order ``[k1, k2, p1, p2, k3]`` (shorter inputs are
padded with zeros: ``[k1]``, ``[k1, k2]`` or four numbers; :func:`as_coefficients`). Every function
broadcasts over the points' leading dimensions; one set of coefficients per call.

Functions: :func:`distort_normalized` and its Jacobian :func:`distortion_jacobian` (normalized coordinates),
:func:`undistort_normalized` (their inverse, Newton's method), and the pixel versions :func:`distort` /
:func:`undistort` (through ``K``). :func:`undistort` inverts the map by Newton's method on the 2 x 2 Jacobian
(quadratic convergence; OpenCV's ``undistortPoints`` uses a fixed-point iteration that needs more steps for
strong distortion: its default 5 steps are off by more than 1e-3 px for a barrel lens with k1 = -0.3).
Points outside the region where the map is invertible (beyond the fold where the Jacobian's determinant
changes sign, e.g. far outside the image of a barrel lens) have no unique preimage; there the iteration
stops and :func:`undistort_normalized` flags them (``ok``), :func:`undistort` raises.

The maximum-likelihood refinement (:func:`study.geometry.refine.refine`, ``distortion=``) estimates k1 or
k1, k2 jointly with the intrinsics, from the corners and, better, from points along the straight sides.

References
----------
Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 1966 (the model);
Bradski, Kaehler, *Learning OpenCV*, O'Reilly, 2008, ch. 11 (OpenCV's form and order of the coefficients).
"""
from __future__ import annotations

import numpy as np

from study.errors import InputError
from study.geometry.camera import Intrinsics, as_k

__all__ = ["as_coefficients", "distort_normalized", "distortion_jacobian", "undistort_normalized",
           "distort", "undistort"]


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
        raise InputError(f"{name}: expected 1, 2, 4 or 5 finite numbers [k1, k2, p1, p2, k3], got {coeffs!r}")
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
    p = q.copy()
    if not np.any(d):
        return p, np.ones(q.shape[:-1], dtype=bool)
    for _ in range(iterations):
        e = distort_normalized(p, d) - q
        A = distortion_jacobian(p, d)
        det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
        good = det > 1e-12
        sdet = np.where(good, det, 1.0)
        dx = (A[..., 1, 1] * e[..., 0] - A[..., 0, 1] * e[..., 1]) / sdet
        dy = (A[..., 0, 0] * e[..., 1] - A[..., 1, 0] * e[..., 0]) / sdet
        step = np.where(good[..., None], np.stack([dx, dy], -1), 0.0)
        # limit a step to the point's own radius (+ a constant), so that no iterate escapes to infinity
        lim = 0.5 * (1.0 + np.linalg.norm(p, axis=-1))
        sn = np.linalg.norm(step, axis=-1)
        step = step * np.where(sn > lim, lim / np.where(sn > 0, sn, 1.0), 1.0)[..., None]
        p = p - step
        if np.all(good & (sn < tol * (1.0 + np.linalg.norm(p, axis=-1)))):
            break
    e = distort_normalized(p, d) - q
    A = distortion_jacobian(p, d)
    det = A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]
    ok = (det > 0) & (np.linalg.norm(e, axis=-1) < 1e3 * tol * (1.0 + np.linalg.norm(q, axis=-1)))
    return p, ok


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
    xd = distort_normalized(_pixels_to_normalized(uv, k, "uv"), coeffs)
    return np.stack([k[..., 0] * xd[..., 0] + k[..., 2], k[..., 1] * xd[..., 1] + k[..., 3]], -1)


def undistort(uv: np.ndarray, K: Intrinsics | np.ndarray, coeffs: object, iterations: int = 20) -> np.ndarray:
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

    Returns
    -------
    (..., 2) ndarray
        Equal to ``cv2.undistortPoints(uv, K, coeffs, P=K)`` run to convergence.

    Raises
    ------
    InputError
        A point beyond the fold of the distortion map (no unique undistorted point).
    """
    k = as_k(K)
    xy, ok = undistort_normalized(_pixels_to_normalized(uv, k, "uv"), coeffs, iterations)
    if not np.all(ok):
        raise InputError(f"uv: {int(np.sum(~ok))} point(s) lie beyond the fold of the distortion map "
                         "(no unique undistorted point)")
    return np.stack([k[..., 0] * xy[..., 0] + k[..., 2], k[..., 1] * xy[..., 1] + k[..., 3]], -1)
