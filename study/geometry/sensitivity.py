"""First-order error models of Sec. VI: line pose (48)-(59) and cross-ratio distance (60)-(69).

Line pose (Sec. VI-A). With ``P_c1i = [x', y', 1]`` of (30) and ``1P_2i = R_12 P_c2i`` of (33), put
``c = P11 x P12`` and ``c' = 1P21 x 1P22`` (the coefficients of (32) and (34)). Then (50) is
``a = (c_x, c_y, -c_z)``, ``b = (c'_x, c'_y, -c'_z)`` and (48) reads ``a1 Lx + a2 Ly = a3``,
``b1 Lx + b2 Ly = b3`` with ``Lx = L_x/L_z``, ``Ly = L_y/L_z``; (49) is Cramer's rule with
``D = a1 b2 - a2 b1``.

Partial derivatives, derived again because the printed (52)-(53) are damaged. Differentiating
``A [Lx, Ly]^T = [a3, b3]^T`` with ``A = [[a1, a2], [b1, b2]]`` gives ``dL = A^-1 (dr - dA L)``, so::

    dLx/da = [-Lx b2, -Ly b2,  b2] / D      dLx/db = [ Lx a2,  Ly a2, -a2] / D
    dLy/da = [ Lx b1,  Ly b1, -b1] / D      dLy/db = [-Lx a1, -Ly a1,  a1] / D

(the legible parts of (52) agree). For the image coordinates, ``dP_c1i/du_1i = [1/kx1, 0, 0]``,
``dP_c1i/dv_1i = [0, 1/ky1, 0]``, ``d 1P_2i/du_2i = R_12[:, 0]/kx2``, ``d 1P_2i/dv_2i = R_12[:, 1]/ky2``
and ``dc = dP11 x P12 + P11 x dP12``. With ``R_12 = I`` this gives the nonzero terms of (53):
``da1/dv11 = 1/ky1, da1/dv12 = -1/ky1, da2/du11 = -1/kx1, da2/du12 = 1/kx1, da3/du11 = -P12y/kx1,
da3/du12 = P11y/kx1, da3/dv11 = P12x/ky1, da3/dv12 = -P11x/ky1`` and the same for b with camera 2.

Pixel coordinates are ordered ``(u11, v11, u12, v12, u21, v21, u22, v22)`` throughout (first index:
camera, second: point).

Cross ratio (Sec. VI-B). ``F`` of (60) is linear in ``d_ed``, so (43) has a closed-form solution, the one
of :mod:`study.geometry.cross_ratio` that the control law uses too. The partials (61)-(66) are derived again; (61) as printed repeats a term.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from study.errors import DegenerateGeometryError, InputError
from study.geometry.camera import C1, C2, ArrayLike, Intrinsics, as_k
from study.geometry.cross_ratio import cross_ratio_distance
from study.geometry.pose import rays
from study.geometry.so3 import cross

#: |D| = |a1 b2 - a2 b1| below this (relative to |a||b|) makes (49) singular.
DET_TOL = 1e-12

PIXEL_ORDER = ("u11", "v11", "u12", "v12", "u21", "v21", "u22", "v22")

# The worked example of Sec. VI-A (C1/C2 as printed, feature points in pixels).
EXAMPLE_POINTS1 = np.array([[52.0, 247.0], [221.0, 194.0]])
EXAMPLE_POINTS2 = np.array([[400.0, 242.0], [566.0, 186.0]])


# ------------------------------------------------------------------------------------------- (48)-(50)
def _rays_both(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike, K2: Intrinsics | ArrayLike,
               R_12: ArrayLike | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p1 = np.asarray(points1, dtype=float)
    p2 = np.asarray(points2, dtype=float)
    for p, nm in ((p1, "points1"), (p2, "points2")):
        if p.shape[-2:] != (2, 2):
            raise InputError(f"{nm}: expected shape [..., 2, 2], got {list(p.shape)}")
        if not np.all(np.isfinite(p)):
            raise InputError(f"{nm}: contains a non-finite number")
    R = np.eye(3) if R_12 is None else np.asarray(R_12, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise InputError(f"R_12: expected shape [..., 3, 3], got {list(R.shape)}")
    P1 = rays(p1, K1)
    P2 = np.einsum("...ij,...pj->...pi", R, rays(p2, K2))
    return P1, P2, R


def line_coefficients(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                      K2: Intrinsics | ArrayLike, R_12: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``a = [a1, a2, a3]``, ``b = [b1, b2, b3]`` of (50) (..., 3) in general form (any ``R_12``).

    ``a = (c_x, c_y, -c_z)`` with ``c = P11 x P12`` (P_z = 1 from (30)), ``b`` likewise from
    ``1P21 x 1P22`` of (33); ``R_12=None`` is the special case ``1R2 = I`` of the text.
    """
    P1, P2, _ = _rays_both(points1, points2, K1, K2, R_12)
    c1 = cross(P1[..., 0, :], P1[..., 1, :])
    c2 = cross(P2[..., 0, :], P2[..., 1, :])
    sgn = np.array([1.0, 1.0, -1.0])
    return c1 * sgn, c2 * sgn


def line_ratios(a: ArrayLike, b: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(Lx, Ly)`` of (49) from a, b (..., 3); raises when ``D = a1 b2 - a2 b1`` vanishes."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    D = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    scale = np.linalg.norm(a[..., :2], axis=-1) * np.linalg.norm(b[..., :2], axis=-1)
    if np.any(~(np.abs(D) > DET_TOL * scale)):
        raise DegenerateGeometryError("line_ratios: a1 b2 - a2 b1 = 0: (32) and (34) are dependent, or the "
                                      "line is perpendicular to the optical axis (L_z = 0)")
    Lx = (a[..., 2] * b[..., 1] - a[..., 1] * b[..., 2]) / D
    Ly = (a[..., 0] * b[..., 2] - a[..., 2] * b[..., 0]) / D
    return Lx, Ly


def direction_from_ratios(Lx: ArrayLike, Ly: ArrayLike) -> np.ndarray:
    """Unit line pose ``1L_p12`` (..., 3) from ``Lx, Ly``, eq. (56) (``L_z > 0``)."""
    Lx = np.asarray(Lx, dtype=float)
    Ly = np.asarray(Ly, dtype=float)
    n = np.sqrt(Lx**2 + Ly**2 + 1.0)
    return np.stack([Lx / n, Ly / n, 1.0 / n], axis=-1)


def direction_error(Lx: ArrayLike, Ly: ArrayLike, dLx: ArrayLike, dLy: ArrayLike) -> np.ndarray:
    """``[dL12x, dL12y, dL12z]`` (..., 3) caused by ``dLx, dLy``, eq. (57) (the differential of (56))."""
    Lx, Ly, dLx, dLy = (np.asarray(x, dtype=float) for x in (Lx, Ly, dLx, dLy))
    n3 = (Lx**2 + Ly**2 + 1.0) ** 1.5
    return np.stack([((1 + Ly**2) * dLx - Lx * Ly * dLy) / n3,
                     ((1 + Lx**2) * dLy - Lx * Ly * dLx) / n3,
                     -(Lx * dLx + Ly * dLy) / n3], axis=-1)


def ratio_partials(a: ArrayLike, b: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``d(Lx, Ly)/da`` and ``d(Lx, Ly)/db``, each (..., 2, 3): the corrected (52) (module docstring)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    Lx, Ly = line_ratios(a, b)
    D = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    a1, a2, b1, b2 = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    dA = np.stack([np.stack([-Lx * b2, -Ly * b2, b2], -1), np.stack([Lx * b1, Ly * b1, -b1], -1)], -2)
    dB = np.stack([np.stack([Lx * a2, Ly * a2, -a2], -1), np.stack([-Lx * a1, -Ly * a1, a1], -1)], -2)
    return dA / D[..., None, None], dB / D[..., None, None]


def coefficient_partials(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                         K2: Intrinsics | ArrayLike, R_12: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``da/d(u1j, v1j)`` (..., 3, 4) and ``db/d(u2j, v2j)`` (..., 3, 4): the corrected (53), general R_12.

    Columns ordered ``(u_i1, v_i1, u_i2, v_i2)`` for camera i. ``a`` does not depend on camera 2's
    pixels nor ``b`` on camera 1's (the "most terms are zero" of the text).
    """
    P1, P2, R = _rays_both(points1, points2, K1, K2, R_12)
    k1 = as_k(K1)
    k2 = as_k(K2)
    sgn = np.array([1.0, 1.0, -1.0])

    def block(P: np.ndarray, t_u: np.ndarray, t_v: np.ndarray) -> np.ndarray:
        # dc/dp for c = P_1 x P_2: point 1 moves by t: t x P_2; point 2 moves: P_1 x t
        cols = [cross(t_u, P[..., 1, :]), cross(t_v, P[..., 1, :]),
                cross(P[..., 0, :], t_u), cross(P[..., 0, :], t_v)]
        return np.stack(cols, axis=-1) * sgn[:, None]

    e = np.eye(3)
    tu1 = np.broadcast_to(e[0] / k1[..., 0:1], P1.shape[:-2] + (3,))
    tv1 = np.broadcast_to(e[1] / k1[..., 1:2], P1.shape[:-2] + (3,))
    tu2 = R[..., :, 0] / k2[..., 0:1]
    tv2 = R[..., :, 1] / k2[..., 1:2]
    tu2 = np.broadcast_to(tu2, P2.shape[:-2] + (3,))
    tv2 = np.broadcast_to(tv2, P2.shape[:-2] + (3,))
    return block(P1, tu1, tv1), block(P2, tu2, tv2)


def line_pose_jacobian(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                       K2: Intrinsics | ArrayLike, R_12: ArrayLike | None = None) -> np.ndarray:
    """``d(Lx, Ly)/d(u11, v11, u12, v12, u21, v21, u22, v22)`` (..., 2, 8): (51) with (52)-(53) in
    general form (separate ``kx, ky`` per camera, any ``R_12``)."""
    a, b = line_coefficients(points1, points2, K1, K2, R_12)
    dLa, dLb = ratio_partials(a, b)
    da, db = coefficient_partials(points1, points2, K1, K2, R_12)
    return np.concatenate([dLa @ da, dLb @ db], axis=-1)


def line_pose_error(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                    K2: Intrinsics | ArrayLike, delta: ArrayLike, R_12: ArrayLike | None = None) -> np.ndarray:
    """First-order ``[dLx, dLy]`` (..., 2) of pixel errors ``delta`` (..., 8), eq. (51)."""
    J = line_pose_jacobian(points1, points2, K1, K2, R_12)
    return np.einsum("...ij,...j->...i", J, np.asarray(delta, dtype=float))


def direction_jacobian(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                       K2: Intrinsics | ArrayLike, R_12: ArrayLike | None = None) -> np.ndarray:
    """``d(1L_p12)/d(pixels)`` (..., 3, 8): (57) composed with (51). Its Frobenius norm times the pixel
    noise sigma is the predicted RMS direction error (radians) for independent noise."""
    a, b = line_coefficients(points1, points2, K1, K2, R_12)
    Lx, Ly = line_ratios(a, b)
    J = line_pose_jacobian(points1, points2, K1, K2, R_12)
    G = np.stack([direction_error(Lx, Ly, 1.0, 0.0), direction_error(Lx, Ly, 0.0, 1.0)], axis=-1)  # (...,3,2)
    return G @ J


def approx_coefficients(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                        K2: Intrinsics | ArrayLike, k: float) -> np.ndarray:
    """Coefficients (2, 8) of eq. (55): (54) with ``1R2 = I`` and kx1 = ky1 = kx2 = ky2 = k (printed form).

    Row 0 multiplies the pixel errors for dLx: ``[(Ly - P12y) b2, (P12x - Lx) b2, (P11y - Ly) b2,
    (Lx - P11x) b2, (1P22y - Ly) a2, (Lx - 1P22x) a2, (Ly - 1P21y) a2, (1P21x - Lx) a2] / (D k)``; row 1
    likewise for dLy. (This reorders (55) into ``PIXEL_ORDER``.)
    """
    a, b = line_coefficients(points1, points2, K1, K2, None)
    Lx, Ly = line_ratios(a, b)
    P1, P2, _ = _rays_both(points1, points2, K1, K2, None)
    P11x, P11y = P1[..., 0, 0], P1[..., 0, 1]
    P12x, P12y = P1[..., 1, 0], P1[..., 1, 1]
    P21x, P21y = P2[..., 0, 0], P2[..., 0, 1]
    P22x, P22y = P2[..., 1, 0], P2[..., 1, 1]
    a1, a2, b1, b2 = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    D = a1 * b2 - a2 * b1
    rx = [(Ly - P12y) * b2, (P12x - Lx) * b2, (P11y - Ly) * b2, (Lx - P11x) * b2,
          (P22y - Ly) * a2, (Lx - P22x) * a2, (Ly - P21y) * a2, (P21x - Lx) * a2]
    ry = [(P12y - Ly) * b1, (Lx - P12x) * b1, (Ly - P11y) * b1, (P11x - Lx) * b1,
          (Ly - P22y) * a1, (P22x - Lx) * a1, (P21y - Ly) * a1, (Lx - P21x) * a1]
    return np.stack([np.stack(rx, -1), np.stack(ry, -1)], -2) / (D * k)[..., None, None]


def case1_error(e_uv: float, k: float) -> tuple[float, float]:
    """Eq. (58): all eight pixel errors equal to ``e_uv`` give ``dLx = dLy = e_uv / k`` under (55).

    Proof: summing the coefficients of (55) leaves ``[(P11y - P12y) b2 - (P21y - P22y) a2] / (D k) = 1``.
    """
    return e_uv / k, e_uv / k


CASE2_PATTERN = np.array([1, 1, -1, -1, -1, -1, 1, 1], dtype=float)  # (du11,dv11,du12,...): case 2 signs


def case2_error(points1: ArrayLike, points2: ArrayLike, K1: Intrinsics | ArrayLike,
                K2: Intrinsics | ArrayLike, e_u: float, e_v: float, k: float) -> tuple[float, float]:
    """Eq. (59) as printed: ``du11 = -du12 = e_u``, ``du21 = -du22 = -e_u`` (v likewise), ``1R2 = I``.

    ``dLx = [2Ly(a2+b2)e_u - (P12y+P11y)b2 e_u - (1P22y+1P21y)a2 e_u + (P12x+P11x)b2 e_v
    - 2Lx(a2+b2)e_v + (1P21x+1P22x)a2 e_v] / (D k)``; ``dLy`` with ``a1, b1`` and opposite signs.
    It equals :func:`approx_coefficients` applied to the case-2 pattern (checked in the tests).
    """
    a, b = line_coefficients(points1, points2, K1, K2, None)
    Lx, Ly = line_ratios(a, b)
    P1, P2, _ = _rays_both(points1, points2, K1, K2, None)
    P11, P12, P21, P22 = P1[..., 0, :], P1[..., 1, :], P2[..., 0, :], P2[..., 1, :]
    a1, a2, b1, b2 = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    D = a1 * b2 - a2 * b1
    sy1, sx1 = P12[..., 1] + P11[..., 1], P12[..., 0] + P11[..., 0]
    sy2, sx2 = P22[..., 1] + P21[..., 1], P21[..., 0] + P22[..., 0]
    dLx = (2 * Ly * (a2 + b2) * e_u - sy1 * b2 * e_u - sy2 * a2 * e_u + sx1 * b2 * e_v
           - 2 * Lx * (a2 + b2) * e_v + sx2 * a2 * e_v) / (D * k)
    dLy = (-2 * Ly * (a1 + b1) * e_u + sy1 * b1 * e_u + sy2 * a1 * e_u - sx1 * b1 * e_v
           + 2 * Lx * (a1 + b1) * e_v - sx2 * a1 * e_v) / (D * k)
    return dLx, dLy


def line_example(k: float | None = None, e_uv: float = 0.1) -> dict[str, Any]:
    """All printed quantities of the Sec. VI-A worked example, recomputed.

    Assumptions that reproduce the printed digits: P from (30) with ``P_z = 1``, ``1R2 = I`` (the text's
    special case), (59) with ``k = kx1 = 2499.9`` (``k=None``) and ``e_u = e_v = 0.1`` px, (57) at the
    computed ``Lx, Ly``. Also returns the general first-order (51) of the case-2 pattern and its
    worst case ``sum |J| e`` for comparison.
    """
    k = C1.kx if k is None else k
    a, b = line_coefficients(EXAMPLE_POINTS1, EXAMPLE_POINTS2, C1, C2)
    Lx, Ly = line_ratios(a, b)
    L = direction_from_ratios(Lx, Ly)
    dLx, dLy = case2_error(EXAMPLE_POINTS1, EXAMPLE_POINTS2, C1, C2, e_uv, e_uv, k)
    dL = direction_error(Lx, Ly, dLx, dLy)
    J = line_pose_jacobian(EXAMPLE_POINTS1, EXAMPLE_POINTS2, C1, C2)
    gen = J @ (CASE2_PATTERN * e_uv)
    return {"a": a, "b": b, "Lx": float(Lx), "Ly": float(Ly), "L": L, "dLx": float(dLx), "dLy": float(dLy),
            "dL": dL, "k": k, "general_dL": gen, "worst_dL": np.abs(J).sum(-1) * e_uv, "jacobian": J}


# ------------------------------------------------------------------------------------------- (60)-(69)
def _cr(*xs: ArrayLike) -> list[np.ndarray]:
    out = [np.asarray(x, dtype=float) for x in xs]
    for x in out:
        if not np.all(np.isfinite(x)):
            raise InputError("cross ratio: a distance is not a finite number")
    return out


def cross_ratio_F(d_em_prev: ArrayLike, d_em: ArrayLike, d_ed: ArrayLike, r_prev: ArrayLike, r: ArrayLike,
                  r_de: ArrayLike) -> np.ndarray:
    """Left side ``F`` of (60): ``(dm' + dm)(dm + dd)(r' + r + rd) r - (dm' + dm + dd) dm (r' + r)(r + rd)``,
    with ``dm' = d_em^{i-1}``, ``dm = d_em^i``, ``dd = d_ed1^i``, ``r' = r_e1^{i-1}``, ``r = r_e1^i``,
    ``rd = r_de1^i``. Zero when the cross ratio (43) holds."""
    dm1, dm, dd, r1, r, rd = _cr(d_em_prev, d_em, d_ed, r_prev, r, r_de)
    return (dm1 + dm) * (dm + dd) * (r1 + r + rd) * r - (dm1 + dm + dd) * dm * (r1 + r) * (r + rd)


def cross_ratio_partials(d_em_prev: ArrayLike, d_em: ArrayLike, d_ed: ArrayLike, r_prev: ArrayLike,
                         r: ArrayLike, r_de: ArrayLike) -> dict[str, np.ndarray]:
    """Partials of ``F`` (60), derived again; keys ``d_ed, r, r_prev, r_de, d_em_prev, d_em``:

    (61) ``dF/ddd = dm' r (r' + r + rd) - dm r' rd``  (the printed (61) repeats the term ``dm' r r``);
    (62) ``dF/dr = dm' dd (r' + 2r + rd)``; (63) ``dF/dr' = dm' dd r - dm' dm rd - dm^2 rd - dd dm rd``;
    (64) ``dF/drd = dm' dd r - dm' dm r' - dm^2 r' - dd dm r'``;
    (65) ``dF/ddm' = dd r (r' + r + rd) - dm r' rd``; (66) ``dF/ddm = -(dm' + 2dm + dd) r' rd``.
    """
    dm1, dm, dd, r1, r, rd = _cr(d_em_prev, d_em, d_ed, r_prev, r, r_de)
    return {
        "d_ed": dm1 * r * (r1 + r + rd) - dm * r1 * rd,
        "r": dm1 * dd * (r1 + 2 * r + rd),
        "r_prev": dm1 * dd * r - dm1 * dm * rd - dm**2 * rd - dd * dm * rd,
        "r_de": dm1 * dd * r - dm1 * dm * r1 - dm**2 * r1 - dd * dm * r1,
        "d_em_prev": dd * r * (r1 + r + rd) - dm * r1 * rd,
        "d_em": -(dm1 + 2 * dm + dd) * r1 * rd,
    }


CR_INPUTS = ("d_em_prev", "d_em", "r_prev", "r", "r_de")


def cross_ratio_gradient(d_em_prev: ArrayLike, d_em: ArrayLike, r_prev: ArrayLike, r: ArrayLike,
                         r_de: ArrayLike) -> dict[str, np.ndarray]:
    """``d d_ed / dx`` for x in :data:`CR_INPUTS` at the solution of (60): ``-(dF/dx)/(dF/ddd)``, (67)."""
    dd = cross_ratio_distance(d_em_prev, d_em, r_prev, r, r_de)
    p = cross_ratio_partials(d_em_prev, d_em, dd, r_prev, r, r_de)
    return {x: -p[x] / p["d_ed"] for x in CR_INPUTS}


def cross_ratio_distance_error(d_em_prev: ArrayLike, d_em: ArrayLike, r_prev: ArrayLike, r: ArrayLike,
                               r_de: ArrayLike, deltas: dict[str, ArrayLike]) -> np.ndarray:
    """First-order ``Delta d_ed1^i`` of (67) for errors ``deltas`` (keys from :data:`CR_INPUTS`)."""
    unknown = set(deltas) - set(CR_INPUTS)
    if unknown:
        raise InputError(f"deltas: unknown keys {sorted(unknown)} (known: {', '.join(CR_INPUTS)})")
    g = cross_ratio_gradient(d_em_prev, d_em, r_prev, r, r_de)
    return sum(g[x] * np.asarray(v, dtype=float) for x, v in deltas.items())


def cross_ratio_error_eq68(d_em: ArrayLike, d_ed: ArrayLike, r: ArrayLike, r_prev: ArrayLike, r_de: ArrayLike,
                           deltas: dict[str, ArrayLike]) -> np.ndarray:
    """Eq. (68) as printed (case ``r' = r``, ``dm' = dm``):

    ``dd/((r + r') r) [(3/dd + 1/dm) r rd D_dm - (2r/dm + rd/dm - rd/dd) r D_dm' - (3r + rd) D_r
    - (r - 2 dm rd/dd - rd) D_r' + 2 (dm/dd) r D_rd]``. At the exact ``dd = dm rd / r`` it equals (67)
    (derivation in the tests); the ``<<`` conditions of the text are not needed for that.
    """
    dm, dd, r, r1, rd = _cr(d_em, d_ed, r, r_prev, r_de)
    if np.any(~(dm > 0)) or np.any(~(dd > 0)) or np.any(~(r > 0)) or np.any(~(r1 >= 0)):
        raise DegenerateGeometryError("eq. (68): needs d_em > 0, d_ed > 0, r_e^i > 0 and r_e^{i-1} >= 0 "
                                      "(it divides by d_em, d_ed and r_e^i)")
    g = {k: np.asarray(deltas.get(k, 0.0), dtype=float) for k in CR_INPUTS}
    return dd / ((r + r1) * r) * ((3 / dd + 1 / dm) * r * rd * g["d_em"]
                                  - (2 * r / dm + rd / dm - rd / dd) * r * g["d_em_prev"]
                                  - (3 * r + rd) * g["r"] - (r - 2 * dm * rd / dd - rd) * g["r_prev"]
                                  + 2 * (dm / dd) * r * g["r_de"])


def cross_ratio_gain(r_prev: ArrayLike, r: ArrayLike, r_de: ArrayLike) -> np.ndarray:
    """Gain ``r_de / (r + r')`` of (69) (the text's "gain of r_e/(r_e + r_e')" is a slip: the
    example with r = r' = 5, r_de = 50 px gives 5 only with r_de in the numerator)."""
    r1, r, rd = _cr(r_prev, r, r_de)
    if np.any(~(r + r1 > 0)):
        raise DegenerateGeometryError("eq. (69) gain: both image steps are zero, r_e^i + r_e^{i-1} = 0")
    return rd / (r + r1)


def cross_ratio_relative_error_eq69(r_prev: ArrayLike, r: ArrayLike, r_de: ArrayLike, dr_prev: ArrayLike,
                                    dr: ArrayLike) -> np.ndarray:
    """Eq. (69): ``Delta d_ed / d_ed ~ r_de/(r + r') (Delta r'/r' - Delta r/r)``."""
    r1, r, rd, d1, d = _cr(r_prev, r, r_de, dr_prev, dr)
    if np.any(~(r1 > 0)) or np.any(~(r > 0)):
        raise DegenerateGeometryError("eq. (69): an image step r_e^i or r_e^{i-1} is zero (relative error undefined)")
    return rd / (r + r1) * (d1 / r1 - d / r)


def image_distance_jacobian(tool_prev2: ArrayLike, tool_prev: ArrayLike, tool: ArrayLike,
                            target: ArrayLike) -> np.ndarray:
    """``d(r', r, rd)/d(points)`` (..., 3, 8), points ordered (tool_prev2, tool_prev, tool, target).

    A zero image distance has no derivative (|v| is not differentiable at v = 0): it raises
    :class:`DegenerateGeometryError` instead of returning NaN.
    """
    e2, e1, e0, d = _cr(tool_prev2, tool_prev, tool, target)

    def unit(v: np.ndarray) -> np.ndarray:
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        if np.any(~(n > 0)):
            raise DegenerateGeometryError("image distances (44): two of the points coincide; the derivative "
                                          "of a zero distance is undefined")
        return v / n

    u1, u0, ud = unit(e1 - e2), unit(e0 - e1), unit(d - e0)
    z = np.zeros_like(u1)
    J = np.stack([np.concatenate([-u1, u1, z, z], -1), np.concatenate([z, -u0, u0, z], -1),
                  np.concatenate([z, z, -ud, ud], -1)], axis=-2)
    return J
