"""Vanishing points of groups of many parallel lines, the rectangle they imply, and a robust screen of views.

The paper's closed forms (12)-(21) take, per view, the four corners of one rectangle: two lines per group of
parallels. A chessboard gives many lines per group (its rows and columns), a photographed sheet gives many
points per side. This module brings them to the closed forms without changing them:

* :func:`vanishing_point`: the maximum-likelihood vanishing point of a group of >= 2 lines, each given by
  points measured on it (i.i.d. isotropic noise): it minimizes the sum over lines of the squared distances
  of their points to the best line *through the point*. For a given point ``v`` each line's best fit through
  it is closed form (a 2x2 generalized eigenproblem); ``v`` itself is found by Gauss-Newton in 2 parameters
  on the sphere (variable projection), from the algebraic estimate (the null vector of the stacked free
  total-least-squares lines).
* :func:`quad_from_groups`: the four intersections of the outermost lines constrained through the two
  least-squares vanishing points. Its vanishing points (20) are exactly the least-squares ones, so
  :func:`study.geometry.calibration.calibrate` on these quadrilaterals uses every line of every group: (12)-(21)
  with more than two lines per group.
* :func:`orthogonality_deg` and :func:`screen_views`: the angle between the back-projected vanishing directions
  of a view (90 deg for the true camera, which is what (15) expresses) and a leave-one-out screen that rejects
  views disagreeing with the rest (a covered corner, a bent sheet, a false detection), with a reason.
* :func:`fit_line`, :func:`fit_line_robust`, :func:`intersect_lines`: the total-least-squares line helpers
  the detectors share. Lines are ``[nx, ny, c]`` with ``nx u + ny v = c`` and a unit normal.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from study.errors import DegenerateGeometryError, InputError, StudyError
from study.geometry.calibration import calibrate


# ---------------------------------------------------------------------------------------------- lines
def fit_line(points: np.ndarray) -> np.ndarray:
    """Total-least-squares line ``[nx, ny, c]`` (unit normal) through points (n >= 2, 2)."""
    p = np.asarray(points, dtype=float)
    m = p.mean(axis=0)
    n = np.linalg.svd(p - m, full_matrices=False)[2][1]
    return np.array([n[0], n[1], n @ m])


def fit_line_robust(points: np.ndarray, rounds: int = 2, floor_px: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Total-least-squares line with ``rounds`` of 3-MAD outlier rejection (never tighter than ``floor_px``).

    Returns ``(line, keep)`` with ``keep`` (n,) the inlier mask."""
    p = np.asarray(points, dtype=float)
    keep = np.ones(len(p), bool)
    for _ in range(rounds):
        ln = fit_line(p[keep])
        r = p @ ln[:2] - ln[2]
        med = np.median(r[keep])
        mad = 1.4826 * np.median(np.abs(r[keep] - med))
        new = np.abs(r - med) <= max(3.0 * mad, floor_px)
        if new.sum() < 4 or np.array_equal(new, keep):
            break
        keep = new
    return fit_line(p[keep]), keep


def intersect_lines(l1: np.ndarray, l2: np.ndarray) -> np.ndarray:
    """Intersection ``[u, v]`` of two lines ``[nx, ny, c]``; :class:`DegenerateGeometryError` when parallel."""
    A = np.array([l1[:2], l2[:2]], dtype=float)
    if abs(np.linalg.det(A)) < 1e-12:
        raise DegenerateGeometryError("two lines are parallel in the image: no intersection")
    return np.linalg.solve(A, np.array([l1[2], l2[2]], dtype=float))


# ----------------------------------------------------------------------------------- vanishing points
@dataclass
class VanishingPoint:
    """A group's least-squares vanishing point.

    ``v`` (3,): homogeneous unit vector (pixels); ``lines`` (m, 3): every line of the group fitted through it
    (``[nx, ny, c]``, unit normal, in the group's order); ``rms``: RMS point-to-line distance (px) of the used
    lines with the constraint, ``rms_free`` without it; ``n_points``: points of the used lines.
    """

    v: np.ndarray
    lines: np.ndarray
    rms: float
    rms_free: float
    n_points: int

    @property
    def point(self) -> np.ndarray:
        """``[u, v]`` of the vanishing point; :class:`DegenerateGeometryError` when it is at infinity."""
        if abs(self.v[2]) < 1e-15 * np.linalg.norm(self.v):
            raise DegenerateGeometryError("vanishing point at infinity (lines parallel in the image)")
        return self.v[:2] / self.v[2]


def _complement(v: np.ndarray) -> np.ndarray:
    """Orthonormal basis (3, 2) of the plane orthogonal to the unit vector ``v``."""
    return np.linalg.svd(v[None, :])[2][1:].T


def _lines_through(S: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Best lines (m, 3) through ``v`` for the scatter matrices ``S`` (m, 3, 3) of homogeneous points.

    With ``B`` an orthonormal basis of ``v``'s complement, a line through ``v`` is ``l = B alpha``, its sum of
    squared point distances the Rayleigh quotient ``alpha^T A alpha / alpha^T C alpha`` (``A = B^T S B``,
    ``C = B^T diag(1, 1, 0) B``). Its minimum ``lam`` is the smaller root of ``det(A - lam C) = 0``, taken in
    the stable form ``2 det(A) / (b + sqrt(b^2 - 4 det(A) det(C)))`` (valid also for a point at infinity,
    ``det(C) -> 0``); ``alpha`` is the null vector of ``A - lam C``.
    """
    B = _complement(v)
    C = B.T @ np.diag([1.0, 1.0, 0.0]) @ B
    A = np.einsum("ki,mkl,lj->mij", B, S, B)
    detA = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] ** 2
    detC = C[0, 0] * C[1, 1] - C[0, 1] ** 2
    b = A[:, 0, 0] * C[1, 1] + A[:, 1, 1] * C[0, 0] - 2 * A[:, 0, 1] * C[0, 1]
    lam = 2 * np.maximum(detA, 0.0) / np.maximum(b + np.sqrt(np.maximum(b * b - 4 * detA * detC, 0.0)), 1e-300)
    M = A - lam[:, None, None] * C
    a1 = np.stack([-M[:, 0, 1], M[:, 0, 0]], -1)
    a2 = np.stack([M[:, 1, 1], -M[:, 1, 0]], -1)
    alpha = np.where((np.linalg.norm(a1, axis=1) >= np.linalg.norm(a2, axis=1))[:, None], a1, a2)
    alpha /= np.maximum(np.linalg.norm(alpha, axis=1, keepdims=True), 1e-300)
    return alpha @ B.T


def vanishing_point(lines: Sequence[object], use: Sequence[bool] | None = None, name: str = "lines") -> VanishingPoint:
    """Maximum-likelihood vanishing point of a group of lines given by measured points (module doc).

    Parameters
    ----------
    lines : sequence of (n_i, 2) arrays
        Points measured on each line of the group (n_i >= 2), pixels.
    use : (m,) bool, optional
        Only these lines determine the point (e.g. a chessboard row found not straight is left out); every
        line, used or not, is then fitted through it (``lines`` of the result).
    name : str
        Names the input in error messages.

    Returns
    -------
    VanishingPoint

    Raises
    ------
    InputError
        Fewer than two used lines, or malformed points.
    DegenerateGeometryError
        All used lines are the same image line.
    """
    L_all = [np.asarray(p, dtype=float) for p in lines]
    for i, p in enumerate(L_all):
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2 or not np.all(np.isfinite(p)):
            raise InputError(f"{name}[{i}]: expected finite points (n >= 2, 2)")
    use_m = np.ones(len(L_all), bool) if use is None else np.asarray(use, dtype=bool)
    if use_m.shape != (len(L_all),):
        raise InputError(f"{name}: 'use' must hold one flag per line ({len(L_all)}), got {use_m.shape}")
    L = [p for p, u in zip(L_all, use_m) if u]
    if len(L) < 2:
        raise InputError(f"{name}: a vanishing point needs at least two lines, got {len(L)}")
    allp = np.concatenate(L)
    c = allp.mean(axis=0)
    s = float(np.sqrt(np.mean(np.sum((allp - c) ** 2, axis=1)))) or 1.0
    ph = [np.c_[(p - c) / s, np.ones(len(p))] for p in L]  # centred and scaled homogeneous points
    S = np.array([q.T @ q for q in ph])
    free = np.array([fit_line(q[:, :2]) for q in ph])
    free[:, 2] *= -1.0  # [nx, ny, -c]: homogeneous line l . [q, 1] = 0
    rss_free = sum(float(np.sum((q @ ln) ** 2)) for q, ln in zip(ph, free))
    _, sv, vt = np.linalg.svd(free)
    if sv[1] <= 1e-12 * sv[0]:
        raise DegenerateGeometryError(f"{name}: all lines are the same image line; no vanishing point")
    v0 = vt[-1]
    B0 = _complement(v0)
    ref = free[:, :2]

    def lines_at(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = v0 + B0 @ th
        v = v / np.linalg.norm(v)
        ln = _lines_through(S, v)
        ln = ln / np.linalg.norm(ln[:, :2], axis=1, keepdims=True)
        return v, ln * np.where(np.sum(ln[:, :2] * ref, 1) < 0, -1.0, 1.0)[:, None]

    def fun(th: np.ndarray) -> np.ndarray:
        return np.concatenate([q @ ln for q, ln in zip(ph, lines_at(th)[1])])

    res = least_squares(fun, np.zeros(2), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    vn, _ = lines_at(res.x)
    r_opt = fun(res.x)  # explicit distances (the determinant form loses ~1e-7 relative)
    S_all = np.array([q.T @ q for q in (np.c_[(p - c) / s, np.ones(len(p))] for p in L_all)])
    ln_all = _lines_through(S_all, vn)
    T = np.array([[1 / s, 0, -c[0] / s], [0, 1 / s, -c[1] / s], [0, 0, 1.0]])  # q_h = T p_h
    v_px = np.linalg.solve(T, vn)
    lp = ln_all @ T  # l_px = T^T l_n
    lp = lp / np.linalg.norm(lp[:, :2], axis=1, keepdims=True)
    return VanishingPoint(v=v_px / np.linalg.norm(v_px), lines=np.c_[lp[:, 0], lp[:, 1], -lp[:, 2]],
                          rms=float(np.sqrt(np.mean(r_opt ** 2))) * s,
                          rms_free=float(np.sqrt(rss_free / len(allp))) * s, n_points=len(allp))


def quad_from_groups(lines_x: Sequence[object], lines_y: Sequence[object], use_x: Sequence[bool] | None = None,
                     use_y: Sequence[bool] | None = None) -> tuple[np.ndarray, VanishingPoint, VanishingPoint]:
    """Corners P1..P4 (4, 2) of the outermost lines of two groups constrained through their vanishing points.

    Parameters
    ----------
    lines_x : sequence of (n_i, 2) arrays
        Points on lines parallel to the world X axis, ordered by increasing world Y (a chessboard's rows; a
        rectangle's sides P1P2 and P4P3).
    lines_y : sequence of (n_j, 2) arrays
        Points on lines parallel to Y, ordered by increasing X (its columns; the sides P2P3 and P1P4).
    use_x, use_y : (m,) bool, optional
        Lines that determine each vanishing point (all lines are still fitted through it).

    Returns
    -------
    corners, vx, vy
        With ``x0, x1`` the first and last X lines and ``y0, y1`` the first and last Y lines, the corners are
        ``[x0^y1, x0^y0, x1^y0, x1^y1]``, or ``[x0^y0, x0^y1, x1^y1, x1^y0]`` if the former has positive signed
        area in (u, v): P1P2 and P4P3 lie on X lines (``vp_h`` of :func:`~study.geometry.calibration.view_terms`
        is ``vx``), P2P3 and P1P4 on Y lines, and the signed area is negative as Fig. 1 seen from the front
        requires. The vanishing points (20) of these corners are exactly ``vx`` and ``vy``.
    """
    vx = vanishing_point(lines_x, use_x, "lines_x")
    vy = vanishing_point(lines_y, use_y, "lines_y")
    x0, x1 = vx.lines[0], vx.lines[-1]
    y0, y1 = vy.lines[0], vy.lines[-1]
    c = np.array([intersect_lines(x0, y1), intersect_lines(x0, y0), intersect_lines(x1, y0), intersect_lines(x1, y1)])
    if np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1]) > 0:
        c = np.array([intersect_lines(x0, y0), intersect_lines(x0, y1), intersect_lines(x1, y1),
                      intersect_lines(x1, y0)])
    return c, vx, vy


# ------------------------------------------------------------------------------------ view screening
def orthogonality_deg(vx: np.ndarray, vy: np.ndarray, K: Sequence[float]) -> np.ndarray:
    """90 deg minus the angle between the back-projected directions ``K^-1 vx`` and ``K^-1 vy``.

    ``vx``, ``vy``: homogeneous vanishing points (..., 3) of two perpendicular groups; ``K`` = [kx, ky, u0,
    v0]. Zero for a rectangle seen by the camera K ((15) in angular form); positive when the directions are
    closer than 90 deg.
    """
    kx, ky, u0, v0 = (float(x) for x in K)
    Kinv = np.array([[1 / kx, 0, -u0 / kx], [0, 1 / ky, -v0 / ky], [0, 0, 1.0]])
    a = np.asarray(vx, dtype=float) @ Kinv.T
    b = np.asarray(vy, dtype=float) @ Kinv.T
    cos = np.abs(np.sum(a * b, -1)) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return 90.0 - np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))


@dataclass
class Screen:
    """Result of :func:`screen_views`: the kept view indices, ``(index, reason)`` of the rejected ones and the
    leave-one-out orthogonality residual (deg) of every view (at rejection for the rejected ones, NaN for views
    left out from the start)."""

    used: list[int]
    rejected: list[tuple[int, str]]
    residual_deg: np.ndarray


def screen_views(corners: np.ndarray, vx: np.ndarray, vy: np.ndarray, model: int = 4, *, principal_point=None,
                 abs_deg: float = 0.5, n_sigma: float = 4.0, min_views: int | None = None,
                 excluded: Sequence[tuple[int, str]] = ()) -> Screen:
    """Reject views that disagree with the rest, one at a time, worst first.

    Parameters
    ----------
    corners : (n, 4, 2)
        Each view's rectangle P1..P4 (e.g. :func:`quad_from_groups`).
    vx, vy : (n, 3)
        Each view's homogeneous vanishing points of the two groups.
    model : {1, 3, 4}
        The closed form used.
    principal_point : (2,), optional
        Model 1's known principal point (without it model 1 views are not screened).
    abs_deg, n_sigma : float
        A view is rejected when its residual exceeds ``max(abs_deg, n_sigma * s)`` (below).
    min_views : int, optional
        Never screen below this many views (default: the model's minimum + 2).
    excluded : sequence of (index, reason)
        Views left out from the start (e.g. a side found not straight); reported with the rejected ones.

    Returns
    -------
    Screen

    Notes
    -----
    For every kept view ``w`` the intrinsics ``K_-w`` are the closed form of the other kept views and the
    residuals :func:`orthogonality_deg` of all views are evaluated with them. The suspect is the view whose
    removal leaves the others most consistent (smallest sum of their squared residuals: a bad view pulls the
    intrinsics and with them everybody's residual); it is rejected when its own residual
    ``|e_w(K_-w)| > max(abs_deg, n_sigma * 1.4826 median_j |e_j(K_-w)|)``. Repeated until no view is rejected or
    ``min_views`` are left. A view's residual is measured with intrinsics it did not influence, so it cannot hide
    by pulling the solution toward itself.
    """
    c = np.asarray(corners, dtype=float)
    n = len(c)
    min_views = (model + 2) if min_views is None else min_views
    rejected = [(int(i), str(r)) for i, r in excluded]
    used = [i for i in range(n) if i not in {r[0] for r in rejected}]
    final = np.full(n, np.nan)
    while True:
        best = None
        loo = np.full(n, np.nan)
        for w in used:
            others = [j for j in used if j != w]
            try:
                K = calibrate(c[others], model, principal_point=principal_point).array
            except StudyError:
                continue
            e_w = float(orthogonality_deg(vx[w], vy[w], K))
            e_o = orthogonality_deg(vx[others], vy[others], K)
            loo[w] = e_w
            cost = float(np.sum(e_o ** 2))
            if best is None or cost < best[0]:
                best = (cost, w, e_w, 1.4826 * float(np.median(np.abs(e_o))))
        final[used] = loo[used]
        if best is None or len(used) <= min_views:
            break
        _, w, e_w, s = best
        thr = max(abs_deg, n_sigma * s)
        if abs(e_w) <= thr:
            break
        rejected.append((w, f"vanishing directions {90 - e_w:.2f} deg apart with the intrinsics of the other views "
                            f"(expected 90 +- {thr:.2f} deg): the view disagrees with the rest (covered corner, "
                            "bent sheet, false detection or wrong line grouping)"))
        used.remove(w)
    return Screen(used=used, rejected=rejected, residual_deg=final)
