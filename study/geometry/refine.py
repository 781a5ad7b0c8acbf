"""Maximum-likelihood refinement of the closed-form intrinsics, lens distortion, view screening, and the
Cramer-Rao bound (beyond the paper).

Measurement model
-----------------
The paper's (1)-(3) with OpenCV's lens distortion (:mod:`study.geometry.distortion`) between the normalized and the pixel
coordinates: a world point ``X = [x_w / a, y_w / a, 0]`` of the rectangle's plane (lengths in units of the
half-width ``a``; the rectangle's metric size is not known) is seen in view ``i`` at

    x_c = R_i X + t_i,  (x, y) = (x_c / z_c, y_c / z_c),  (x_d, y_d) = dist(x, y; k1, k2, p1, p2, k3),
    u = kx x_d + u0,  v = ky y_d + v0,

with the corners ``P1..P4 = [1, rho, 0], [-1, rho, 0], [-1, -rho, 0], [1, -rho, 0]`` (Fig. 1), ``rho = b / a``
one unknown shared by all views. Two kinds of observation, each with i.i.d. Gaussian image noise:

* corners: ``(u, v)`` of P1..P4 in every view, two residuals each;
* edge points (optional, plumb-line information): sub-pixel points on the imaged sides P1P2, P2P3, P3P4,
  P4P1 or on extra straight lines of the plane parallel to the X sides (``y_w = c``) or to the Y sides
  (``x_w = c``) at unknown offsets ``c`` (chessboard lines). The residual of an edge point ``e`` is its signed
  distance to the imaged (distorted) line, ``nu^T (pi(X(s*)) - e)`` with ``pi(X(s*))`` the curve point
  nearest to ``e`` and ``nu`` the curve's unit normal there. The position ``s*`` along the line is a
  nuisance value kept up to date by a Gauss-Newton step along the curve at every evaluation; because
  ``nu`` is orthogonal to the curve's tangent, the residual and its Jacobian do not depend on ``s*`` to
  first order, so it needs no column of its own (the ML estimate of the orthogonal-distance model).

Unknowns: the intrinsics of ``model`` (4: kx, ky, u0, v0; 3: k, u0, v0; 1: k with the principal point fixed),
``rho``, the distortion coefficients chosen (none, k1, or k1 and k2; the others fixed, zero by default),
one offset per extra line, and per view a rotation (updated as ``R <- cayley(w) R``, an exact rotation for any
``w`` that agrees with ``exp([w]x) R`` to second order) and ``t`` (units of ``a``).

Solver
------
Levenberg-Marquardt (Marquardt's diagonal scaling) on all unknowns jointly, with the analytic Jacobian

    d x_c / d w = -[R X]x,  d x_c / d t = I,  d x_c / d rho = R[:, 1] t_j (corner j),
    d (u, v) / d x_c = diag(kx, ky) A(x, y) [[1/z, 0, -x/z], [0, 1/z, -y/z]],  A = d(x_d, y_d)/d(x, y),

and the block structure: each view's 6 pose parameters touch only its own residuals, so the normal
equations ``[[D, B], [B^T, C]]`` (``D`` block-diagonal 6 x 6) are reduced by the Schur complement
``S = C - sum_i B_i^T D_i^-1 B_i`` to the few global unknowns; the pose steps follow by back-substitution.
Every operation is vectorized over views and over independent trials (:func:`refine_batch`).

Screening and error bars (:func:`refine`)
-----------------------------------------
Before the fit: views whose corners are no convex quadrilateral, whose extent ``sqrt(area)`` is below
``max(min_extent_px, 20 sigma)`` and exact or near-duplicate views (RMS corner difference below the
duplicate tolerance: the same pose twice adds no geometry, and counting it twice would shrink the error
bars by sqrt(2)) are rejected with a reason. After the fit, each view's residual is tested against the
others (deletion F test of its residual sum of squares on its own degrees of freedom against the other
views' pooled variance, Bonferroni level ``alpha / n``; relative, so that a misstated ``sigma_px`` cannot
reject good views: it gets a warning); when a view fails, or the fit runs off,
a robust fit (iteratively reweighted per view, Cauchy weights) from the start finds the views that
disagree, they are rejected and the fit repeated. Standard errors are ``sqrt(diag(s^2 S^-1))`` with ``s^2``
the residual variance (or ``sigma_px^2``); 95 % intervals use Student's t on the residual degrees of
freedom. Weakly determined parameters are named in ``warnings``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Hashable, Mapping, Sequence

import numpy as np
from scipy import special

from study.errors import DegenerateGeometryError, InputError
from study.geometry.calibration import MIN_VIEWS, CalibrationResult, calibrate, check_corners, check_model
from study.geometry.camera import Intrinsics, as_k
from study.geometry.distortion import as_coefficients, undistort_normalized

__all__ = ["ViewEdges", "RefinementResult", "BatchRefinementResult", "refine", "refine_batch",
           "cramer_rao_bound", "STATUS", "INFO_COND_MAX", "INFO_RETAINED_MIN", "RESIDUAL_FLOOR_PX"]

_S = np.array([1.0, -1.0, -1.0, 1.0])
_T = np.array([1.0, 1.0, -1.0, -1.0])
_NQ = {4: 4, 3: 3, 1: 1}
_INTR_NAMES = {4: ("kx", "ky", "u0", "v0"), 3: ("k", "u0", "v0"), 1: ("k",)}
_DIST_FREE = {"none": (), "k1": (0,), "k1k2": (0, 1)}
_DIST_NAMES = ("k1", "k2", "p1", "p2", "k3")
#: Largest accepted condition number of the unit-diagonal information matrix of the global unknowns
#: (poses eliminated). Exactly unobservable geometry gives ~1e16 or an indefinite matrix.
INFO_COND_MAX = 1e10
#: Smallest accepted fraction ``S_ii / C_ii`` of a global unknown's information that survives the
#: elimination of the poses (exactly unobservable parameters keep only rounding error, 1e-16 to 1e-12).
INFO_RETAINED_MIN = 1e-10
#: RMS residual (px) below which a view is never rejected by the per-view test: rounding level (noise-free
#: input leaves 1e-13 to 1e-12 px, whose ratios between views are meaningless), far below any detector's noise.
RESIDUAL_FLOOR_PX = 1e-6
#: Per-trial status codes of :func:`refine_batch` (and of the internal fits).
STATUS = {0: "converged", 1: "iteration limit reached", 2: "ran off: kx or ky left [start / max_change, "
          "start * max_change] (no likelihood maximum near the start)", 3: "invalid start (a point behind the "
          "camera or a non-finite value)", 4: "singular information (intrinsics not observable)",
          5: "too few usable views", 6: "stalled: no step lowers the cost although the gradient does not vanish "
          "(a poor start)"}
_RUNNING, _CONV, _MAXIT, _RANOFF, _BADSTART, _SINGULAR, _FEW, _STALL = -1, 0, 1, 2, 3, 4, 5, 6


# --------------------------------------------------------------------------------------------- inputs
@dataclass
class ViewEdges:
    """Sub-pixel edge points of one view, in observed (distorted) pixel coordinates ``(m, 2)``.

    ``sides``: points on the four sides ``(P1P2, P2P3, P3P4, P4P1)``, each an array ``(m, 2)`` or ``None``.
    ``x_lines``: extra straight lines of the plane parallel to the X sides (P1P2, P3P4; world ``y = c``),
    ``{line_id: (m, 2)}``; ``y_lines``: parallel to the Y sides (P2P3, P4P1; world ``x = c``). The offsets
    ``c`` are unknown and estimated; the same ``line_id`` in several views is the same physical line (one
    shared offset), ids of ``x_lines`` and ``y_lines`` are separate name spaces. ``refine(edge_points=...)``
    also accepts, per view, a mapping with these keys, a sequence of four side arrays, or ``None``.
    """

    sides: Sequence[np.ndarray | None] = (None, None, None, None)
    x_lines: Mapping[Hashable, np.ndarray] = field(default_factory=dict)
    y_lines: Mapping[Hashable, np.ndarray] = field(default_factory=dict)


def _check_corners(corners: object, ndim: int) -> np.ndarray:
    """:func:`~study.geometry.calibration.check_corners` with exactly ``ndim`` dimensions."""
    c = check_corners(corners)
    if c.ndim != ndim:
        shape = "(n, 4, 2)" if ndim == 3 else "(trials, n, 4, 2)"
        raise InputError(f"corners: expected shape {shape}, got {list(c.shape)}")
    return c


def _as_k4(initial: object, name: str = "initial") -> np.ndarray:
    """One camera ``[kx, ky, u0, v0]`` (4,) from a (single) calibration result, Intrinsics or numbers."""
    if isinstance(initial, CalibrationResult):
        if initial.valid is not None:
            raise InputError(f"{name}: a batched calibration result holds many cameras (refine_batch takes it)")
        k = initial.array
        if not (np.all(np.isfinite(k)) and np.all(k[:2] > 0)):
            raise InputError(f"{name}: the closed form holds no valid camera (kx, ky must be positive)")
        return k
    k = as_k(initial, name)
    if k.shape != (4,):
        raise InputError(f"{name}: expected one camera [kx, ky, u0, v0], got shape {list(k.shape)}")
    return k


def _batch_starts(initial: object, trials: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-trial starts ``(T, 4)`` and ``bad (T,)`` (no valid start: status 3) from a batched calibration
    result (its invalid trials are bad starts) or an array ``(T, 4)`` / ``(4,)``; only a wrong shape raises."""
    if isinstance(initial, CalibrationResult):
        k = np.asarray(initial.array, dtype=float)
        valid = np.ones(k.shape[:-1], dtype=bool) if initial.valid is None else np.asarray(initial.valid, bool)
    elif isinstance(initial, Intrinsics):
        k, valid = initial.array, np.ones((), dtype=bool)
    else:
        try:
            k = np.asarray(initial, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"initial: expected [kx, ky, u0, v0] per trial, got {initial!r}") from None
        valid = np.ones(k.shape[:-1], dtype=bool)
    if k.shape not in ((4,), (trials, 4)):
        raise InputError(f"initial: expected shape ({trials}, 4) or (4,) [kx, ky, u0, v0], got {list(k.shape)}")
    k = np.broadcast_to(k, (trials, 4)).astype(float)
    bad = ~np.broadcast_to(valid, (trials,)) | ~np.all(np.isfinite(k), -1) | np.any(~(k[:, :2] > 0), -1)
    return np.where(bad[:, None], np.array([1.0, 1.0, 0.0, 0.0]), k), bad


def _check_aspect(aspect: object) -> float | None:
    if aspect is None:
        return None
    try:
        a = float(aspect)
    except (TypeError, ValueError):
        raise InputError(f"aspect: expected the known b / a (a positive number) or None, got {aspect!r}") from None
    if not (np.isfinite(a) and a > 0):
        raise InputError(f"aspect: expected the known b / a (a positive number) or None, got {aspect!r}")
    return a


def _distortion_spec(distortion: object) -> tuple[tuple[int, ...], np.ndarray]:
    """(free coefficient indices, start / fixed values (5,)) from "none" | "k1" | "k1k2" | coefficients."""
    if isinstance(distortion, str):
        if distortion not in _DIST_FREE:
            raise InputError(f"distortion: expected 'none', 'k1', 'k1k2' or fixed coefficients [k1, k2, p1, p2, k3], "
                             f"got {distortion!r}")
        return _DIST_FREE[distortion], np.zeros(5)
    return (), as_coefficients(distortion, "distortion")


# ------------------------------------------------------------------------------------------ geometry
_SKI = np.array([[3, 2, 1], [2, 3, 0], [1, 0, 3]])
_SKS = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
_EYE3 = np.eye(3)
_EYE6 = np.eye(6)
_PM = np.array([[1.0, 1.0], [1.0, -1.0]])


def _cayley(w: np.ndarray) -> np.ndarray:
    """Rotation ``(I - C)^-1 (I + C) = I + 2 / (1 + |c|^2) (C + C^2)`` with ``C = [w / 2]x`` (..., 3, 3).

    The pose update ``R <- cayley(w) R``: an exact rotation for every ``w`` and ``exp([w]x) + O(|w|^3)``,
    so its derivative at ``w = 0`` is the ``d x_c / d w = -[R X]x`` of the Jacobian."""
    c = 0.5 * w
    C = np.concatenate([c, np.zeros(c.shape[:-1] + (1,))], -1)[..., _SKI] * _SKS
    f = 2.0 / (1.0 + np.einsum("...i,...i->...", c, c))
    return _EYE3 + f[..., None, None] * (C + C @ C)


# (12) and (4)-(11) as constant matrices on the corners [u1, v1, ..., u4, v4]: columns a11, a12, a21, a22, r1, r2
_HM = np.array([[1, 1, 0, 0, -1, 0], [0, 0, 1, 1, 0, -1], [1, -1, 0, 0, 1, 0], [0, 0, 1, -1, 0, 1],
                [-1, -1, 0, 0, -1, 0], [0, 0, -1, -1, 0, -1], [-1, 1, 0, 0, 1, 0], [0, 0, -1, 1, 0, 1]], float)
_HW = np.array([[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, -1.0, 1.0], [1.0, 1.0, -1.0, -1.0]])  # w_i = [1, m31, m32] . col
_HQ = 0.25 * np.array([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, -1.0, 1.0], [1.0, -1.0, 1.0]])  # -> m'11, m'12, m'14


def _homographies(c: np.ndarray):
    """``H'`` (..., 3, 3) with ``[u, v, 1] ~ H' [s, t, 1]`` for the corners (s, t) = (+-1, +-1) of P1..P4, ``ok``
    (...,): a non-degenerate convex quadrilateral in the order P1..P4, and the extent ``sqrt(area)`` (px).

    (12): ``[[a11, a12], [a21, a22]] [m'31, m'32] = [r1, r2]`` with ``a11 = u1 - u3 + u2 - u4``,
    ``a12 = u1 - u3 - u2 + u4`` (likewise for v) and ``r = (u2 + u4) - (u1 + u3)``; then ``w_i = 1 + s_i m'31 +
    t_i m'32 > 0`` (the corner's depth / m34: all in front of the camera) and ``m'11, m'12, m'14`` (row u;
    likewise row v) by the least squares of (4)-(11) (the derivation is in :mod:`study.geometry.calibration`). The
    quadrilateral's area is ``|(P1 - P3) x (P2 - P4)| / 2 = |det| / 4``."""
    c8 = c.reshape(c.shape[:-2] + (8,))
    a = c8 @ _HM
    a11, a12, a21, a22, r1, r2 = (a[..., i] for i in range(6))
    det = a11 * a22 - a12 * a21
    adet = np.abs(det)
    ext = np.sqrt(0.25 * adet)
    # the diagonals (a11 + a12) / 2 = P1 - P3 etc.: degenerate when their cross product vanishes relative to them
    good = adet > 5e-10 * np.sqrt(((a11 + a12) ** 2 + (a21 + a22) ** 2) * ((a11 - a12) ** 2 + (a21 - a22) ** 2))
    m = np.empty(c.shape[:-2] + (3,))
    m[..., 0] = 1.0
    if good.all():
        m[..., 1] = (r1 * a22 - a12 * r2) / det
        m[..., 2] = (a11 * r2 - a21 * r1) / det
    else:
        sdet = np.where(good, det, 1.0)
        m[..., 1] = np.where(good, (r1 * a22 - a12 * r2) / sdet, 0.0)
        m[..., 2] = np.where(good, (a11 * r2 - a21 * r1) / sdet, 0.0)
    w = m @ _HW  # (..., 4)
    good &= (w > 0).all(-1)
    H = np.empty(c.shape[:-2] + (3, 3))
    H[..., 0, :] = (w * c[..., 0]) @ _HQ
    H[..., 1, :] = (w * c[..., 1]) @ _HQ
    H[..., 2, 0], H[..., 2, 1], H[..., 2, 2] = m[..., 1], m[..., 2], 1.0
    return H, good, ext


def _initial_poses(c: np.ndarray, k4: np.ndarray, dist: np.ndarray | None = None, Hok=None):
    """Per-view ``R0 (..., n, 3, 3)``, ``t0 (..., n, 3)`` (units of a), the per-view aspect ``b / a`` and ``ok``
    from each view's homography ``H' ~ K [r1, rho r2, t]`` (corners undistorted first when ``dist`` is given).

    The columns ``e1, e2`` of ``K^-1 H'`` (normalized) are orthonormalized symmetrically (``r1, r2 = (a +- b) /
    sqrt 2`` with ``a, b`` the unit bisectors of ``e1 +- e2``: the nearest orthonormal pair, the polar factor),
    ``r3 = r1 x r2``. ``c`` (T, n, 4, 2), ``k4`` (T, 4)."""
    undist = dist is not None and np.any(dist)
    if undist:
        q = np.stack([(c[..., 0] - k4[:, None, None, 2]) / k4[:, None, None, 0],
                      (c[..., 1] - k4[:, None, None, 3]) / k4[:, None, None, 1]], -1)
        p = undistort_normalized(q, dist)[0]
        c = np.stack([p[..., 0] * k4[:, None, None, 0] + k4[:, None, None, 2],
                      p[..., 1] * k4[:, None, None, 1] + k4[:, None, None, 3]], -1)
    H, ok = _homographies(c)[:2] if Hok is None or undist else Hok
    G = H.copy()  # K^-1 H'
    G[..., 0, :] = (H[..., 0, :] - k4[:, None, 2, None] * H[..., 2, :]) / k4[:, None, 0, None]
    G[..., 1, :] = (H[..., 1, :] - k4[:, None, 3, None] * H[..., 2, :]) / k4[:, None, 1, None]
    nrm = np.sqrt((G[..., :2] ** 2).sum(-2))  # norms of the first two columns (..., 2)
    ok = ok & (nrm > 0).all(-1)
    allok = ok.all()
    if not allok:
        nrm = np.where(ok[..., None], nrm, 1.0)
    E = G[..., :2] / nrm[..., None, :]  # unit e1, e2 as columns (..., 3, 2)
    ab = E @ _PM  # e1 + e2, e1 - e2: orthogonal
    nab = np.sqrt((ab ** 2).sum(-2))
    ok &= (nab > 1e-9).all(-1)
    if not (allok and ok.all()):
        allok = False
        nab = np.where(ok[..., None], nab, 1.0)
    ab = ab / (nab[..., None, :] * 1.4142135623730951)
    Rm = np.empty(H.shape)
    Rm[..., :2] = ab @ _PM  # r1 = a + b, r2 = a - b
    r1, r2 = Rm[..., 0], Rm[..., 1]
    Rm[..., 0, 2] = r1[..., 1] * r2[..., 2] - r1[..., 2] * r2[..., 1]
    Rm[..., 1, 2] = r1[..., 2] * r2[..., 0] - r1[..., 0] * r2[..., 2]
    Rm[..., 2, 2] = r1[..., 0] * r2[..., 1] - r1[..., 1] * r2[..., 0]
    if not allok:
        Rm = np.where(ok[..., None, None], Rm, _EYE3)
    return Rm, G[..., 2] / nrm[..., :1], nrm[..., 1] / nrm[..., 0], ok


# --------------------------------------------------------------------------------------- the problem
@dataclass
class _Problem:
    """Static data of a (batch of) refinement problem(s): T trials of n views."""

    c: np.ndarray  # corners (T, n, 4, 2)
    model: int
    dfree: tuple[int, ...]  # free distortion coefficients (indices into k1, k2, p1, p2, k3)
    dist_on: bool  # distortion active (free or fixed non-zero)
    nl: int = 0  # extra lines (shared offsets)
    rho_free: bool = True  # False: the aspect b / a is known (fixed at its start value)
    tmpl: dict = field(default_factory=dict)  # Jacobian templates (constant columns) by shape
    # edge points (single problem only; T == 1): (n, me) arrays; None when absent
    e_obs: np.ndarray | None = None  # (n, me, 2)
    e_yfix: np.ndarray | None = None  # True: the line is y_w = c (parallel to X), the point's free coordinate is x_w
    e_base: np.ndarray | None = None
    e_rc: np.ndarray | None = None  # coefficient of rho in the fixed coordinate
    e_line: np.ndarray | None = None  # extra line index, -1 for the sides
    e_w: np.ndarray | None = None  # sqrt weight (0 = padding)
    e_onehot: np.ndarray | None = None  # (n, me, nl)

    @property
    def q(self) -> int:
        return _NQ[self.model]

    @property
    def g(self) -> int:
        return self.q + self.rho_free + len(self.dfree) + self.nl

    @property
    def edges(self) -> bool:
        return self.e_obs is not None


@dataclass
class _State:
    kin: np.ndarray  # (T, 4) kx, ky, u0, v0
    rho: np.ndarray  # (T,)
    dist: np.ndarray  # (T, 5)
    lines: np.ndarray  # (T, nl)
    R: np.ndarray  # (T, n, 3, 3)
    t: np.ndarray  # (T, n, 3)
    s: np.ndarray | None = None  # (T, n, me) free coordinate of each edge point along its line

    def copy(self) -> "_State":
        return _State(self.kin.copy(), self.rho.copy(), self.dist.copy(), self.lines.copy(), self.R.copy(),
                      self.t.copy(), None if self.s is None else self.s.copy())


def _evaluate(pb: _Problem, st: _State, vw: np.ndarray):
    """Weighted Jacobian and residuals ``Ja = [J | r] (T, n, m, 6 + g + 1)`` (columns: w, t of the view, the
    global unknowns, then the residual), per-view feasibility ``ok (T, n)`` (every point in front of the
    camera, finite residuals, kx, ky, rho > 0) and the updated edge positions ``s``.

    ``vw`` (T, n): per-view weights (sqrt of the IRLS weight; 0 removes a view). Rows: the 8 corner
    coordinates (P1 u, P1 v, ..., P4 v), then the view's edge points.
    """
    R, t = st.R, st.t
    Tn, n = R.shape[:2]
    kin = st.kin
    kk = kin[:, None, None, :]
    kx, ky, u0, v0 = kk[..., 0], kk[..., 1], kk[..., 2], kk[..., 3]
    rho = st.rho[:, None, None]
    if pb.edges:
        fv = pb.e_base + pb.e_rc * rho
        if pb.nl:
            fv = fv + np.einsum("nml,tl->tnm", pb.e_onehot, st.lines)
        X0 = np.concatenate([np.broadcast_to(_S, (Tn, n, 4)), np.where(pb.e_yfix, st.s, fv)], -1)
        X1 = np.concatenate([np.broadcast_to(rho * _T, (Tn, n, 4)), np.where(pb.e_yfix, fv, st.s)], -1)
        X = np.stack([X0, X1], -2)  # (T, n, 2, mp)
    else:
        X = np.empty((Tn, 1, 2, 4))
        X[:, 0, 0] = _S
        X[:, 0, 1] = st.rho[:, None] * _T
    P = R[..., :2] @ X  # R X (T, n, 3, mp)
    Xc = P + t[..., None]
    P0, P1, P2 = P[..., 0, :], P[..., 1, :], P[..., 2, :]
    zc = Xc[..., 2, :]
    pos = zc > 0
    if vw.all():
        ok = pos.all(2)  # per view (T, n)
    else:
        ok = (pos | (vw[..., None] == 0)).all(2)
    if not ((kin[:, :2] > 0).all() and (st.rho > 0).all()):
        ok &= ((kin[:, :2] > 0).all(1) & (st.rho > 0))[:, None]
    iz = 1.0 / np.where(pos, zc, 1.0)
    x = Xc[..., 0, :] * iz
    y = Xc[..., 1, :] * iz
    R00, R10, R20 = R[..., 0, 0][..., None], R[..., 1, 0][..., None], R[..., 2, 0][..., None]  # (T, n, 1)
    R01, R11, R21 = R[..., 0, 1][..., None], R[..., 1, 1][..., None], R[..., 2, 1][..., None]
    if pb.dist_on:
        k1, k2, p1, p2, k3 = (st.dist[:, i, None, None] for i in range(5))
        r2 = x * x + y * y
        cr = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xy = x * y
        xd = x * cr + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x)
        yd = y * cr + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy
    else:
        xd, yd = x, y
    u = kx * xd + u0
    v = ky * yd + v0
    kxz, kyz = kx * iz, ky * iz
    if pb.dist_on:
        cp = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)
        a11 = cr + 2.0 * x * x * cp + 2.0 * p1 * y + 6.0 * p2 * x
        a12 = 2.0 * xy * cp + 2.0 * p1 * x + 2.0 * p2 * y
        a22 = cr + 2.0 * y * y * cp + 6.0 * p1 * y + 2.0 * p2 * x
        mu0, mu1 = kxz * a11, kxz * a12
        mv0, mv1 = kyz * a12, kyz * a22
        mu2 = -(mu0 * x + mu1 * y)
        mv2 = -(mv0 * x + mv1 * y)
    else:
        mu0 = kxz
        mv1 = kyz
        mu2 = -mu0 * x
        mv2 = -mv1 * y
    q, g = pb.q, pb.g
    K = 6 + g
    mp = u.shape[-1]
    shape = (Tn, n, mp, 2, K + 1)
    tmpl = pb.tmpl.get(shape)
    if tmpl is None:  # the constant columns (zeros, ones of the principal point) filled once
        tmpl = np.zeros(shape)
        if pb.model in (4, 3):
            tmpl[..., 0, 6 + pb.q - 2] = 1.0
            tmpl[..., 1, 6 + pb.q - 1] = 1.0
        pb.tmpl[shape] = tmpl
    JJ = tmpl.copy()
    Ju, Jv = JJ[..., 0, :], JJ[..., 1, :]
    if pb.dist_on:
        Ju[..., 0] = P1 * mu2 - P2 * mu1
        Ju[..., 1] = P2 * mu0 - P0 * mu2
        Ju[..., 2] = P0 * mu1 - P1 * mu0
        Ju[..., 3], Ju[..., 4], Ju[..., 5] = mu0, mu1, mu2
        Jv[..., 0] = P1 * mv2 - P2 * mv1
        Jv[..., 1] = P2 * mv0 - P0 * mv2
        Jv[..., 2] = P0 * mv1 - P1 * mv0
        Jv[..., 3], Jv[..., 4], Jv[..., 5] = mv0, mv1, mv2
        mr0u = mu0 * R00 + mu1 * R10 + mu2 * R20  # image motion per unit x_w, y_w
        mr0v = mv0 * R00 + mv1 * R10 + mv2 * R20
        mr1u = mu0 * R01 + mu1 * R11 + mu2 * R21
        mr1v = mv0 * R01 + mv1 * R11 + mv2 * R21
    else:  # mu1 = mv0 = 0 (the template holds the zeros)
        Ju[..., 0] = P1 * mu2
        Ju[..., 1] = P2 * mu0 - P0 * mu2
        Ju[..., 2] = -P1 * mu0
        Ju[..., 3], Ju[..., 5] = mu0, mu2
        Jv[..., 0] = P1 * mv2 - P2 * mv1
        Jv[..., 1] = -P0 * mv2
        Jv[..., 2] = P0 * mv1
        Jv[..., 4], Jv[..., 5] = mv1, mv2
        if pb.edges:
            mr0u = mu0 * R00 + mu2 * R20
            mr0v = mv1 * R10 + mv2 * R20
        mr1u = mu0 * R01 + mu2 * R21
        mr1v = mv1 * R11 + mv2 * R21
    if pb.model == 4:  # the template holds the zeros and the principal point's ones
        Ju[..., 6] = xd
        Jv[..., 7] = yd
    else:
        Ju[..., 6], Jv[..., 6] = xd, yd
    crho = 6 + q  # rho column
    c1 = crho + pb.rho_free  # first distortion column
    if not pb.rho_free:
        if pb.edges:
            yfix = pb.e_yfix
            fixu = np.concatenate([mr1u[..., :4], np.where(yfix, mr1u[..., 4:], mr0u[..., 4:])], -1)
            fixv = np.concatenate([mr1v[..., :4], np.where(yfix, mr1v[..., 4:], mr0v[..., 4:])], -1)
    elif pb.edges:
        yfix = pb.e_yfix
        rcf = np.concatenate([_T, pb.e_rc], -1) if pb.e_rc.ndim == 1 else np.concatenate(
            [np.broadcast_to(_T, pb.e_rc.shape[:-1] + (4,)), pb.e_rc], -1)
        fixu = np.concatenate([mr1u[..., :4], np.where(yfix, mr1u[..., 4:], mr0u[..., 4:])], -1)
        fixv = np.concatenate([mr1v[..., :4], np.where(yfix, mr1v[..., 4:], mr0v[..., 4:])], -1)
        Ju[..., crho] = rcf * fixu
        Jv[..., crho] = rcf * fixv
    else:
        Ju[..., crho] = mr1u * _T
        Jv[..., crho] = mr1v * _T
    for j, i in enumerate(pb.dfree):
        f = r2 if i == 0 else r2 * r2  # k1, k2 (only these are estimated)
        Ju[..., c1 + j] = kx * x * f
        Jv[..., c1 + j] = ky * y * f
    if pb.nl:
        c0 = c1 + len(pb.dfree)
        Ju[..., :4, c0:K] = 0.0
        Jv[..., :4, c0:K] = 0.0
        Ju[..., 4:, c0:K] = pb.e_onehot * fixu[..., 4:, None]
        Jv[..., 4:, c0:K] = pb.e_onehot * fixv[..., 4:, None]
    if pb.edges:
        Ju[..., :4, K] = u[..., :4] - pb.c[..., 0]
        Jv[..., :4, K] = v[..., :4] - pb.c[..., 1]
    else:
        Ju[..., K] = u - pb.c[..., 0]
        Jv[..., K] = v - pb.c[..., 1]
    Ja = JJ[:, :, :4].reshape(Tn, n, 8, K + 1)
    snew = None
    if pb.edges:
        eu, ev = pb.e_obs[..., 0], pb.e_obs[..., 1]
        tu = np.where(yfix, mr0u[..., 4:], mr1u[..., 4:])  # tangent: image motion per unit free coordinate
        tv = np.where(yfix, mr0v[..., 4:], mr1v[..., 4:])
        tn2 = tu * tu + tv * tv
        tn2 = np.where(tn2 > 0, tn2, 1.0)
        tnorm = np.sqrt(tn2)
        nu_u, nu_v = -tv / tnorm, tu / tnorm
        du, dv = u[..., 4:] - eu, v[..., 4:] - ev
        Ju[..., 4:, K] = du
        Jv[..., 4:, K] = dv
        Je = (nu_u[..., None] * Ju[..., 4:, :] + nu_v[..., None] * Jv[..., 4:, :]) * pb.e_w[..., None]
        snew = st.s - (tu * du + tv * dv) / tn2
        Ja = np.concatenate([Ja, Je], -2)
    if not (vw == 1.0).all():
        Ja = Ja * vw[..., None, None]
    fin = np.isfinite(Ja[..., K])
    if not fin.all():
        ok &= fin.all(2)
    return Ja, ok, snew


def _gram(Ja: np.ndarray) -> np.ndarray:
    """Per-view ``[J | r]^T [J | r]`` (T, n, K + 1, K + 1): ``J^T J``, ``J^T r`` and ``r^T r`` in one product."""
    return np.swapaxes(Ja, -1, -2) @ Ja


_I6 = np.arange(6)
_EYES = {g: np.eye(g) for g in range(1, 12)}


def _eye(g: int) -> np.ndarray:
    e = _EYES.get(g)
    return e if e is not None else np.eye(g)


def _schur(Ga: np.ndarray, lam: np.ndarray | None, off: np.ndarray | None):
    """Eliminate the poses from ``Ga`` (T, n, K + 1, K + 1).

    Returns ``S (T, g, g)`` (Schur complement ``C - sum_i B_i^T D_i^-1 B_i``, the information on the global
    unknowns with the poses free; damped ``S + lam diag(S)`` when ``lam`` is given: Marquardt's damping of the
    reduced problem), ``rhs (T, g)`` (``-bg + sum_i B_i^T D_i^-1 bp_i``), ``X (T, n, 6, g + 1)``
    (``D_i^-1 [B_i | bp_i]``), the per-view parts ``Y (T, n, g + 1, g + 1)`` and ``Cv (T, n, g + 1, g + 1)``
    of the global block; views with ``off`` get ``D = I`` (they have no rows).

    The damping acts on the reduced matrix ``S``, not on the global block ``C`` of the full matrix: a global
    unknown whose information is mostly absorbed by the poses (``S_ii << C_ii``, e.g. ``v0`` when every view
    has the same roll) would otherwise be damped by ``lam C_ii`` and crawl.
    """
    D = Ga[..., :6, :6]
    if off is not None and off.any():
        D = np.where(off[..., None, None], _EYE6, D)
    try:
        X = np.linalg.solve(D, Ga[..., :6, 6:])  # D^-1 [B | bp]
    except np.linalg.LinAlgError:
        D = D + _EYE6 * (1e-12 * np.maximum(np.max(np.abs(D), axis=(-1, -2)), 1e-300))[..., None, None]
        X = np.linalg.solve(D, Ga[..., :6, 6:])
    Y = Ga[..., 6:, :6] @ X  # [B | bp]^T D^-1 [B | bp] per view, (T, n, g + 1, g + 1)
    Cv = Ga[..., 6:, 6:]
    Ys = Y.sum(1)
    Cs = Cv.sum(1)
    g = Cs.shape[-1] - 1
    S = Cs[..., :g, :g] - Ys[..., :g, :g]
    if lam is not None:
        S = S * (1.0 + lam[:, None, None] * _eye(g))
    rhs = Ys[..., :g, g] - Cs[..., :g, g]
    return S, rhs, X, Y, Cv


def _lm_step(Ga, lam, off):
    """Gauss-Newton step of the normal equations ``[[D, B], [B^T, C]] [dp; dg] = -[bp; bg]`` by the Schur
    complement, damped on the reduced system: ``(S + lam diag S) dg = rhs``, ``dp_i = -D_i^-1 (bp_i + B_i dg)``
    (the poses' best linear response to the global step).

    Returns ``dg (T, g)``, ``dp (T, n, 6)``, the decrease of ``sum r^2`` the linear model predicts, ``ok``
    and the Schur pieces ``(S, Y, Cv, damped)``."""
    S, rhs, X, Y, Cv = _schur(Ga, lam, off)
    g = S.shape[-1]
    ok = np.ones(S.shape[0], dtype=bool)
    try:
        dg = np.linalg.solve(S, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        ok = np.abs(np.linalg.det(S)) > 0
        dg = np.linalg.solve(np.where(ok[:, None, None], S, _eye(g)), rhs[..., None])[..., 0]
    dp = -(X[..., :g] @ dg[:, None, :, None])[..., 0] - X[..., g]
    # decrease of sum r^2 the linear model predicts: bp^T D^-1 bp + dg.rhs + lam dg.diag(S).dg
    # (block elimination of 2 d.b + d^T H d; = -d.b for the undamped step)
    pred = Y[..., g, g].sum(1) + (dg * rhs).sum(-1)
    if lam is not None:
        ig = np.arange(g)
        pred = pred + lam / (1.0 + lam) * (S[:, ig, ig] * dg * dg).sum(-1)
    ok &= np.isfinite(pred)
    return dg, dp, pred, ok, (S, Y, Cv, lam is not None)


def _apply(pb: _Problem, st: _State, dg: np.ndarray, dp: np.ndarray, snew: np.ndarray | None) -> _State:
    q = pb.q
    if pb.model == 4:
        kin = st.kin + dg[:, :4]
    elif pb.model == 3:
        kin = st.kin.copy()
        kin[:, :2] += dg[:, :1]
        kin[:, 2:] += dg[:, 1:3]
    else:
        kin = st.kin.copy()
        kin[:, :2] += dg[:, :1]
    dist = st.dist
    nd = len(pb.dfree)
    if nd:
        dist = dist.copy()
        dist[:, list(pb.dfree)] += dg[:, q + pb.rho_free:q + pb.rho_free + nd]
    lines = st.lines + dg[:, q + pb.rho_free + nd:] if pb.nl else st.lines
    return _State(kin, st.rho + dg[:, q] if pb.rho_free else st.rho, dist, lines, _cayley(dp[..., :3]) @ st.R, st.t + dp[..., 3:],
                  snew)


def _select(m: np.ndarray, a: _State, b: _State) -> _State:
    """Per trial: ``a`` where ``m`` else ``b``."""
    def w(x, y):
        if x is None:
            return None
        return np.where(m.reshape((-1,) + (1,) * (x.ndim - 1)), x, y)
    return _State(w(a.kin, b.kin), w(a.rho, b.rho), w(a.dist, b.dist), w(a.lines, b.lines), w(a.R, b.R),
                  w(a.t, b.t), w(a.s, b.s))


@dataclass
class _Fit:
    st: _State
    Ja: np.ndarray  # [J | r] at the solution (weighted), (T, n, m, K + 1)
    Ga: np.ndarray  # its per-view Gram blocks
    cost: np.ndarray
    status: np.ndarray
    nfev: np.ndarray
    vw: np.ndarray
    cost0: np.ndarray | None = None
    schur: tuple | None = None  # (S, Y, Cv) of the undamped Schur complement at the last step, if undamped

    @property
    def r(self) -> np.ndarray:
        return self.Ja[..., -1]


def _polish(pb: _Problem, st: _State, vw: np.ndarray, Ja: np.ndarray, Ga: np.ndarray, okv: np.ndarray,
            snew, which: np.ndarray, iters: int = 30):
    """Re-optimize the poses at fixed global unknowns (per-view Gauss-Newton, batched; a view keeps its
    previous pose when a step does not lower its own cost) for the trials ``which``. Returns the polished
    ``st, Ja, Ga, okv, snew`` and the number of evaluations."""
    nev = 0
    off = vw == 0
    for _ in range(iters):
        D = Ga[..., :6, :6] * (1.0 + 1e-10 * _EYE6)
        D = np.where(off[..., None, None], _EYE6, D)
        try:
            dp = -np.linalg.solve(D, Ga[..., :6, -1:])[..., 0]
        except np.linalg.LinAlgError:
            break
        dp = np.where((which[:, None] & okv & np.all(np.isfinite(dp), -1))[..., None], dp, 0.0)
        cand = _apply(pb, st, np.zeros((len(which), pb.g)), dp, snew)
        Ja2, ok2, snew2 = _evaluate(pb, cand, vw)
        Ga2 = _gram(Ja2)
        nev += 1
        pc, pc2 = Ga[..., -1, -1], Ga2[..., -1, -1]
        bv = ok2 & (pc2 < pc) & which[:, None]
        if not bv.any():
            break
        m2 = bv[..., None, None]
        st = _State(st.kin, st.rho, st.dist, st.lines, np.where(m2, cand.R, st.R), np.where(bv[..., None], cand.t, st.t),
                    st.s)
        Ja = np.where(m2, Ja2, Ja)
        Ga = np.where(m2, Ga2, Ga)
        okv = np.where(bv, ok2, okv)
        if snew is not None:
            snew = np.where(bv[..., None], snew2, snew)
        if np.all(pc - np.where(bv, pc2, pc) <= 1e-12 * (pc.sum(1, keepdims=True) + 1e-300)):
            break
    return st, Ja, Ga, okv, snew, nev


def _lm(pb: _Problem, st: _State, vw: np.ndarray, k0: np.ndarray, max_iter: int = 100, ftol: float = 1e-6,
        max_change: float = 10.0, _init: dict | None = None) -> _Fit:
    """Levenberg-Marquardt over all trials at once (each with its own damping and status).

    A candidate step is accepted when it lowers the cost, keeps every point in front of the camera and
    keeps kx, ky within a factor ``max_change`` of the start ``k0`` (T, 4). A trial has converged when the
    predicted decrease of its next (nearly undamped, damping <= 1e-6) step is below ``ftol`` times the cost:
    that step is then applied without a further evaluation (Gauss-Newton converges quadratically here, so
    the step lands within ~1e-5 standard errors of the optimum at ftol = 1e-6) and the residuals are updated
    to first order, ``r + J d``. A trial whose steps are refused until the damping exceeds 1e12 stops: "ran off" when a
    refused step would have lowered the cost but left the kx, ky bounds; else converged when the undamped
    step predicts a decrease below ``ftol`` of the cost (a minimum to rounding precision), and "stalled"
    otherwise (status 6: no step lowers the cost although the gradient does not vanish, e.g. every pose step
    from a poor start crosses a corner behind the camera; such a start once came back "converged" at
    73 px RMS).

    Single problems (T = 1) go to :func:`_lm1` (the same algorithm with scalar bookkeeping).

    Variable projection on demand: the joint step crawls along the curved valley between the
    magnifications and the views' distances when the start is poor. After the first refused step, a trial
    switches to variable projection: every candidate's poses are re-optimized at its global unknowns
    (:func:`_polish`) before its cost is compared, so the global step is the Gauss-Newton step of the
    reduced problem (its Jacobian is the Schur-complement / Kaufman projection the step already uses).
    """
    Tn = st.kin.shape[0]
    if Tn == 1 and _init is None:
        return _lm1(pb, st, vw, k0, max_iter, ftol, max_change)
    lo, hi = k0[:, :2] / max_change, k0[:, :2] * max_change
    off = vw == 0
    if _init is None:
        Ja, okv, snew = _evaluate(pb, st, vw)
        ok = okv.all(1)
        Ga = _gram(Ja)
        cost = np.where(ok, Ga[..., -1, -1].sum(1), np.inf)
        cost0 = cost.copy()
        status = np.where(ok, _RUNNING, _BADSTART)
        nfev = np.ones(Tn, dtype=int)
        lam = np.full(Tn, 1e-8)
        nu = np.full(Tn, 2.0)
        hit = np.zeros(Tn, dtype=bool)
        vp = np.zeros(Tn, dtype=bool)
    else:  # continuing a compacted subset of trials (see below)
        Ja, okv, snew, Ga, cost, cost0, status, nfev, lam, nu, hit, vp = (
            _init[k] for k in ("Ja", "okv", "snew", "Ga", "cost", "cost0", "status", "nfev", "lam", "nu", "hit", "vp"))
    floor = 1e-24 * Ja.shape[1] * Ja.shape[2]
    single = Tn == 1
    schur = None
    for it in range(max_iter):
        act = status == _RUNNING
        if not act.any():
            break
        na = int(act.sum())
        if Tn >= 16 and na <= Tn // 4 and not pb.edges:
            # few trials left: continue on the compacted subset (the others are done), then merge back
            ix = np.flatnonzero(act)
            sub = _Problem(c=pb.c[ix], model=pb.model, dfree=pb.dfree, dist_on=pb.dist_on, rho_free=pb.rho_free)
            init = {"Ja": Ja[ix], "okv": okv[ix], "snew": None, "Ga": Ga[ix], "cost": cost[ix], "cost0": cost0[ix],
                    "status": status[ix], "nfev": nfev[ix], "lam": lam[ix], "nu": nu[ix], "hit": hit[ix], "vp": vp[ix]}
            sf = _lm(sub, _State(st.kin[ix], st.rho[ix], st.dist[ix], st.lines[ix], st.R[ix], st.t[ix]), vw[ix], k0[ix],
                     max_iter - it, ftol, max_change, init)
            st = _State(st.kin.copy(), st.rho.copy(), st.dist.copy(), st.lines.copy(), st.R.copy(), st.t.copy())
            st.kin[ix], st.rho[ix], st.dist[ix], st.lines[ix], st.R[ix], st.t[ix] = (
                sf.st.kin, sf.st.rho, sf.st.dist, sf.st.lines, sf.st.R, sf.st.t)
            Ja, Ga, cost, status, nfev = Ja.copy(), Ga.copy(), cost.copy(), status.copy(), nfev.copy()
            Ja[ix], Ga[ix], cost[ix], status[ix], nfev[ix] = sf.Ja, sf.Ga, sf.cost, sf.status, sf.nfev
            return _Fit(st, Ja, Ga, cost, status, nfev, vw, cost0, None)
        small = lam <= 1e-6
        dg, dp, pred, sok, schur = _lm_step(Ga, None if small[act].all() else lam, off)
        conv = act & sok & small & (pred <= ftol * cost + floor)
        if conv.any():  # apply the last step blindly, residuals to first order
            m = conv
            dgm = np.where(m[:, None], dg, 0.0)
            dpm = np.where(m[:, None, None], dp, 0.0)
            fin = _apply(pb, st, dgm, dpm, snew)
            d = np.concatenate([dpm, np.broadcast_to(dgm[:, None, :], dp.shape[:2] + dg.shape[-1:])], -1)
            Ja = Ja.copy()
            Ja[..., -1] += (Ja[..., :-1] @ d[..., None])[..., 0]
            cost = np.where(m, np.einsum("tnm,tnm->t", Ja[..., -1], Ja[..., -1]), cost)
            st = fin if single else _select(m, fin, st)
            status[conv] = _CONV
            act &= ~conv
            if not act.any():
                break
        if not single:
            dg = np.where(act[:, None], dg, 0.0)
            dp = np.where(act[:, None, None], dp, 0.0)
        cand = _apply(pb, st, dg, dp, snew)
        Ja2, okv2, snew2 = _evaluate(pb, cand, vw)
        Ga2 = _gram(Ja2)
        nfev += act
        cost_prev = cost
        if (vp & act).any():
            cand, Ja2, Ga2, okv2, snew2, nev = _polish(pb, cand, vw, Ja2, Ga2, okv2, snew2, vp & act)
            nfev += nev * (vp & act)
        ok2 = okv2.all(1)
        c2 = np.where(ok2, Ga2[..., -1, -1].sum(1), np.inf)
        inb = np.all((cand.kin[:, :2] > lo) & (cand.kin[:, :2] < hi), -1)
        hit |= act & ~inb & ok2 & (c2 < cost)
        better = act & sok & ok2 & inb & (c2 < cost)
        if single:
            if better[0]:
                st, Ja, Ga, cost, snew, okv = cand, Ja2, Ga2, c2, snew2, okv2
        elif better.any():
            st = _select(better, cand, st)
            bm = better[:, None, None, None]
            Ja = np.where(bm, Ja2, Ja)
            Ga = np.where(bm, Ga2, Ga)
            cost = np.where(better, c2, cost)
            okv = np.where(better[:, None], okv2, okv)
            if snew is not None:
                snew = np.where(bm[..., 0], snew2, snew)
        # Nielsen's damping update from the gain ratio (actual / predicted decrease)
        rho_g = np.where(better & (pred > 0), (cost_prev - np.where(better, c2, 0.0)) / np.where(pred > 0, pred, 1.0), 0.0)
        shrink = np.maximum(1.0 / 3.0, 1.0 - (2.0 * np.clip(rho_g, 0.0, 1.0) - 1.0) ** 3)
        lam = np.where(better, np.maximum(lam * shrink, 1e-15), np.clip(lam * nu, 1e-4, 1e16))
        nu = np.where(better, 2.0, np.minimum(nu * 2.0, 1e3))
        # first refused step of a trial: switch it to variable projection (polish its current poses now)
        sw = act & ~better & ~vp & ok2
        if sw.any():
            vp |= sw
            st, Ja, Ga, okv, snew, nev = _polish(pb, st, vw, Ja, Ga, okv, snew, sw)
            nfev += nev * sw
            cost = np.where(sw, Ga[..., -1, -1].sum(1), cost)
            lam = np.where(sw, lam * 0.1, lam)
        stall = act & (lam > 1e12)
        if stall.any():
            # no step lowers the cost: a minimum to rounding precision if the undamped step predicts no decrease
            _, _, pu, su, _ = _lm_step(Ga, None, off)
            flat = su & (pu <= ftol * cost + floor)
            status[stall] = np.where(hit[stall], _RANOFF, np.where(flat[stall], _CONV, _STALL))
    status[status == _RUNNING] = _MAXIT
    if snew is not None:
        st.s = snew
    sch = schur[:3] if (schur is not None and not schur[3] and np.all(status == _CONV)) else None
    return _Fit(st, Ja, Ga, cost, status, nfev, vw, cost0, sch)


def _lm1(pb: _Problem, st: _State, vw: np.ndarray, k0: np.ndarray, max_iter: int = 100, ftol: float = 1e-6,
         max_change: float = 10.0) -> _Fit:
    """:func:`_lm` for a single problem (T = 1), with the bookkeeping in Python scalars (the same algorithm:
    acceptance, Nielsen's damping, the blind last step, variable projection on demand, statuses)."""
    lo0, hi0 = k0[0, 0] / max_change, k0[0, 0] * max_change
    lo1, hi1 = k0[0, 1] / max_change, k0[0, 1] * max_change
    off = vw == 0
    Ja, okv, snew = _evaluate(pb, st, vw)
    if pb.edges:
        for _ in range(2):
            st.s = snew
            Ja, okv, snew = _evaluate(pb, st, vw)
    Ga = _gram(Ja)
    ok = bool(okv.all())
    cost = float(Ga[0, :, -1, -1].sum()) if ok else np.inf
    cost0 = cost
    status = _RUNNING if ok else _BADSTART
    nfev = 1
    lam, nu = 1e-8, 2.0
    hit = vp = False
    floor = 1e-24 * Ja.shape[1] * Ja.shape[2]
    schur = None
    it = 0
    while status == _RUNNING and it < max_iter:
        it += 1
        small = lam <= 1e-6
        dg, dp, pred_a, sok_a, schur = _lm_step(Ga, None if small else np.array([lam]), off)
        pred, sok = float(pred_a[0]), bool(sok_a[0])
        if sok and small and pred <= ftol * cost + floor:  # the last step, applied blindly
            # the residuals stay those before the step (they change by <= ftol of the cost); the cost is
            # lowered by the predicted decrease
            st = _apply(pb, st, dg, dp, snew)
            cost = max(cost - pred, 0.0)
            status = _CONV
            break
        cand = _apply(pb, st, dg, dp, snew)
        Ja2, okv2, snew2 = _evaluate(pb, cand, vw)
        Ga2 = _gram(Ja2)
        nfev += 1
        if vp:
            cand, Ja2, Ga2, okv2, snew2, nev = _polish(pb, cand, vw, Ja2, Ga2, okv2, snew2, np.ones(1, dtype=bool))
            nfev += nev
        ok2 = bool(okv2.all())
        c2 = float(Ga2[0, :, -1, -1].sum()) if ok2 else np.inf
        kx, ky = cand.kin[0, 0], cand.kin[0, 1]
        inb = lo0 < kx < hi0 and lo1 < ky < hi1
        if not inb and ok2 and c2 < cost:
            hit = True
        if sok and ok2 and inb and c2 < cost:
            rg = (cost - c2) / pred if pred > 0 else 0.0
            lam = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * min(max(rg, 0.0), 1.0) - 1.0) ** 3), 1e-15)
            nu = 2.0
            st, Ja, Ga, cost, snew, okv = cand, Ja2, Ga2, c2, snew2, okv2
        else:
            lam = min(max(lam * nu, 1e-4), 1e16)
            nu = min(nu * 2.0, 1e3)
            if not vp and ok2:  # first refused step: switch to variable projection, polish the poses now
                vp = True
                st, Ja, Ga, okv, snew, nev = _polish(pb, st, vw, Ja, Ga, okv, snew, np.ones(1, dtype=bool))
                nfev += nev
                cost = float(Ga[0, :, -1, -1].sum())
                lam *= 0.1
        if lam > 1e12:  # no step lowers the cost: a minimum if the undamped step predicts no decrease
            _, _, pu, su, _ = _lm_step(Ga, None, off)
            status = _RANOFF if hit else (_CONV if su[0] and pu[0] <= ftol * cost + floor else _STALL)
    if status == _RUNNING:
        status = _MAXIT
    if snew is not None:
        st.s = snew
    sch = schur[:3] if (schur is not None and not schur[3] and status == _CONV) else None
    return _Fit(st, Ja, Ga, np.array([cost]), np.array([status]), np.array([nfev]), vw, np.array([cost0]), sch)


# ------------------------------------------------------------------------------ information matrix
def _information(Ga: np.ndarray, vw: np.ndarray, schur: tuple | None = None):
    """Schur complement ``S (T, g, g)`` (information on the global unknowns, poses eliminated), the
    per-view parts ``S_i (T, n, g, g)`` (``S = sum_i S_i``) and the information with the poses held fixed
    ``C (T, g, g)``, from the Gram blocks ``Ga`` of :func:`_gram` (or the undamped ``schur`` pieces of the
    last Levenberg-Marquardt step)."""
    if schur is not None:
        _, Y, Cv = schur
    else:
        _, _, _, Y, Cv = _schur(Ga, None, vw == 0)
    g = Y.shape[-1] - 1
    Si = Cv[..., :g, :g] - Y[..., :g, :g]
    return Si.sum(1), Si, Cv[..., :g, :g].sum(1)


def _covariance(S: np.ndarray, C: np.ndarray):
    """``S^-1`` (T, g, g) and ``ok`` (T,), the reason text of the first singular trial (or ''), the scaled
    condition numbers and the retained fractions ``S_ii / C_ii``.

    Singular means numerically singular, not only exactly: ``S`` scaled to unit diagonal (which removes the
    units of kx, u0, rho, ...) must have a condition number below :data:`INFO_COND_MAX`, and each ``S_ii``
    must keep more than :data:`INFO_RETAINED_MIN` of the information ``C_ii`` the parameter has with the
    poses held fixed (else ``S_ii`` is the rounding error of ``C_ii - B D^-1 B^T``, which the scaling would
    hide). The inverse is taken from the eigen-decomposition of the scaled matrix."""
    g = S.shape[-1]
    ig = np.arange(g)
    d = S[..., ig, ig]
    dC = C[..., ig, ig]
    ret = d / np.where(dC > 0, dC, np.inf)
    ok = np.isfinite(S).all((-2, -1)) & (ret > INFO_RETAINED_MIN).all(-1)
    sd = np.sqrt(np.where(ok[..., None], d, 1.0))
    ss = sd[..., :, None] * sd[..., None, :]
    Sn = S / ss
    Sn = np.where(ok[..., None, None], 0.5 * (Sn + np.swapaxes(Sn, -1, -2)), _eye(g))
    ev, V = np.linalg.eigh(Sn)
    pos = ev[..., 0] > 0
    cond = np.where(pos, ev[..., -1] / np.where(pos, ev[..., 0], 1.0), np.inf)
    ok &= pos & (cond < INFO_COND_MAX)
    why = ""
    if not ok.all():
        bad = int(np.flatnonzero(~ok)[0])
        if not np.min(ret[bad]) > INFO_RETAINED_MIN:
            why = f"a parameter keeps {float(np.min(ret[bad])):.2g} of its information once the poses are free"
        elif not ev[bad, 0] > 0:
            why = "the information matrix is not positive definite"
        else:
            why = f"scaled condition number {float(cond[bad]):.3g} >= {INFO_COND_MAX:g}"
    ie = 1.0 / np.where(ev > 0, ev, 1.0)
    cov = ((V * ie[..., None, :]) @ np.swapaxes(V, -1, -2)) / ss
    return cov, ok, why, cond, ret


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


def _param_names(model: int, dfree, line_keys=(), rho_free: bool = True) -> tuple[str, ...]:
    return _INTR_NAMES[model] + (("aspect",) if rho_free else ()) + tuple(_DIST_NAMES[i] for i in dfree) + tuple(
        f"line_{a}_{i}" for a, i in line_keys)


def _named_sd(sd: np.ndarray, model: int, dfree, rho_free: bool) -> dict:
    """Standard deviations (..., g) -> ``{"kx", "ky", "u0", "v0", "aspect", "k1", "k2"}`` (0 where fixed)."""
    z = np.zeros(sd.shape[:-1])
    if model == 4:
        out = {"kx": sd[..., 0], "ky": sd[..., 1], "u0": sd[..., 2], "v0": sd[..., 3]}
    elif model == 3:
        out = {"kx": sd[..., 0], "ky": sd[..., 0], "u0": sd[..., 1], "v0": sd[..., 2]}
    else:
        out = {"kx": sd[..., 0], "ky": sd[..., 0], "u0": z, "v0": z}
    q = _NQ[model]
    out["aspect"] = sd[..., q] if rho_free else z
    for j, i in enumerate(dfree):
        out[_DIST_NAMES[i]] = sd[..., q + rho_free + j]
    return out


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
    continues on those only. Views that are no convex quadrilateral are left out of their trial (``view_ok``).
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


# ------------------------------------------------------------------------------------------- edges
_SIDES = ((True, 0.0, 1.0), (False, -1.0, 0.0), (True, 0.0, -1.0), (False, 1.0, 0.0))  # (y fixed, base, rho coef)


def _edge_arrays(pts: object, name: str) -> np.ndarray | None:
    if pts is None:
        return None
    try:
        a = np.asarray(pts, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of edge points (m, 2)") from None
    if a.size == 0:
        return None
    if a.ndim != 2 or a.shape[1] != 2:
        raise InputError(f"{name}: expected shape (m, 2), got {list(a.shape)}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: contains a non-finite number")
    return a


def _parse_edges(edge_points: object, n: int):
    """Per input view a list of ``(points (m, 2), y_fixed, base, rho_coef, line_key | None)`` groups, and the
    sorted line keys ``("x" | "y", id)``."""
    if edge_points is None:
        return None, []
    if isinstance(edge_points, (ViewEdges, Mapping)) or not isinstance(edge_points, Sequence):
        raise InputError("edge_points: expected a sequence with one entry per view (ViewEdges, a mapping with "
                         "'sides', 'x_lines', 'y_lines', four side arrays, or None)")
    if len(edge_points) != n:
        raise InputError(f"edge_points: expected {n} entries (one per view), got {len(edge_points)}")
    groups: list[list] = []
    keys: set = set()
    for i, ev in enumerate(edge_points):
        gi: list = []
        nm = f"edge_points[{i}]"
        if ev is None:
            groups.append(gi)
            continue
        if isinstance(ev, Mapping):
            unknown = set(ev) - {"sides", "x_lines", "y_lines"}
            if unknown:
                raise InputError(f"{nm}: unknown keys {sorted(map(str, unknown))} (expected sides, x_lines, y_lines)")
            ev = ViewEdges(sides=ev.get("sides") or (None,) * 4, x_lines=ev.get("x_lines") or {},
                           y_lines=ev.get("y_lines") or {})
        elif not isinstance(ev, ViewEdges):
            ev = ViewEdges(sides=ev)
        sides = list(ev.sides) if ev.sides is not None else [None] * 4
        if len(sides) != 4:
            raise InputError(f"{nm}.sides: expected 4 entries (P1P2, P2P3, P3P4, P4P1), got {len(sides)}")
        for k, (pts, (yfix, base, rc)) in enumerate(zip(sides, _SIDES)):
            a = _edge_arrays(pts, f"{nm}.sides[{k}]")
            if a is not None:
                gi.append((a, yfix, base, rc, None))
        for axis, lines, yfix in (("x", ev.x_lines, True), ("y", ev.y_lines, False)):
            if not isinstance(lines, Mapping):
                raise InputError(f"{nm}.{axis}_lines: expected a mapping {{line_id: points (m, 2)}}")
            for lid, pts in lines.items():
                a = _edge_arrays(pts, f"{nm}.{axis}_lines[{lid!r}]")
                if a is not None:
                    gi.append((a, yfix, 0.0, 0.0, (axis, lid)))
                    keys.add((axis, lid))
        groups.append(gi)
    try:
        lk = sorted(keys, key=lambda k: (k[0], str(type(k[1])), k[1]))
    except TypeError:
        lk = sorted(keys, key=lambda k: (k[0], repr(k[1])))
    return groups, lk


def _attach_edges(pb: _Problem, groups: list, line_keys: list, used: np.ndarray, ratio: float) -> list | None:
    """Pad the edge points of the used views into (n, me) arrays of ``pb``; returns the keys of the extra
    lines seen in the used views (in the order of their offsets), or None without edge points."""
    sel = [groups[i] for i in used]
    counts = [sum(len(gp[0]) for gp in gi) for gi in sel]
    me = max(counts) if counts else 0
    if me == 0:
        return
    n = len(sel)
    obs = np.zeros((n, me, 2))
    yfix = np.zeros((n, me), dtype=bool)
    base = np.zeros((n, me))
    rc = np.zeros((n, me))
    line = np.full((n, me), -1)
    w = np.zeros((n, me))
    lidx = {k: j for j, k in enumerate(line_keys)}
    for i, gi in enumerate(sel):
        o = 0
        for a, yf, b, r, key in gi:
            m = len(a)
            obs[i, o:o + m] = a
            yfix[i, o:o + m] = yf
            base[i, o:o + m] = b
            rc[i, o:o + m] = r
            line[i, o:o + m] = -1 if key is None else lidx[key]
            w[i, o:o + m] = 1.0 / ratio
            o += m
    # keep only the lines seen in the used views
    seen = sorted(set(int(x) for x in line[line >= 0].ravel()))
    remap = {old: new for new, old in enumerate(seen)}
    line = np.vectorize(lambda x: remap.get(int(x), -1))(line) if seen else line
    onehot = np.zeros((n, me, len(seen)))
    if seen:
        ii, jj = np.nonzero(line >= 0)
        onehot[ii, jj, line[ii, jj]] = 1.0
    pb.e_obs, pb.e_yfix, pb.e_base, pb.e_rc, pb.e_line, pb.e_w, pb.e_onehot = obs, yfix, base, rc, line, w, onehot
    pb.nl = len(seen)
    return [line_keys[j] for j in seen]


def _init_edges(pb: _Problem, st: _State) -> None:
    """Start positions ``s`` of the edge points (ray-plane intersection of the undistorted point with the
    view's start pose) and the start offsets of the extra lines (median over their points)."""
    k = st.kin[0]
    q = np.stack([(pb.e_obs[..., 0] - k[2]) / k[0], (pb.e_obs[..., 1] - k[3]) / k[1]], -1)
    p, _ = undistort_normalized(q, st.dist[0])
    d = np.concatenate([p, np.ones(p.shape[:-1] + (1,))], -1)  # (n, me, 3) rays
    R, t = st.R[0], st.t[0]
    nc = R[:, :, 2]  # plane normal in the camera frame
    den = np.einsum("nk,nmk->nm", nc, d)
    lam = np.einsum("nk,nk->n", nc, t)[:, None] / np.where(np.abs(den) > 1e-12, den, 1e-12)
    Xc = lam[..., None] * d - t[:, None, :]
    Xw = np.einsum("nkj,nmk->nmj", R, Xc)  # R^T (x_c - t)
    s = np.where(pb.e_yfix, Xw[..., 0], Xw[..., 1])
    fixed = np.where(pb.e_yfix, Xw[..., 1], Xw[..., 0])
    bad = ~(lam > 0) | ~np.isfinite(s)
    pb.e_w = np.where(bad, 0.0, pb.e_w)
    st.s = np.where(bad, 0.0, s)[None]
    if pb.nl:
        st.lines = np.array([[np.median(fixed[(pb.e_line == j) & ~bad]) if np.any((pb.e_line == j) & ~bad) else 0.0
                              for j in range(pb.nl)]])


# ---------------------------------------------------------------------------------------- screening
def _duplicates(c: np.ndarray, idx: list[int], tol: float) -> list[tuple[int, str]]:
    """Views (among ``idx``) whose corners equal (exactly, or within ``tol`` px RMS) those of an earlier one."""
    out = []
    if len(idx) < 2:
        return out
    f = c[idx].reshape(len(idx), 8)
    if len(idx) <= 400:
        d2 = np.sum((f[:, None, :] - f[None, :, :]) ** 2, -1)
        close = d2 <= 8.0 * tol * tol
        if np.count_nonzero(close) == len(idx):  # only the diagonal
            return out
        d = np.sqrt(d2 / 8.0)
        pairs = np.argwhere(np.triu(close, 1))
    else:  # pragma: no cover - large inputs
        from scipy.spatial import cKDTree

        pairs = np.array(sorted(cKDTree(f).query_pairs(tol * np.sqrt(8.0))), dtype=int).reshape(-1, 2)
        d = None
    gone: set[int] = set()
    for a, b in pairs:
        if a in gone or b in gone:
            continue
        dab = float(np.sqrt(np.mean((f[a] - f[b]) ** 2))) if d is None else float(d[a, b])
        if dab == 0.0:
            why = f"exact duplicate of view {idx[a]} (identical corners)"
        else:
            why = (f"near-duplicate of view {idx[a]} (RMS corner difference {dab:.3g} px <= {tol:.3g} px: the same pose, "
                   "no new geometry; counting it twice would shrink the error bars)")
        out.append((idx[b], why))
        gone.add(b)
    return out


def _view_stats(fit: _Fit, pb: _Problem, Sinv: np.ndarray | None, Si: np.ndarray):
    """Per-view residual sum of squares, degrees of freedom ``m_i - 6 - tr(S^-1 S_i)`` (the view's rows minus
    its share of the hat matrix's trace) and p-value of the residual test (deletion F test of the view's
    ``rss_i / nu_i`` against the other views' pooled variance); trial 0.

    The test is relative to the other views, also when ``sigma_px`` is given: a chi-square test against a
    stated sigma that is too small rejected good views one after the other (7 of 12 views at 0.3 px noise
    with ``sigma_px = 0.05``); a misstated sigma is reported by a warning instead.

    ``rss_i`` is that of the last evaluated point (before the final, blind step: it differs by less than
    ``ftol`` of the cost)."""
    vw = fit.vw[0]
    on = vw > 0
    rss = fit.Ga[0, :, -1, -1]
    if not on.all() or not (vw == 1.0).all():
        rss = np.where(on, rss / np.where(on, vw * vw, 1.0), 0.0)
    m = 8.0 if not pb.edges else 8.0 + np.sum(pb.e_w > 0, -1)
    lev = 0.0 if Sinv is None else np.einsum("ij,nij->n", Sinv[0], Si[0])
    dof = np.where(on, np.maximum(m - 6.0 - lev, 0.0), 0.0)
    p = np.ones(len(vw))
    rest = dof.sum() - dof
    use = on & (dof > 0.05) & (rest > 0.5)
    den = (rss.sum() - rss) / np.where(rest > 0, rest, 1.0)
    F = (rss / np.where(dof > 0, dof, 1.0)) / np.where(den > 0, den, 1e-300)
    p[use] = special.fdtrc(dof[use], rest[use], F[use])
    return rss, dof, p


def _robust_fit(pb: _Problem, st0: _State, vw0: np.ndarray, k0, max_iter, max_change, rounds: int = 8):
    """Iteratively reweighted fit with one Cauchy weight per view, ``w_i = 1 / (1 + z_i / 9)``,
    ``z_i = rss_i / (nu_i s^2)``, ``nu_i = m_i - 6``, ``s^2`` the median of ``rss_i / nu_i`` over the views
    divided by the median of chi2(nu)/nu (robust, and independent of a stated sigma_px). Returns the fit and
    the weights."""
    m = np.full(vw0.shape[1], 8.0) + (np.sum(pb.e_w > 0, -1) if pb.edges else 0.0)
    nu = np.maximum(m - 6.0, 1.0)
    on = vw0[0] > 0
    w = on.astype(float)
    st = st0.copy()
    fit = None
    for _ in range(rounds):
        fit = _lm(pb, st, np.sqrt(w)[None], k0, max_iter, 1e-6, max_change)
        if fit.status[0] not in (_CONV, _MAXIT):
            return fit, w
        st = fit.st
        r = fit.r[0] / np.where(w > 0, np.sqrt(w), 1.0)[:, None]
        z = np.sum(r * r, -1) / nu
        nmed = float(np.median(nu[on]))
        s2 = max(float(np.median(z[on])) / (special.chdtri(nmed, 0.5) / nmed), 1e-300)
        wn = np.where(on, 1.0 / (1.0 + z / (9.0 * s2)), 0.0)
        if np.max(np.abs(wn - w)) < 0.01:
            w = wn
            break
        w = wn
    return fit, w


# ------------------------------------------------------------------------------------------ refine
def _causes(R: np.ndarray, ext: np.ndarray, kx: float, n: int) -> list[str]:
    """Words for why the views determine the intrinsics weakly."""
    out = []
    tilt = np.degrees(np.arccos(np.clip(np.abs(R[:, 2, 2]), 0.0, 1.0)))
    if np.max(tilt) < 15.0:
        out.append(f"views nearly fronto-parallel (largest tilt {np.max(tilt):.1f} deg)")
    roll = np.degrees(np.arctan2(R[:, 1, 0], R[:, 0, 0])) % 180.0
    spread = np.max(np.abs(((roll[:, None] - roll[None, :]) + 90.0) % 180.0 - 90.0)) if n > 1 else 0.0
    if spread < 10.0:
        out.append(f"all views have nearly the same roll (within {spread:.1f} deg)")
    med = float(np.sort(ext)[len(ext) // 2])
    ang = np.degrees(med / kx)
    if ang < 3.0:
        out.append(f"the rectangle spans only {ang:.2g} deg of the field of view (median extent {med:.0f} px)")
    if n < 6:
        out.append(f"only {n} views")
    return out


def _warnings(pb, st, alive, stderr, dfree, c_used, ext_used, s2, cond, edges, model, sig, s2_hat, dof_tot):
    kin = st.kin[0]
    warns: list[str] = []
    causes = None

    def cause():
        nonlocal causes
        if causes is None:
            cs = _causes(st.R[0][alive], ext_used, kin[0], int(alive.sum()))
            causes = "; ".join(cs) if cs else "no single cause found: these views and this noise determine it weakly"
        return causes

    for k in ("kx", "ky") if model == 4 else ("kx",):
        rel = stderr[k] / kin[0 if k == "kx" else 1]
        if rel > 0.05:
            warns.append(f"{cause()}: {k if model == 4 else 'k'} is determined only to +- {100 * rel:.0f} %")
    if model != 1:
        for k in ("u0", "v0"):
            if stderr[k] > 0.01 * kin[0]:
                warns.append(f"{cause()}: {k} is determined only to +- {stderr[k]:.3g} px")
    if pb.rho_free and stderr["aspect"] > 0.05 * st.rho[0]:
        warns.append(f"{cause()}: the aspect b/a is determined only to +- {100 * stderr['aspect'] / st.rho[0]:.0f} %")
    if dfree:
        rmax = float(np.max(np.hypot((c_used[..., 0] - kin[2]) / kin[0], (c_used[..., 1] - kin[3]) / kin[1])))
        for i in dfree:
            nm = _DIST_NAMES[i]
            disp = kin[0] * rmax ** (2 * i + 3) * stderr[nm]  # k1 moves a point by kx r^3 k1, k2 by kx r^5 k2
            if disp > max(0.1, np.sqrt(s2)):  # the distortion uncertainty exceeds the noise
                extra = "corners only: add edge points (straight sides) to determine it" if not edges else cause()
                warns.append(f"{nm} is weakly determined: +- {stderr[nm]:.3g} ({disp:.2g} px at the outermost corner; "
                             f"{extra})")
    if cond > 1e7:
        warns.append(f"the information matrix is near-singular (scaled condition number {cond:.2g})")
    if sig is not None and dof_tot >= 5:
        ratio = np.sqrt(s2_hat) / sig
        if ratio > np.sqrt(special.chdtri(dof_tot, 0.001) / dof_tot):
            warns.append(f"the residuals ({np.sqrt(s2_hat):.3g} px) are {ratio:.2g} times sigma_px = {sig:g}: the noise "
                         "is larger than stated or the model does not fit (distortion? not a rectangle?)")
    return warns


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


# --------------------------------------------------------------------------------- Cramer-Rao bound
def cramer_rao_bound(K: Intrinsics | np.ndarray, R: np.ndarray, t: np.ndarray, a: float, b: float,
                     sigma_px: float, model: int = 4, distortion: np.ndarray | None = None,
                     estimate_distortion: str = "none", edge_samples: int = 0,
                     edge_sigma_px: float | None = None, aspect_known: bool = False) -> dict[str, np.ndarray]:
    """First-order Cramer-Rao bound on the global unknowns of :func:`refine` (standard deviations).

    Parameters
    ----------
    K : Intrinsics or (4,) array
        The true camera.
    R, t : (..., n, 3, 3) and (..., n, 3) arrays
        True poses ``x_c = R x_w + t`` (2) of the rectangle in n views; leading dimensions are batched.
    a, b : float
        The rectangle's half-sides (mm).
    sigma_px : float
        i.i.d. Gaussian corner noise per coordinate (px).
    model : {1, 3, 4}
        The intrinsics estimated, as in :func:`refine`.
    distortion : array of up to 5 numbers, optional
        The true coefficients ``[k1, k2, p1, p2, k3]`` (default none).
    estimate_distortion : {"none", "k1", "k1k2"}
        Which coefficients are unknown, as in :func:`refine`.
    edge_samples : int
        Per view and side, that many edge points equally spaced inside the side (at ``-1 + 2 (j + 1) /
        (m + 1)`` of its length), each with normal noise ``edge_sigma_px``.
    edge_sigma_px : float, optional
        Their noise (default ``sigma_px``).
    aspect_known : bool
        The bound when ``b / a`` is known (as for ``cv2.calibrateCamera`` with metric corners).

    Returns
    -------
    dict
        ``"kx", "ky", "u0", "v0", "aspect"`` (and ``"k1"``, ``"k2"`` when estimated): standard deviations of
        shape ``(...)`` (floats without leading dimensions; 0 for what is fixed), and ``"cov"`` (..., g, g).

    Raises
    ------
    InputError
        Malformed input, or a point behind the camera.
    DegenerateGeometryError
        The information is singular (intrinsics not observable from these views).

    Notes
    -----
    The unknowns are those of :func:`refine` (the rectangle's size is not known), so this is the limit of any
    unbiased estimator from the same observations. ``sigma^2 S^-1`` with ``S`` the Schur complement of the
    block-diagonal pose part of ``J^T J``, with the Jacobian of the refinement at the truth.

    References
    ----------
    Kay, *Fundamentals of Statistical Signal Processing: Estimation Theory*, 1993, ch. 3 (the bound);
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, eqs. (1)-(3) (the measurement model).

    Examples
    --------
    >>> from study import Intrinsics, cramer_rao_bound, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=12, seed=1)
    >>> crb = cramer_rao_bound(v.camera, v.R, v.t, v.a, v.b, sigma_px=0.2)   # standard deviations (px)
    >>> bool(0 < crb["kx"] < 0.01 * 2499.9), bool(0 < crb["u0"] < 20)
    (True, True)
    """
    model = check_model(model)
    k4 = _as_k4(K, "K")
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    if R.ndim < 3 or R.shape[-2:] != (3, 3) or t.shape != R.shape[:-1]:
        raise InputError(f"R, t: expected shapes (..., n, 3, 3) and (..., n, 3), got {list(R.shape)}, {list(t.shape)}")
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        raise InputError("R, t: contain a non-finite number")
    if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
        raise InputError(f"a, b: expected positive half-sides, got {a!r}, {b!r}")
    if not (np.isfinite(sigma_px) and sigma_px >= 0):
        raise InputError(f"sigma_px: expected a non-negative number, got {sigma_px!r}")
    dfree, _ = _distortion_spec(estimate_distortion)
    dist = as_coefficients(distortion)
    n = R.shape[-3]
    if n < {4: 4, 3: 3, 1: 1}[model]:
        raise DegenerateGeometryError(f"R: {n} views cannot determine model {model}")
    lead = R.shape[:-3]
    Tn = int(np.prod(lead)) if lead else 1
    Rf = R.reshape(Tn, n, 3, 3)
    tf = t.reshape(Tn, n, 3) / a
    rho = b / a
    pb = _Problem(c=np.zeros((Tn, n, 4, 2)), model=model, dfree=dfree, dist_on=bool(dfree) or bool(np.any(dist)),
                  rho_free=not aspect_known)
    st = _State(np.broadcast_to(k4, (Tn, 4)).astype(float).copy(), np.full(Tn, rho), np.broadcast_to(dist, (Tn, 5)).copy(),
                np.zeros((Tn, 0)), Rf, tf)
    m = int(edge_samples)
    if m > 0:
        ratio = (edge_sigma_px / sigma_px) if (edge_sigma_px is not None and sigma_px > 0) else 1.0
        sv = -1.0 + 2.0 * (np.arange(m) + 1) / (m + 1)
        yfix = np.concatenate([np.full(m, sd[0]) for sd in _SIDES])
        base = np.concatenate([np.full(m, sd[1]) for sd in _SIDES])
        rc = np.concatenate([np.full(m, sd[2]) for sd in _SIDES])
        s = np.concatenate([sv, sv * rho, sv, sv * rho])  # free coordinate along each side (y scaled by rho)
        me = 4 * m
        pb.e_obs = np.zeros((n, me, 2))
        pb.e_yfix = np.broadcast_to(yfix, (n, me)).astype(bool)
        pb.e_base = np.broadcast_to(base, (n, me)).copy()
        pb.e_rc = np.broadcast_to(rc, (n, me)).copy()
        pb.e_line = np.full((n, me), -1)
        pb.e_w = np.full((n, me), 1.0 / ratio)
        pb.e_onehot = np.zeros((n, me, 0))
        st.s = np.broadcast_to(s, (Tn, n, me)).copy()
    vw = np.ones((Tn, n))
    Ja, ok, _ = _evaluate(pb, st, vw)
    if not np.all(ok):
        raise InputError("R, t: a rectangle point lies behind the camera")
    S, _, C = _information(_gram(Ja), vw)
    cov, iok, why, _, _ = _covariance(S, C)
    if not np.all(iok):
        bad = int(np.flatnonzero(~iok)[0])
        where = f"; trial {list(np.unravel_index(bad, lead))}" if lead else ""
        raise DegenerateGeometryError(f"geometry: the Fisher information is singular (intrinsics not observable "
                                      f"from these views: {why}{where})")
    cov = cov * sigma_px ** 2
    d = np.sqrt(np.clip(np.einsum("tii->ti", cov), 0.0, None)).reshape(lead + (-1,))
    cov = cov.reshape(lead + cov.shape[-2:])
    res = _named_sd(d, model, dfree, pb.rho_free)
    if not lead:
        res = {k: float(v) for k, v in res.items()}
    res["cov"] = cov
    return res
