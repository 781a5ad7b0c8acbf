"""Pose detection from parallel lines without point correspondences, Sec. IV of the paper.

Conventions (READING-NOTES): ``aRb`` maps vectors written in frame b into frame a; the columns of
``R_1w = [n o a]`` are the world axes written in camera 1; ``R_12 = R_1w R_2w^-1`` (Sec. IV-A) and (33)
uses it as ``1P_c2i = R_12 P_c2i``. Image points are pixels ``[u, v]``; ``K`` is a
:class:`study.geometry.camera.Intrinsics` or an array ``[kx, ky, u0, v0]`` (leading dimensions broadcast).

Every estimator is a pure numpy function of image coordinates, batched over leading dimensions, and
raises :class:`InputError` for malformed input or :class:`DegenerateGeometryError` (naming the offending
line and the reason) instead of returning NaN.
"""
from __future__ import annotations

import math
from typing import Literal

import numpy as np

from study.errors import DegenerateGeometryError, InputError
from study.geometry.camera import ArrayLike, Intrinsics, as_k, back_project
from study.geometry.so3 import check_rotation, cross, project as project_to_so3, skew

#: Below this ratio of singular values a group of image lines does not determine a direction.
RANK_TOL = 1e-9
#: Default smallest angle (degrees) between the two interpretation planes of a line (Sec. VII-B).
MIN_PLANE_ANGLE_DEG = 0.5

__all__ = [
    "MIN_PLANE_ANGLE_DEG", "rays", "direction_from_parallels",
    "rotation_from_parallels", "rotation_from_rectangle", "rectangle_lines", "relative_rotation",
    "interpretation_plane_normals", "interpretation_plane_angle_deg", "line_direction", "plane_normal",
    "plane_normal_from_points", "plane_fit", "cuboid_rotation",
]


# ----------------------------------------------------------------------------------------------- helpers
def _points(x: ArrayLike, name: str, tail: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of numbers") from None
    if a.ndim < len(tail) or a.shape[a.ndim - len(tail):] != tail:
        want = "[..., " + ", ".join(str(t) for t in tail) + "]"
        raise InputError(f"{name}: expected shape {want}, got {list(a.shape)}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: contains a non-finite number")
    return a


def _where(mask: np.ndarray) -> str:
    """``"[i, j]"``: the first True index of a batched mask, or ``""`` for a scalar mask."""
    mask = np.asarray(mask)
    if mask.ndim == 0:
        return ""
    idx = np.argwhere(mask)[0]
    return "[" + ", ".join(str(int(i)) for i in idx) + "]"


def rays(uv: ArrayLike, K: Intrinsics | ArrayLike) -> np.ndarray:
    """``P = M_in^-1 [u, v, 1]^T = [x_c/z_c, y_c/z_c, 1]``, eq. (30); ``(..., 2) -> (..., 3)``.

    ``K`` broadcasts against the leading dimensions of ``uv`` *without* its last point axis, i.e. a
    ``(B, 4)`` K goes with ``uv`` of shape ``(B, n, 2)``; pass ``(4,)`` for one camera.
    """
    k = as_k(K)
    q = np.asarray(uv, dtype=float)
    if k.ndim > 1:
        k = k[..., None, :]
    return back_project(q, k)


# ------------------------------------------------------------------------------------ Sec. IV-A, (27)-(29)
def _orient(direction: np.ndarray, P_i: np.ndarray, P_j: np.ndarray) -> np.ndarray:
    """Sign of a space direction ``d`` from the image order of its lines' points.

    A point ``X + s d`` of a line moves in the normalized image, at ``s = 0``, along
    ``(d_x - x' d_z, d_y - y' d_z) / z`` (differentiate model (1)); ``z > 0``. So ``d`` points from the
    first to the second point of each line when ``sum_k <(P_j - P_i)_xy, d_xy - P_i,xy d_z> > 0``.
    ``direction`` (..., 3), ``P_i, P_j`` (..., m, 3). Returns ``+-1`` (...,).
    """
    dxy = direction[..., None, :2] - P_i[..., :2] * direction[..., None, 2:3]
    s = np.einsum("...mi,...mi->...", P_j[..., :2] - P_i[..., :2], dxy)
    return np.where(s < 0, -1.0, 1.0)


def direction_from_parallels(lines: ArrayLike, K: Intrinsics | ArrayLike,
                             method: Literal["svd", "paper"] = "svd", name: str = "lines") -> np.ndarray:
    """Unit direction (camera frame) of a group of parallel space lines from their images, eqs. (27)-(29).

    ``lines`` (..., m, 2, 2): m >= 2 lines, each two image points ``[P_i, P_j]`` ordered so that the
    space direction runs from ``P_i`` to ``P_j``. Eq. (27) for each line k,

        n_x (y'_i - y'_j) + n_y (x'_j - x'_i) + n_z (x'_i y'_j - x'_j y'_i) = 0,

    is ``n . (P_i x P_j) = 0`` with ``P = [x', y', 1]`` of (30): n lies in every interpretation plane.

    ``method="svd"``: n is the right singular vector of the smallest singular value of the stacked rows
    ``P_i x P_j`` (all lines used; the homogeneous least-squares solution). ``method="paper"``: the
    normalized least squares (28)-(29): divide (27) by the component ``n_c`` chosen "according to the
    main direction of the lines in the image space" (``n_x`` when the image segments run mostly along
    u, ``n_y`` when along v), solve the remaining two unknowns by ``N = (M^T M)^-1 M^T L`` (the printed
    (29) drops the ``M^T``), and normalize ``[1, n'_., n'_.]``. Either way the sign makes n point from
    the first to the second point of each line (see :func:`_orient`).
    """
    L = _points(lines, name, (2, 2))
    if L.shape[-3] < 2:
        raise InputError(f"{name}: need at least two lines per group, got {L.shape[-3]}")
    if method not in ("svd", "paper"):
        raise InputError(f"method: expected 'svd' or 'paper', got {method!r}")
    k = as_k(K)
    if k.ndim > 1:
        k = k[..., None, None, :]
    P = back_project(L, k)                      # (..., m, 2, 3)
    P_i, P_j = P[..., 0, :], P[..., 1, :]
    rows = cross(P_i, P_j)                   # (..., m, 3): coefficients of (27)
    short = np.linalg.norm(rows, axis=-1) <= 1e-12 * np.linalg.norm(P_i, axis=-1) * np.linalg.norm(P_j, axis=-1)
    if np.any(short):
        raise DegenerateGeometryError(f"{name}{_where(short)}: the two points of the line coincide")
    _, s, Vt = np.linalg.svd(rows, full_matrices=True)   # full: m = 2 needs the 3rd row
    flat = s[..., 1] <= RANK_TOL * s[..., 0]
    if np.any(flat):
        raise DegenerateGeometryError(
            f"{name}{_where(flat)}: all lines of the group are one image "
            "line; their direction is undetermined")
    if method == "svd":
        n = Vt[..., -1, :]
    else:
        d = np.abs(P_j - P_i).sum(axis=-2)      # (..., 3): summed |dx'|, |dy'|
        c = np.where(d[..., 0] >= d[..., 1], 0, 1)
        others = np.where(c[..., None] == 0, np.array([1, 2]), np.array([0, 2]))
        # (28): M [n'_a, n'_b]^T = L with the chosen component moved to the right-hand side
        M = np.take_along_axis(rows, others[..., None, :], axis=-1)
        rhs = -np.take_along_axis(rows, c[..., None, None], axis=-1)[..., 0]
        MtM = np.einsum("...mi,...mj->...ij", M, M)
        cond = np.linalg.cond(MtM)
        bad = ~(cond < 1e12)
        if np.any(bad):
            raise DegenerateGeometryError(f"{name}{_where(bad)}: the normalized system "
                                          "(28) is singular (normalizing component is zero)")
        N = np.linalg.solve(MtM, np.einsum("...mi,...m->...i", M, rhs)[..., None])[..., 0]   # (29)
        n = np.empty(N.shape[:-1] + (3,))
        np.put_along_axis(n, c[..., None], 1.0, axis=-1)
        np.put_along_axis(n, others, N, axis=-1)
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    return n * _orient(n, P_i, P_j)[..., None]


def rotation_from_parallels(lines_x: ArrayLike, lines_y: ArrayLike, K: Intrinsics | ArrayLike,
                            method: Literal["svd", "paper"] = "svd") -> np.ndarray:
    """``R_cw = [n o a]`` of two perpendicular groups of parallels, Sec. IV-A, eqs. (27)-(29).

    Parameters
    ----------
    lines_x : (..., m, 2, 2) array
        Image point pairs on m >= 2 lines parallel to world X, each ordered so that the second point is further
        along +X (pixels).
    lines_y : (..., m', 2, 2) array
        Likewise for world Y (m' >= 2; m' may differ from m).
    K : Intrinsics or (..., 4) array
        The camera's ``[kx, ky, u0, v0]``.
    method : {"svd", "paper"}
        Null vector of the stacked (27) by SVD (all lines, homogeneous least squares), or the paper's
        normalized least squares (28)-(29) (:func:`direction_from_parallels`).

    Returns
    -------
    (..., 3, 3) array
        ``R_cw``: the columns are the world axes n, o and ``a = n x o`` written in the camera frame, projected
        onto SO(3) (n and o are not exactly orthogonal under noise).

    Raises
    ------
    DegenerateGeometryError
        A group whose lines are one image line, or two groups giving (nearly) parallel directions.

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. IV-A, eqs. (27)-(29).

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, rotation_from_parallels, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=1, seed=2)
    >>> P1, P2, P3, P4 = v.exact[0]                        # world +X runs P2->P1, P3->P4; +Y runs P4->P1, P3->P2
    >>> R = rotation_from_parallels([[P2, P1], [P3, P4]], [[P4, P1], [P3, P2]], v.camera)
    >>> bool(np.allclose(R, v.R[0]))
    True
    """
    n = direction_from_parallels(lines_x, K, method, "lines_x")
    o = direction_from_parallels(lines_y, K, method, "lines_y")
    a = cross(n, o)
    par = np.linalg.norm(a, axis=-1) < np.sin(np.radians(1.0))
    if np.any(par):
        raise DegenerateGeometryError(f"lines_x/lines_y{_where(par)}: the two groups give "
                                      "(nearly) parallel directions (< 1 deg); they must be perpendicular")
    return project_to_so3(np.stack([n, o, a], axis=-1))


def rectangle_lines(corners: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The +X lines (P2->P1, P3->P4) and +Y lines (P3->P2, P4->P1) of corners P1..P4 (..., 4, 2) (Fig. 1)."""
    c = _points(corners, "corners", (4, 2))
    P1, P2, P3, P4 = (c[..., i, :] for i in range(4))
    lx = np.stack([np.stack([P2, P1], -2), np.stack([P3, P4], -2)], -3)
    ly = np.stack([np.stack([P3, P2], -2), np.stack([P4, P1], -2)], -3)
    return lx, ly


def rotation_from_rectangle(corners: ArrayLike, K: Intrinsics | ArrayLike,
                            method: Literal["svd", "paper"] = "svd") -> np.ndarray:
    """``R_1w`` of a rectangle from its image corners P1..P4 (..., 4, 2), Sec. IV-A with Fig. 1 corners.

    P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0]: world +X runs P2->P1 and P3->P4, +Y runs P4->P1 and
    P3->P2. For corners from ``project_world(rectangle_corners(a, b), R, t, K)`` this returns ``R``.

    Parameters
    ----------
    corners : (..., 4, 2) array
        The rectangle's image corners P1..P4 of Fig. 1 (pixels).
    K : Intrinsics or (..., 4) array
        The camera's ``[kx, ky, u0, v0]``.
    method : {"svd", "paper"}
        As :func:`rotation_from_parallels`.

    Returns
    -------
    (..., 3, 3) array
        ``R_cw``: the columns are the rectangle's axes n, o, a in the camera frame.

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. IV-A, eqs. (27)-(29) with the rectangle of Fig. 1.

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, rotation_from_rectangle, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=3, seed=2)
    >>> bool(np.allclose(rotation_from_rectangle(v.exact, v.camera), v.R))
    True
    """
    lx, ly = rectangle_lines(corners)
    return rotation_from_parallels(lx, ly, K, method)


def relative_rotation(R_1w: ArrayLike, R_2w: ArrayLike) -> np.ndarray:
    """``1R2 = 1Rw (2Rw)^-1`` (Sec. IV-A), batched; inputs must be rotations.

    Parameters
    ----------
    R_1w, R_2w : (..., 3, 3) arrays
        The world axes written in cameras 1 and 2 (e.g. :func:`rotation_from_rectangle` of one rectangle in each).

    Returns
    -------
    (..., 3, 3) array
        ``R_12``, mapping camera-2 vectors into camera 1 (used as ``1P_c2i = R_12 P_c2i`` in (33)).

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. IV-A.

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, relative_rotation, rotation_from_rectangle, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=2, seed=2)   # one rectangle, two views
    >>> R1w, R2w = rotation_from_rectangle(v.exact, v.camera)
    >>> bool(np.allclose(relative_rotation(R1w, R2w), v.R[0] @ v.R[1].T))
    True
    """
    A = check_rotation(_points(R_1w, "R_1w", (3, 3)), "R_1w")
    B = check_rotation(_points(R_2w, "R_2w", (3, 3)), "R_2w")
    return A @ np.swapaxes(B, -1, -2)


# ------------------------------------------------------------------------------------ Sec. IV-B, (30)-(35)
def interpretation_plane_normals(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                                 K2: Intrinsics | ArrayLike, R_12: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Normals, in camera 1, of a line's two interpretation planes: (32) and (34).

    ``c1 = P_c11 x P_c12`` are the coefficients of (32); ``c2 = 1P_c21 x 1P_c22 = R_12 (P_c21 x P_c22)``
    those of (34), with ``1P_c2i = R_12 P_c2i`` of (33) (a rotation commutes with the cross product).
    ``points1``/``points2`` (..., 2, 2) are any two image points of the line in each camera.
    """
    p1 = _points(points1, "points1", (2, 2))
    p2 = _points(points2, "points2", (2, 2))
    R = _points(R_12, "R_12", (3, 3))
    P1 = rays(p1, K1)
    P2 = rays(p2, K2)
    c1 = cross(P1[..., 0, :], P1[..., 1, :])
    c2 = np.einsum("...ij,...j->...i", R, cross(P2[..., 0, :], P2[..., 1, :]))
    return c1, c2


def interpretation_plane_angle_deg(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                                   K2: Intrinsics | ArrayLike, R_12: ArrayLike) -> np.ndarray:
    """Angle in [0, 90] degrees between the two interpretation planes of each line, without raising.

    0 means (32) and (34) are linearly dependent (Sec. VII-B) and the line direction is undetermined.
    A line whose two points coincide in one image gives 0 too.
    """
    return _plane_angle_deg(*interpretation_plane_normals(points1, points2, K1, K2, R_12))


def _plane_angle_deg(c1: np.ndarray, c2: np.ndarray) -> np.ndarray:
    """Angle in [0, 90] degrees between planes of normals ``c1``, ``c2`` (0 where a normal vanishes)."""
    n1 = np.linalg.norm(c1, axis=-1)
    n2 = np.linalg.norm(c2, axis=-1)
    s = np.linalg.norm(cross(c1, c2), axis=-1)
    c = np.abs(np.einsum("...i,...i->...", c1, c2))
    ang = np.degrees(np.arctan2(s, c))
    return np.where((n1 > 0) & (n2 > 0), ang, 0.0)


def line_direction(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                   K2: Intrinsics | ArrayLike, R_12: ArrayLike,
                   min_plane_angle_deg: float = MIN_PLANE_ANGLE_DEG) -> np.ndarray:
    """Direction ``1L_p12`` of a space line in camera 1 from two cameras, eqs. (30)-(35), batched.

    Parameters
    ----------
    points1 : (..., 2, 2) array
        Any two image points ``[P11, P12]`` of the line in camera 1 (pixels).
    points2 : (..., 2, 2) array
        Any two of its points in camera 2: no point correspondence with camera 1's is needed.
    K1, K2 : Intrinsics or (..., 4) arrays
        The two cameras' intrinsics.
    R_12 : (..., 3, 3) array
        ``1R2``, e.g. :func:`relative_rotation` of one rectangle seen by both cameras.
    min_plane_angle_deg : float
        Smallest accepted angle between the line's two interpretation planes (Sec. VII-B).

    Returns
    -------
    (..., 3) array
        Unit ``1L_p12``, oriented from the camera-1 point P11 to P12. It satisfies (32) ``c1 . L = 0`` and (34)
        ``c2 . L = 0`` (:func:`interpretation_plane_normals`), so it is ``c1 x c2`` up to scale;
        ``2L_p12 = R_12^T 1L_p12`` is (35). Dividing by ``L_z`` gives the paper's (48)-(49), which this form does
        not need (``L_z`` may be 0).

    Raises
    ------
    DegenerateGeometryError
        Naming the line and the plane angle when the two interpretation planes are within
        ``min_plane_angle_deg`` (the correlated (32) and (34) of Sec. VII-B), or when a line's two points coincide.

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. IV-B, eqs. (30)-(35).

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, line_direction, relative_rotation, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=2, seed=1)   # two cameras, one rectangle
    >>> side1, side2 = v.exact[0][[1, 0]], v.exact[1][[1, 0]]     # its side P2 -> P1 (world +X) in each image
    >>> d = line_direction(side1, side2, v.camera, v.camera, relative_rotation(v.R[0], v.R[1]))
    >>> bool(np.allclose(d, v.R[0][:, 0]))                        # world X in camera 1
    True
    """
    if not (np.isfinite(min_plane_angle_deg) and 0 <= min_plane_angle_deg < 90):
        raise InputError(f"min_plane_angle_deg: expected a number in [0, 90), got {min_plane_angle_deg!r}")
    p1 = _points(points1, "points1", (2, 2))
    c1, c2 = interpretation_plane_normals(points1, points2, K1, K2, R_12)
    for c, nm in ((c1, "points1"), (c2, "points2")):
        z = np.linalg.norm(c, axis=-1) <= 1e-12
        if np.any(z):
            raise DegenerateGeometryError(f"{nm}{_where(z)}: the two points of the line coincide")
    ang = _plane_angle_deg(c1, c2)
    bad = ~(ang > min_plane_angle_deg)
    if np.any(bad):
        i = np.argwhere(bad)[0] if bad.ndim else ()
        where = ("line " + ",".join(str(int(j)) for j in i) + ": ") if bad.ndim else ""
        raise DegenerateGeometryError(
            f"{where}the two interpretation planes are {float(ang[tuple(i)]):.3g} deg apart "
            f"(min {min_plane_angle_deg:g}): (32) and (34) are linearly dependent, direction undetermined")
    L = cross(c1, c2)
    L = L / np.linalg.norm(L, axis=-1, keepdims=True)
    P1 = rays(p1, K1)
    return L * _orient(L, P1[..., 0:1, :], P1[..., 1:2, :])[..., None]


# --------------------------------------------------------------------------------------- Sec. IV-B2
def plane_normal(directions: ArrayLike) -> np.ndarray:
    """Unit normal of a plane from k >= 2 in-plane directions, Sec. IV-B2.

    Parameters
    ----------
    directions : (k, 3) array
        In-plane directions (e.g. :func:`line_direction` of lines of the plane), k >= 2.

    Returns
    -------
    (3,) array
        The unit normal, with the sign of ``d1 x d2`` (the first two directions): ``(d1 x d2)/|d1 x d2|`` for
        k = 2, the least-squares normal (right singular vector of the smallest singular value of the stacked unit
        directions) for k > 2.

    Raises
    ------
    DegenerateGeometryError
        All directions (nearly) parallel: no plane defined.

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. IV-B2.

    Examples
    --------
    >>> from study import plane_normal
    >>> plane_normal([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]).tolist()
    [0.0, 0.0, 1.0]
    """
    d = _points(directions, "directions", (3,))
    if d.ndim != 2 or d.shape[0] < 2:
        raise InputError(f"directions: expected shape [k >= 2, 3], got {list(d.shape)}")
    nrm = np.linalg.norm(d, axis=-1)
    if np.any(nrm <= 0):
        raise InputError(f"directions[{int(np.argmin(nrm))}]: zero vector")
    u = d / nrm[:, None]
    ref = cross(u[0], u[1])
    _, s, Vt = np.linalg.svd(u)
    if s[1] < np.sin(np.radians(0.1)):
        raise DegenerateGeometryError("directions: all (nearly) parallel (< 0.1 deg); no plane defined")
    n = ref / np.linalg.norm(ref) if d.shape[0] == 2 else Vt[-1]
    if np.linalg.norm(ref) > 1e-12 and n @ ref < 0:
        n = -n
    elif np.linalg.norm(ref) <= 1e-12:  # d1 || d2: orient with the first non-parallel pair
        j = int(np.argmax(np.linalg.norm(cross(u[0], u), axis=-1)))
        if n @ cross(u[0], u[j]) < 0:
            n = -n
    return n


def _segment_rows(p1: np.ndarray, p2: np.ndarray, K1, K2, R_12: np.ndarray) -> np.ndarray:
    """``x = c1 x c2`` (..., 3) of segments ``p1``, ``p2`` (..., 2, 2): the unnormalized direction of (30)-(35)."""
    c1, c2 = interpretation_plane_normals(p1, p2, K1, K2, R_12)
    return cross(c1, c2)


def _segment_row_covariances(p1: np.ndarray, p2: np.ndarray, K1, K2, R_12: np.ndarray,
                             noise_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Covariance (m, 3, 3) and first-order derivative ``A`` (m, 8, 3) (pixels ``u11 v11 u12 v12 u21 v21 u22 v22``)
    of ``x = c1 x c2`` of segments (m, 2, 2) for i.i.d. pixel noise ``noise_px``, to second order: ``noise_px^2 A
    A^T`` (A = dx / d pixels, by central differences: x is a polynomial of degree 2 in each camera's pixels, so the
    differences are exact for the first order) plus the ``noise_px^4`` variance of the products of first-order terms
    (``dc1 x dc2`` and the two ``dP x dP`` of each camera; zero mean, uncorrelated with the first order). The
    second-order part keeps the weight of a segment whose interpretation planes nearly coincide (``|x|`` of the
    order of its noise) honest."""
    m = len(p1)
    h = 1.0
    base = np.concatenate([p1, p2], -2).reshape(m, 8)
    eye = np.eye(8)
    x8 = np.concatenate([base[:, None] + h * eye, base[:, None] - h * eye], 1)  # (m, 16, 8)
    X = _segment_rows(x8[..., :4].reshape(m, 16, 2, 2), x8[..., 4:].reshape(m, 16, 2, 2), K1, K2, R_12)
    A = (X[:, :8] - X[:, 8:]) / (2 * h)  # (m, 8, 3)
    cov = noise_px ** 2 * np.einsum("mki,mkj->mij", A, A)
    k1, k2 = as_k(K1), as_k(K2)
    S1 = noise_px ** 2 * np.diag([1.0 / k1[0] ** 2, 1.0 / k1[1] ** 2, 0.0])  # covariance of a camera-1 ray's noise
    R = np.asarray(R_12, dtype=float)
    S2 = noise_px ** 2 * R @ np.diag([1.0 / k2[0] ** 2, 1.0 / k2[1] ** 2, 0.0]) @ R.T  # camera 2, in camera 1

    def cross_moment(Sa: np.ndarray, Sb: np.ndarray) -> np.ndarray:
        """``E[(a x b)(a x b)^T]`` for independent zero-mean a, b of covariances Sa, Sb (..., 3, 3)."""
        E = np.eye(3)
        out = 0.0
        for i in range(3):
            for j in range(3):
                out = out + Sb[..., i, j][..., None, None] * (skew(E[i]) @ Sa @ skew(E[j]).T)
        return out

    c1, c2 = interpretation_plane_normals(p1, p2, K1, K2, R_12)
    P1 = rays(p1, K1)
    P2 = np.einsum("ij,...j->...i", R, rays(p2, K2))
    Sc1 = _cross_cov(P1[:, 0], P1[:, 1], S1)
    Sc2 = _cross_cov(P2[:, 0], P2[:, 1], S2)
    second = cross_moment(Sc1, Sc2)
    second = second + np.einsum("mij,jk,mlk->mil", skew(c2), cross_moment(S1, S1), skew(c2))
    second = second + np.einsum("mij,jk,mlk->mil", skew(c1), cross_moment(S2, S2), skew(c1))
    return cov + second, A


def _cross_cov(Pa: np.ndarray, Pb: np.ndarray, S: np.ndarray) -> np.ndarray:
    """First-order covariance (m, 3, 3) of ``c = Pa x Pb`` when each ray carries independent noise ``S``:
    ``dc = dPa x Pb + Pa x dPb`` = ``-[Pb]x dPa + [Pa]x dPb``."""
    sb, sa = skew(Pb), skew(Pa)
    return np.einsum("mij,jk,mlk->mil", sb, S, sb) + np.einsum("mij,jk,mlk->mil", sa, S, sa)


def plane_normal_from_points(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                             K2: Intrinsics | ArrayLike, R_12: ArrayLike,
                             min_plane_angle_deg: float = MIN_PLANE_ANGLE_DEG, noise_px: float = 0.5,
                             use: ArrayLike | None = None) -> np.ndarray:
    """Normal (camera 1) of a plane through k >= 3 image points seen by both cameras, Sec. IV-B2.

    Parameters
    ----------
    points1, points2 : (k, 2) arrays
        The same k points in each image (pixels).
    K1, K2, R_12
        As :func:`line_direction`.
    min_plane_angle_deg : float
        A segment whose interpretation planes are within this angle is refused, as in :func:`line_direction`.
    noise_px : float
        The point noise (px) behind the weights (only the ratio of the first to the second order depends on it).
    use : sequence of int, optional
        The points i >= 1 whose segment P0->Pi is used (default: all); the others are left out (e.g. a degenerate
        segment, :func:`study.geometry.assessed.assess_plane_pose`).

    Returns
    -------
    (3,) array
        The unit normal, with the sign of ``(P0->Pa) x (P0->Pb)`` of the first two used segments a < b.

    Notes
    -----
    The segments P0->Pi lie in the plane; each one's direction is ``x_i = c1 x c2`` up to scale ((30)-(35),
    :func:`line_direction`), so the normal satisfies ``n . x_i = 0``. Normalizing each ``x_i`` first (the unit
    directions of :func:`plane_normal`) divides by ``|x_i|``, which is itself uncertain when a segment's two
    interpretation planes nearly coincide (a short baseline): a few wild directions then turn the plane (45 deg off
    with a first-order bound of 3 deg). Here the rows ``x_i`` are kept unnormalized and weighted by the variance of
    ``n . x_i`` (first and second order, :func:`_segment_row_covariances`): ``min_n sum (n . x_i)^2 / (n^T S_i n)``
    by reweighted generalized eigen-solutions ``M n = l N n``, ``M = sum w_i x_i x_i^T``, ``N = sum w_i S_i``,
    ``w_i = 1 / (n^T S_i n)`` (the fundamental numerical scheme of Chojnacki et al., 2000). Dividing by ``N`` removes
    the bias ``E[x x^T] = x0 x0^T + S`` that a plain eigenvector of ``M`` has when the rows are noisy. A segment whose
    direction the noise does not determine then carries little weight instead of turning the answer.
    """
    return plane_fit(points1, points2, K1, K2, R_12, min_plane_angle_deg, noise_px, use)[0]


def _generalized_min(M: np.ndarray, N: np.ndarray) -> np.ndarray:
    """Unit ``n`` minimizing ``n^T M n / n^T N n`` (M, N symmetric 3x3, N positive definite): the generalized
    eigenvector of the smallest eigenvalue of ``M n = l N n``, by the Cholesky factor of N."""
    Lc = np.linalg.cholesky(N + 1e-300 * np.eye(3))
    Li = np.linalg.inv(Lc)
    y = np.linalg.eigh(Li @ M @ Li.T)[1][:, 0]
    n = Li.T @ y
    return n / np.linalg.norm(n)


def plane_fit(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike, K2: Intrinsics | ArrayLike,
              R_12: ArrayLike, min_plane_angle_deg: float = MIN_PLANE_ANGLE_DEG, noise_px: float = 0.5,
              use: ArrayLike | None = None) -> tuple[np.ndarray, ...]:
    """:func:`plane_normal_from_points` with its internals: ``(n, idx, w, x, A, S)``: the normal, the used points i,
    the final weights (m,), the rows ``x_i = c1 x c2`` (m, 3), their derivatives ``A`` (m, 8, 3) with respect to
    ``(u0, v0, ui, vi)`` in camera 1 then camera 2, and their covariances ``S`` (m, 3, 3) (for the first-order
    uncertainty)."""
    p1 = _points(points1, "points1", (2,))
    p2 = _points(points2, "points2", (2,))
    if p1.ndim != 2 or p1.shape[0] < 3 or p1.shape != p2.shape:
        raise InputError(f"points1/points2: expected two arrays of shape [k >= 3, 2], got {list(p1.shape)}, "
                         f"{list(p2.shape)}")
    idx = np.arange(1, len(p1)) if use is None else np.asarray(use, dtype=int)
    if idx.ndim != 1 or len(idx) < 2 or np.any(idx < 1) or np.any(idx >= len(p1)) or len(set(idx.tolist())) != len(idx):
        raise InputError("use: expected at least two distinct point indices in 1 .. k-1")
    seg1 = np.stack([np.broadcast_to(p1[0], (len(idx), 2)), p1[idx]], axis=-2)
    seg2 = np.stack([np.broadcast_to(p2[0], (len(idx), 2)), p2[idx]], axis=-2)
    d = line_direction(seg1, seg2, K1, K2, R_12, min_plane_angle_deg)  # raises for a degenerate segment
    x = _segment_rows(seg1, seg2, K1, K2, R_12)
    S, A = _segment_row_covariances(seg1, seg2, K1, K2, R_12, max(float(noise_px), 1e-6))
    if np.linalg.matrix_rank(d, tol=math.sin(math.radians(0.1))) < 2:
        raise DegenerateGeometryError("points: all segments P0->Pi are (nearly) parallel (< 0.1 deg); no plane defined")
    w = 1.0 / np.einsum("mii->m", S)
    n = None
    for _ in range(10):
        n_new = _generalized_min(np.einsum("m,mi,mj->ij", w, x, x), np.einsum("m,mij->ij", w, S))
        if n is not None and abs(float(n_new @ n)) > 1 - 1e-14:
            n = n_new
            break
        n = n_new
        w = 1.0 / np.maximum(np.einsum("i,mij,j->m", n, S, n), 1e-300)
    # the sign from camera 1's image alone: for plane points X0, Xa, Xb, ((Xa - X0) x (Xb - X0)) . X0 =
    # det[X0, Xa, Xb] = z0 za zb det[P0, Pa, Pb] (rays P of (30), z > 0), and n . X0 has the sign of n . P0; so n has
    # the sign of (P0->Pa) x (P0->Pb) when sign(n . P0) = sign(det[P0, Pa, Pb]). (The measured directions' cross
    # product flips with them when the segments are poorly determined.)
    P = rays(np.stack([p1[0], p1[idx[0]], p1[idx[1]]]), K1)
    det = float(np.linalg.det(P))
    side = float(n @ P[0]) / float(np.linalg.norm(P[0]))
    if abs(det) > 1e-9 * float(np.prod(np.linalg.norm(P, axis=-1))) and abs(side) > 1e-3:
        return (-n if side * det < 0 else n), idx, w, x, A, S
    ref = cross(d[0], d[1])  # the plane seen edge-on, or P0, Pa, Pb on one image line: the measured directions
    if np.linalg.norm(ref) <= 1e-9:  # the first two segments parallel: the first non-parallel pair
        j = int(np.argmax(np.linalg.norm(cross(d[0], d), axis=-1)))
        ref = cross(d[0], d[j])
    return (-n if n @ ref < 0 else n), idx, w, x, A, S


def cuboid_rotation(d1: ArrayLike, d2: ArrayLike, d3: ArrayLike) -> np.ndarray:
    """Rotation ``[x y z]`` of a cuboid from its three edge directions (camera frame), Sec. IV-B2.

    Parameters
    ----------
    d1, d2, d3 : (..., 3) arrays
        The directions of three edges along the cuboid's x, y and z axes (e.g. :func:`line_direction` of its
        edges), forming a right-handed set.

    Returns
    -------
    (..., 3, 3) array
        ``[d1 d2 d3]`` (unit columns) projected onto SO(3), which orthogonalizes the measured edges symmetrically.

    Raises
    ------
    InputError
        A zero edge, or a left-handed set (flipping an edge silently would hide a sign error).
    DegenerateGeometryError
        (Nearly) coplanar edges.

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. IV-B2.

    Examples
    --------
    >>> import numpy as np
    >>> from study import cuboid_rotation
    >>> R = cuboid_rotation([0.8, 0.0, 0.6], [0.0, 1.0, 0.0], [-0.6, 0.01, 0.8])   # measured, not quite orthogonal
    >>> bool(np.allclose(R.T @ R, np.eye(3))), round(float(np.linalg.det(R)), 12)
    (True, 1.0)
    """
    D = np.stack([_points(d, f"d{i + 1}", (3,)) for i, d in enumerate((d1, d2, d3))], axis=-1)
    nrm = np.linalg.norm(D, axis=-2)
    if np.any(nrm <= 0):
        raise InputError("cuboid_rotation: an edge direction is the zero vector")
    D = D / nrm[..., None, :]
    det = np.linalg.det(D)
    if np.any(np.abs(det) < 0.1):
        raise DegenerateGeometryError(f"cuboid_rotation: the edges are (nearly) coplanar (det {float(np.min(np.abs(det))):.3g})")
    if np.any(det < 0):
        raise InputError("cuboid_rotation: d1, d2, d3 are left-handed; reverse one of them")
    return project_to_so3(D)
