"""The cross-ratio distance of Sec. V-B, eqs. (43)-(44): the one copy used by the control law and by the
sensitivity analysis of Sec. VI-B.

Four collinear space points, the tool at samples i-2, i-1, i (A, B, C) and the target D, have the cross ratio
``(AC/BC) / (AD/BD)`` with ``AC = d^{i-1} + d^i``, ``BC = d^i``, ``AD = d^{i-1} + d^i + d_ed``,
``BD = d^i + d_ed`` (``d^{i-1} = d_em^{i-1}``, ``d^i = d_em^i`` the distances the end effector moved,
``d_ed`` the unknown distance to the target). A perspective camera preserves it, so it equals the image cross
ratio ``Cr`` built in the same way from the image distances ``r^{i-1}, r^i, r_de`` of (44) (the second row of
the printed (43) reads ``r_e2^{i-1} + r_e2^i`` in its numerator, READING-NOTES).

Derivation of the closed form: with ``A = (d^{i-1} + d^i) / d^i``, ``A (d^i + d_ed) = Cr (d^{i-1} + d^i + d_ed)``,
so ``d_ed = (d^{i-1} + d^i)(Cr - 1) / (A - Cr)`` with ``Cr - 1 = r^{i-1} r_de / (r^i (r^{i-1} + r^i + r_de))``.
This is also the root of the left side ``F`` of (60), which is linear in ``d_ed``
(:func:`study.geometry.sensitivity.cross_ratio_F`).
"""
from __future__ import annotations

import numpy as np

from study.errors import DegenerateGeometryError, InputError

ArrayLike = np.ndarray | list | tuple | float


def image_distances(uv_e_prev2: ArrayLike, uv_e_prev: ArrayLike, uv_e: ArrayLike,
                    uv_d: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(r_e^{i-1}, r_e^i, r_de^i)`` of eq. (44) for one camera, batched over leading dimensions.

    Parameters
    ----------
    uv_e_prev2, uv_e_prev, uv_e : (..., 2) arrays
        Image points of the tool at samples i-2, i-1 and i.
    uv_d : (..., 2) array
        Image point of the target.

    Returns
    -------
    r_prev, r, r_de : (...) arrays
        The image distances moved between samples i-2 -> i-1 and i-1 -> i, and from the tool to the target at i.
    """
    pts = [np.asarray(p, dtype=float) for p in (uv_e_prev2, uv_e_prev, uv_e, uv_d)]
    for p, nm in zip(pts, ("uv_e^{i-2}", "uv_e^{i-1}", "uv_e^i", "uv_d")):
        if p.shape[-1:] != (2,) or not np.isfinite(p).all():
            raise InputError(f"{nm}: expected finite image points (..., 2)")
    a, b, c, d = pts
    return (np.linalg.norm(b - a, axis=-1), np.linalg.norm(c - b, axis=-1), np.linalg.norm(d - c, axis=-1))


def cross_ratio_solve(d_em_prev: ArrayLike, d_em: ArrayLike, r_prev: ArrayLike, r: ArrayLike,
                      r_de: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(d_ed, valid)``: the distance of eq. (43) in closed form (module docstring), batched, never raising
    for valid input.

    Parameters
    ----------
    d_em_prev, d_em : array_like
        Distances (mm) the end effector moved between samples i-2 -> i-1 and i-1 -> i.
    r_prev, r, r_de : array_like
        The image distances of (44) (px), see :func:`image_distances`.

    Returns
    -------
    d_ed : ndarray
        Estimated tool-to-target distance (mm); 0 where invalid.
    valid : ndarray of bool
        False where a moved distance is zero (the text's "cannot be estimated") or ``A <= Cr`` (the image puts
        the target at or beyond the vanishing point: no finite, positive solution).

    Raises
    ------
    InputError
        A non-finite or negative distance.
    """
    d1, d2, r1, r2, rd = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (d_em_prev, d_em, r_prev, r, r_de)))
    if not all(np.isfinite(x).all() for x in (d1, d2, r1, r2, rd)):
        raise InputError("cross ratio: distances contain a non-finite number")
    if ((d1 < 0) | (d2 < 0) | (r1 < 0) | (r2 < 0) | (rd < 0)).any():
        raise InputError("cross ratio: distances must be non-negative")
    ok = (d1 > 0) & (d2 > 0) & (r1 > 0) & (r2 > 0)
    r2s = np.where(ok, r2, 1.0)
    d2s = np.where(ok, d2, 1.0)
    cr_minus_1 = r1 * rd / (r2s * (r1 + r2s + rd))
    A_minus_cr = (d1 + d2s) / d2s - 1.0 - cr_minus_1
    ok &= A_minus_cr > 1e-12 * (d1 + d2s) / d2s
    d = np.where(ok, (d1 + d2s) * cr_minus_1 / np.where(ok, A_minus_cr, 1.0), 0.0)
    return d, ok


def cross_ratio_distance(d_em_prev: ArrayLike, d_em: ArrayLike, r_prev: ArrayLike, r: ArrayLike,
                         r_de: ArrayLike) -> np.ndarray:
    """Tool-to-target distance ``d_ed`` of eq. (43) (see :func:`cross_ratio_solve`), the raising form.

    Parameters
    ----------
    d_em_prev, d_em : array_like
        Distances (mm) the end effector moved between samples i-2 -> i-1 and i-1 -> i.
    r_prev, r, r_de : array_like
        The image distances of (44) (px), see :func:`image_distances`.

    Returns
    -------
    ndarray
        ``d_ed`` (mm), of the broadcast shape of the inputs.

    Raises
    ------
    DegenerateGeometryError
        Where the distance cannot be estimated: a moved distance or image step is zero (Sec. V-B), or (43) has
        no positive solution (the image steps are inconsistent with the moved distances).

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. V-B, eqs. (43)-(44).

    Examples
    --------
    >>> from study import cross_ratio_distance
    >>> u = lambda x: 1000 * x / (x + 500)   # a 1-D perspective image of the tool's line; target at x = 100 mm
    >>> r_prev, r, r_de = u(10) - u(0), u(20) - u(10), u(100) - u(20)   # tool at 0, 10, 20 mm
    >>> round(float(cross_ratio_distance(10.0, 10.0, r_prev, r, r_de)), 6)
    80.0
    """
    d, ok = cross_ratio_solve(d_em_prev, d_em, r_prev, r, r_de)
    if not np.all(ok):
        raise DegenerateGeometryError("cross ratio: a moved distance or image step is zero, or (43) has no positive "
                                      "solution (target at or beyond the vanishing point); d_ed cannot be estimated")
    return d
