"""The refinement's problem (:mod:`study.geometry.refine`): the measurement model (the paper's (1)-(3) with
OpenCV's lens distortion), its unknowns and their state, the start (each view's homography, (12) and (4)-(11)), and
the weighted residuals with their analytic Jacobian, corners and edge points, vectorized over views and trials."""
from __future__ import annotations

from dataclasses import dataclass, field

import math

import numpy as np

from study.geometry.distortion import undistort_normalized

_S = np.array([1.0, -1.0, -1.0, 1.0])
_T = np.array([1.0, 1.0, -1.0, -1.0])
_NQ = {4: 4, 3: 3, 1: 1}
_INTR_NAMES = {4: ("kx", "ky", "u0", "v0"), 3: ("k", "u0", "v0"), 1: ("k",)}
_DIST_FREE = {"none": (), "k1": (0,), "k1k2": (0, 1)}
_DIST_NAMES = ("k1", "k2", "p1", "p2", "k3")


# ------------------------------------------------------------------------------------------ geometry
_SKC = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])  # [c]x = c[_SKC] * _SKS
_SKS = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
_EYE3 = np.eye(3)
_ROT_A, _ROT_B = np.array([1, 2, 0]), np.array([2, 0, 1])  # (a x b)_k = a[A_k] b[B_k] - a[B_k] b[A_k]
_PM = np.array([[1.0, 1.0], [1.0, -1.0]])


def _cayley(w: np.ndarray) -> np.ndarray:
    """Rotation ``(I - C)^-1 (I + C) = I + 2 / (1 + |c|^2) (C + C^2)`` with ``C = [w / 2]x`` (..., 3, 3).

    The pose update ``R <- cayley(w) R``: an exact rotation for every ``w`` and ``exp([w]x) + O(|w|^3)``,
    so its derivative at ``w = 0`` is the ``d x_c / d w = -[R X]x`` of the Jacobian."""
    c = 0.5 * w
    C = c[..., _SKC] * _SKS  # [c]x (the diagonal c_0 * 0)
    f = 2.0 / (1.0 + np.einsum("...i,...i->...", c, c))
    return _EYE3 + f[..., None, None] * (C + C @ C)


# (12) and (4)-(11) as constant matrices on the corners [u1, v1, ..., u4, v4]: columns a11, a12, a21, a22, r1, r2
_HM = np.array([[1, 1, 0, 0, -1, 0], [0, 0, 1, 1, 0, -1], [1, -1, 0, 0, 1, 0], [0, 0, 1, -1, 0, 1],
                [-1, -1, 0, 0, -1, 0], [0, 0, -1, -1, 0, -1], [-1, 1, 0, 0, 1, 0], [0, 0, -1, 1, 0, 1]], float)
_HW = np.array([[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, -1.0, 1.0], [1.0, 1.0, -1.0, -1.0]])  # w_i = [1, m31, m32] . col
_HDA, _HDB, _HDS = np.array([0, 2, 0, 2]), np.array([1, 3, 1, 3]), np.array([1.0, 1.0, -1.0, -1.0])
_HNA, _HNB, _HNC, _HND = np.array([4, 0]), np.array([3, 5]), np.array([1, 2]), np.array([5, 4])
_HQ = 0.25 * np.array([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [-1.0, -1.0, 1.0], [1.0, -1.0, 1.0]])  # -> m'11, m'12, m'14


def _homographies(c: np.ndarray):
    """``H'`` (..., 3, 3) with ``[u, v, 1] ~ H' [s, t, 1]`` for the corners (s, t) = (+-1, +-1) of P1..P4, ``ok``
    (...,): a non-degenerate convex quadrilateral in the order P1..P4, and the extent ``sqrt(area)`` (px).

    (12): ``[[a11, a12], [a21, a22]] [m'31, m'32] = [r1, r2]`` with ``a11 = u1 - u3 + u2 - u4``,
    ``a12 = u1 - u3 - u2 + u4`` (likewise for v) and ``r = (u2 + u4) - (u1 + u3)``; then ``w_i = 1 + s_i m'31 +
    t_i m'32 > 0`` (the corner's depth / m34: all in front of the camera) and ``m'11, m'12, m'14`` (row u;
    likewise row v) by the least squares of (4)-(11) (the derivation is in :mod:`study.geometry.calibration`). The
    quadrilateral's area is ``|(P1 - P3) x (P2 - P4)| / 2 = |det| / 4``."""
    a = c.reshape(c.shape[:-2] + (8,)) @ _HM
    a11, a12, a21, a22 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    det = a11 * a22 - a12 * a21
    adet = np.abs(det)
    ext = np.sqrt(0.25 * adet)
    # the diagonals (a11 + a12) / 2 = P1 - P3 etc.: degenerate when their cross product vanishes relative to them
    dg = a[..., _HDA] + _HDS * a[..., _HDB]  # a11 + a12, a21 + a22, a11 - a12, a21 - a22
    dg *= dg
    good = adet > 5e-10 * np.sqrt((dg[..., 0] + dg[..., 1]) * (dg[..., 2] + dg[..., 3]))
    m = np.empty(c.shape[:-2] + (3,))
    m[..., 0] = 1.0
    num = a[..., _HNA] * a[..., _HNB] - a[..., _HNC] * a[..., _HND]  # r1 a22 - a12 r2, a11 r2 - a21 r1 (Cramer)
    if good.all():
        m[..., 1:] = num / det[..., None]
    else:
        m[..., 1:] = np.where(good[..., None], num / np.where(good, det, 1.0)[..., None], 0.0)
    w = m @ _HW  # (..., 4)
    good &= (w > 0).all(-1)
    H = np.empty(c.shape[:-2] + (3, 3))
    H[..., :2, :] = (w[..., None, :] * c.swapaxes(-1, -2)) @ _HQ
    H[..., 2, :2] = m[..., 1:]
    H[..., 2, 2] = 1.0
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
    G[..., :2, :] = (H[..., :2, :] - k4[:, None, 2:, None] * H[..., 2:, :]) / k4[:, None, :2, None]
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
    Rm[..., 2] = r1[..., _ROT_A] * r2[..., _ROT_B] - r1[..., _ROT_B] * r2[..., _ROT_A]  # r3 = r1 x r2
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
    reference: bool = False  # True: evaluate with _evaluate_general also without edge points (tests)
    # edge points (single problem only; T == 1): (n, me) arrays; None when absent
    e_obs: np.ndarray | None = None  # (n, me, 2)
    e_yfix: np.ndarray | None = None  # True: the line is y_w = c (parallel to X), the point's free coordinate is x_w
    e_base: np.ndarray | None = None
    e_rc: np.ndarray | None = None  # coefficient of rho in the fixed coordinate
    e_line: np.ndarray | None = None  # extra line index, -1 for the sides
    e_w: np.ndarray | None = None  # sqrt weight (0 = padding)
    e_onehot: np.ndarray | None = None  # (n, me, nl)

    def __post_init__(self):
        self.q = _NQ[self.model]
        self.ct = np.swapaxes(self.c, -1, -2)  # corners per coordinate (T, n, 2, 4)

    @property
    def g(self) -> int:
        return self.q + self.rho_free + len(self.dfree) + self.nl

    def jtmpl(self, name: str, shape: tuple) -> np.ndarray:
        """A fresh copy of the constant template ``name`` of :func:`_evaluate_corners` (filled once per shape)."""
        key = (name, shape)
        a = self.tmpl.get(key)
        if a is None:
            a = np.zeros(shape)
            if name == "B":
                a[..., 0, 0] = a[..., 1, 1] = 1.0
            elif name == "ok":
                a = np.ones(shape, dtype=bool)
            elif self.model != 1:
                a[..., 0, self.q - 2] = a[..., 1, self.q - 1] = 1.0
            self.tmpl[key] = a
        return a.copy()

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


def _evaluate(pb: _Problem, st: _State, vw: np.ndarray, vflags: tuple[bool, bool] | None = None):
    """Weighted Jacobian and residuals ``Ja = [J | r] (T, n, m, 6 + g + 1)``, per-view feasibility ``ok (T, n)``
    and the updated edge positions ``s`` (None without edge points): :func:`_evaluate_corners` for corners only
    and no distortion (the common case, in fewer array operations), else :func:`_evaluate_general` (both the
    same model; the problem's ``reference`` flag forces the general one, which the tests compare). ``vflags``:
    see :func:`_evaluate_corners`."""
    if pb.edges or pb.reference or pb.dist_on:
        return _evaluate_general(pb, st, vw)
    return _evaluate_corners(pb, st, vw, vflags)


_SKN = -_SKS  # -[p]x = p[_SKC] * _SKN
_ST = np.array([_S, _T])
_DI = np.array([0, 1])  # the corners' world coordinates [S_j; T_j] (the second row scaled by rho)


def _evaluate_corners(pb: _Problem, st: _State, vw: np.ndarray, vflags: tuple[bool, bool] | None = None):
    """:func:`_evaluate_general` for corners only (no edge points, no distortion), with the Jacobian's rows
    assembled from whole blocks: per corner the image motion per unit camera coordinate ``M = d (u, v) / d x_c =
    diag(kx, ky) / z [[1, 0, -x], [0, 1, -y]]`` (2 x 3), the rotation and aspect columns ``M [-[R X]x | R[:, 1]
    T_j]`` in one product, the translation columns ``M``, the intrinsics' columns and the residual, joined in
    one concatenation. Same columns, rows and weights. ``vflags``: ``(vw all one, vw all non-zero)`` when the
    caller knows them."""
    R, t = st.R, st.t
    Tn, n = R.shape[:2]
    kin = st.kin
    if Tn == 1:
        XT = _ST.copy()
        XT[1] *= st.rho[0]
    else:
        XT = np.broadcast_to(_ST, (Tn, 1, 2, 4)).copy()
        XT[:, :, 1] *= st.rho[:, None, None]
    P = R[..., :2] @ XT  # R X (T, n, 3, 4)
    Xc = P + t[..., None]
    zc = Xc[..., 2, :]
    allone, nonzero = vflags if vflags is not None else ((vw == 1.0).all(), bool(vw.all()))
    if nonzero and np.minimum.reduce(zc, None) > 0:
        ok = pb.jtmpl("ok", (Tn, n))
        iz = 1.0 / zc
    else:
        pos = zc > 0
        ok = pos.all(2) if nonzero else (pos | (vw[..., None] == 0)).all(2)
        iz = 1.0 / np.where(pos, zc, 1.0)
    if not (kin[0, 0] > 0 and kin[0, 1] > 0 and st.rho[0] > 0 if Tn == 1
            else min(float(kin[:, :2].min()), float(st.rho.min())) > 0):
        ok &= ((kin[:, :2] > 0).all(1) & (st.rho > 0))[:, None]
    xy = Xc[..., :2, :] * iz[..., None, :]  # (T, n, 2, 4)
    kz = kin[:, None, :2, None] * iz[..., None, :]  # kx / z, ky / z
    r = xy * kin[:, None, :2, None] + kin[:, None, 2:, None] - pb.ct  # residuals (T, n, 2, 4)
    xyp, kzp = xy.swapaxes(-1, -2), kz.swapaxes(-1, -2)  # per corner (T, n, 4, 2)
    B = pb.jtmpl("B", (Tn, n, 4, 2, 3))  # [[1, 0, -x], [0, 1, -y]]
    np.negative(xyp, out=B[..., 2])
    M = B * kzp[..., None]  # d (u, v) / d x_c (T, n, 4, 2, 3)
    q = pb.q
    Pp = P.swapaxes(-1, -2)  # (T, n, 4, 3)
    if pb.rho_free:  # [-[P]x | R[:, 1] T_j]
        A = np.empty((Tn, n, 4, 3, 4))
        np.multiply(Pp[..., _SKC], _SKN, out=A[..., :3])
        np.multiply(R[:, :, None, :, 1], _T[:, None], out=A[..., 3])
    else:
        A = Pp[..., _SKC] * _SKN
    WA = M @ A  # the rotation (and aspect) columns
    Jk = pb.jtmpl("K", (Tn, n, 4, 2, q))  # intrinsics: model 4 [[x, 0, 1, 0], [0, y, 0, 1]], 3 [[x, 1, 0], [y, 0, 1]]
    if pb.model == 4:
        Jk[..., _DI, _DI] = xyp
    else:
        Jk[..., 0] = xyp
    parts = [WA[..., :3], M, Jk] + ([WA[..., 3:]] if pb.rho_free else []) + [r.swapaxes(-1, -2)[..., None]]
    Ja = np.concatenate(parts, -1).reshape(Tn, n, 8, 7 + pb.g)
    if not allone:
        Ja = Ja * vw[..., None, None]
    if not math.isfinite(float(np.add.reduce(r, None))):
        ok &= np.isfinite(Ja[..., -1]).all(2)
    return Ja, ok, None


def _evaluate_general(pb: _Problem, st: _State, vw: np.ndarray):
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
    return Ja.swapaxes(-1, -2) @ Ja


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


# ------------------------------------------------------------------------------------------- edges
_SIDES = ((True, 0.0, 1.0), (False, -1.0, 0.0), (True, 0.0, -1.0), (False, 1.0, 0.0))  # (y fixed, base, rho coef)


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
