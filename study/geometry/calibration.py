"""Intrinsic self-calibration from one rectangle (two groups of orthogonal parallels), Sec. III.

Per view, the four ordered image corners P1..P4 of Fig. 1 give the normalized projection terms ``m'``
of (12) and (4)-(11), the two vanishing points and the parallelism indices (18) (:func:`view_terms`).
Stacking views gives the closed forms of the paper (:func:`calibrate`):

* model 1: ``kx = ky = k``, principal point known, ``k`` from (19) (one view suffices);
* model 3: ``kx = ky = k``, ``u0, v0`` from (21), then ``k`` from (19) (three views);
* model 4: ``u0, h2, h3`` from (17), ``v0 = h3 / h2`` and ``kx, ky`` from (16) and (15) (four views).

Every model uses all the views it is given, in least squares. Views the equations cannot use (a group of
sides parallel in the image, |Fp - 1| < eps, corners that no rectangle in front of the camera projects
to) are rejected and reported; too few usable views or an ill-conditioned stacked system is a
:class:`~study.errors.DegenerateGeometryError`. No NaN or inf is ever returned.

The maximum-likelihood refinement and the Cramer-Rao bound are in :mod:`study.geometry.refine`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from study.geometry.camera import Intrinsics
from study.errors import DegenerateGeometryError, InputError

#: Default threshold on |Fp - 1| of (18). 1 - cos(theta) < 1e-6 means the two image lines of a group are
#: within theta = sqrt(2e-6) = 1.4 mrad (0.08 deg) of parallel. For a 200-400 px side that puts the
#: vanishing point more than 140-280 k px (150-300 image diagonals of 768 x 576) away, and a corner error
#: of 0.3 px already changes the angle by as much as it is: the vanishing point may flip to the other
#: side of the image, so (15) carries no usable information from such a group.
FP_EPS = 1e-6
#: Largest accepted condition number of the column-equilibrated stacked system (17)/(21) (models 3/4).
#: Exactly repeated poses give ~1e16; 1e8 leaves a margin of 1e8 over double precision.
COND_MAX = 1e8
#: Relative size of the diagonals' cross product below which a quadrilateral is degenerate.
_DIAG_EPS = 1e-9
MIN_VIEWS = {1: 1, 3: 3, 4: 4}

# reason codes of the internal per-view screen
_OK, _DEGEN_QUAD, _NOT_CONVEX, _PAR_H, _PAR_V, _PAR_HV, _K2_NEG = range(7)


@dataclass(frozen=True)
class ViewTerms:
    """Per-view terms of Sec. III; every array has the corners' leading shape ``(...)``.

    ``m31p .. m24p`` are ``m'31 = m31 a / m34`` ... ``m'24 = m24 / m34`` of (12); ``vp_h`` (..., 2) is the
    vanishing point ``[m'11/m'31, m'21/m'31]`` of the sides P1P2, P4P3 (the world x axis n),
    ``vp_v`` = ``[m'12/m'32, m'22/m'32]`` that of P2P3, P1P4 (the world y axis o); ``fp_h``, ``fp_v``
    are the parallelism indices (18) of the two groups.
    """

    m31p: np.ndarray
    m32p: np.ndarray
    m11p: np.ndarray
    m12p: np.ndarray
    m14p: np.ndarray
    m21p: np.ndarray
    m22p: np.ndarray
    m24p: np.ndarray
    vp_h: np.ndarray
    vp_v: np.ndarray
    fp_h: np.ndarray
    fp_v: np.ndarray

    @property
    def homography(self) -> np.ndarray:
        """``H'`` (..., 3, 3) with ``[u, v, 1] ~ H' [x_w/a, y_w/b, 1]``, i.e. (3) divided by ``m34``."""
        one = np.ones_like(self.m31p)
        return np.stack([np.stack([self.m11p, self.m12p, self.m14p], -1),
                         np.stack([self.m21p, self.m22p, self.m24p], -1),
                         np.stack([self.m31p, self.m32p, one], -1)], -2)


@dataclass
class _Raw:
    """Homogeneous per-view terms and the screen's reason codes (internal, never NaN)."""

    m: dict[str, np.ndarray]
    vh: np.ndarray  # homogeneous vanishing points [m'11, m'21, m'31]
    vv: np.ndarray  # [m'12, m'22, m'32]
    fp_h: np.ndarray
    fp_v: np.ndarray
    code: np.ndarray  # _OK or the first reason a view is unusable
    centroid: np.ndarray  # mean corner (..., 2), for the normalization of the stacked system


def check_corners(corners: object, name: str = "corners") -> np.ndarray:
    """``corners`` as a finite float array ``(..., 4, 2)`` (P1..P4 of Fig. 1, ``[u, v]``), or :class:`InputError`."""
    try:
        c = np.asarray(corners, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers in an array of shape (..., 4, 2)") from None
    if c.ndim < 2 or c.shape[-2:] != (4, 2):
        raise InputError(f"{name}: expected shape (..., 4, 2) (corners P1..P4, [u, v]), got {list(c.shape)}")
    if not np.all(np.isfinite(c)):
        raise InputError(f"{name}: contains a non-finite number")
    return c


def _fp(du1, dv1, du2, dv2) -> np.ndarray:
    """Parallelism index (18) of two lines with directions (du1, dv1), (du2, dv2); 1.0 for a zero-length side."""
    den = np.sqrt((du1 * du1 + dv1 * dv1) * (du2 * du2 + dv2 * dv2))
    dot = np.abs(du1 * du2 + dv1 * dv2)
    safe = den > 0
    return np.where(safe, np.minimum(dot / np.where(safe, den, 1.0), 1.0), 1.0)


def parallelism_index(corners: np.ndarray) -> np.ndarray:
    """Parallelism indices F_p of (18) of the two groups of sides of quadrilaterals P1..P4 ``(..., 4, 2)``.

    Returns ``(..., 2)``: ``[F_p(P1P2, P4P3), F_p(P2P3, P1P4)]``, the |cos| of the angle between the images of
    the two parallel sides of each group; 1.0 means parallel in the image (no vanishing point, (15) ill
    conditioned). A side of zero length counts as parallel (1.0).
    """
    c = np.asarray(corners, dtype=float)
    u1, v1, u2, v2, u3, v3, u4, v4 = (c[..., i, j] for i in range(4) for j in range(2))
    return np.stack([_fp(u2 - u1, v2 - v1, u3 - u4, v3 - v4), _fp(u3 - u2, v3 - v2, u4 - u1, v4 - v1)], -1)


def _raw_terms(c: np.ndarray, fp_eps: float) -> _Raw:
    """(12), then (4)-(11) by least squares, the vanishing points and (18), vectorized.

    Derivation of (12) (the OCR drops the minus signs of (8), (10)): dividing (4), (6), (8), (10) by
    ``m34`` and writing ``w_i = 1 + s_i m'31 + t_i m'32`` with ``(s_i, t_i)`` = (1,1), (-1,1), (-1,-1),
    (1,-1) for P1..P4 gives ``u_i w_i = s_i m'11 + t_i m'12 + m'14``. The right-hand sides' matrix
    ``[[1,1,1],[-1,1,1],[-1,-1,1],[1,-1,1]]`` has the left null vector ``[1,-1,1,-1]``, so
    ``u1 w1 - u2 w2 + u3 w3 - u4 w4 = 0``, which is (12)'s first row; (5), (7), (9), (11) give the second.
    With m'31, m'32 from (12) the four equations in ``m'11, m'12, m'14`` are consistent, and their least
    squares solution (the columns are orthogonal) is ``m'11 = (w1u1 - w2u2 - w3u3 + w4u4) / 4``,
    ``m'12 = (w1u1 + w2u2 - w3u3 - w4u4) / 4``, ``m'14 = (w1u1 + w2u2 + w3u3 + w4u4) / 4``; likewise for v.
    """
    lead = c.shape[:-2]
    # component-first copy: each u_i, v_i is a contiguous array of the leading shape (fast elementwise)
    cc = np.moveaxis(c.reshape(lead + (8,)), -1, 0).copy()
    u1, v1, u2, v2, u3, v3, u4, v4 = cc
    a11 = u1 - u3 - u4 + u2
    a12 = u1 - u3 - u2 + u4
    a21 = v1 - v3 - v4 + v2
    a22 = v1 - v3 - v2 + v4
    r1 = u2 + u4 - u1 - u3
    r2 = v2 + v4 - v1 - v3
    det = a11 * a22 - a12 * a21
    # det = -2 cross(P1 - P3, P2 - P4): zero when the diagonals are parallel (degenerate quadrilateral)
    e1u, e1v, e2u, e2v = u1 - u3, v1 - v3, u2 - u4, v2 - v4
    scale = np.sqrt((e1u * e1u + e1v * e1v) * (e2u * e2u + e2v * e2v))
    degen = ~(np.abs(det) > 2.0 * _DIAG_EPS * scale)
    sdet = np.where(degen, 1.0, det)
    m31 = np.where(degen, 0.0, (r1 * a22 - a12 * r2) / sdet)
    m32 = np.where(degen, 0.0, (a11 * r2 - a21 * r1) / sdet)
    w1 = 1.0 + m31 + m32  # z_c / m34 of each corner
    w2 = 1.0 - m31 + m32
    w3 = 1.0 - m31 - m32
    w4 = 1.0 + m31 - m32
    x1, x2, x3, x4 = w1 * u1, w2 * u2, w3 * u3, w4 * u4
    y1, y2, y3, y4 = w1 * v1, w2 * v2, w3 * v3, w4 * v4
    m = {"m31p": m31, "m32p": m32,
         "m11p": 0.25 * (x1 - x2 - x3 + x4), "m12p": 0.25 * (x1 + x2 - x3 - x4), "m14p": 0.25 * (x1 + x2 + x3 + x4),
         "m21p": 0.25 * (y1 - y2 - y3 + y4), "m22p": 0.25 * (y1 + y2 - y3 - y4), "m24p": 0.25 * (y1 + y2 + y3 + y4)}
    not_convex = ~degen & ~((w1 > 0) & (w2 > 0) & (w3 > 0) & (w4 > 0))
    fp_h = _fp(u2 - u1, v2 - v1, u3 - u4, v3 - v4)  # P1P2 vs P4P3 (parallel to n in the world)
    fp_v = _fp(u3 - u2, v3 - v2, u4 - u1, v4 - v1)  # P2P3 vs P1P4 (parallel to o)
    par_h = np.abs(fp_h - 1.0) < fp_eps
    par_v = np.abs(fp_v - 1.0) < fp_eps
    # an exactly vanishing m'31 / m'32 is parallelism whatever eps is
    par_h |= ~(np.abs(m31) > 0)
    par_v |= ~(np.abs(m32) > 0)
    code = np.where(par_h & par_v, _PAR_HV, np.where(par_h, _PAR_H, np.where(par_v, _PAR_V, _OK)))
    code = np.where(degen, _DEGEN_QUAD, np.where(not_convex, _NOT_CONVEX, code)).astype(np.int8)
    vh = np.stack([m["m11p"], m["m21p"], m31], -1)
    vv = np.stack([m["m12p"], m["m22p"], m32], -1)
    cen = np.stack([0.25 * (u1 + u2 + u3 + u4), 0.25 * (v1 + v2 + v3 + v4)], -1)
    return _Raw(m=m, vh=vh, vv=vv, fp_h=fp_h, fp_v=fp_v, code=code, centroid=cen)


def _dehom(vh: np.ndarray, ok: np.ndarray) -> np.ndarray:
    den = np.where(ok, vh[..., 2], 1.0)
    return np.where(ok[..., None], vh[..., :2] / den[..., None], 0.0)


def view_terms(corners: np.ndarray, fp_eps: float = FP_EPS) -> ViewTerms:
    """Per-view terms of Sec. III from corners ``(..., 4, 2)`` in the order P1..P4 of Fig. 1, batched.

    m'31, m'32 from (12), m'11 .. m'24 by least squares from (4)-(11) (derivation in ``_raw_terms``), the
    vanishing points ``vp_h = [m'11/m'31, m'21/m'31]`` and ``vp_v = [m'12/m'32, m'22/m'32]`` (20) and the
    parallelism indices (18) of the groups P1P2 / P4P3 and P2P3 / P1P4.

    Raises :class:`DegenerateGeometryError` naming the first view whose corners are degenerate (parallel
    diagonals), are not a convex quadrilateral in the order P1..P4, or whose vanishing point does not
    exist (|Fp - 1| < ``fp_eps``); :func:`calibrate` rejects such views instead of failing.
    """
    c = check_corners(corners)
    raw = _raw_terms(c, fp_eps)
    bad = raw.code != _OK
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = "the view" if not idx else f"view {idx[0] if len(idx) == 1 else list(idx)}"
        raise DegenerateGeometryError(f"corners, {where}: {_reason(int(raw.code[idx]), raw, idx, fp_eps)}")
    return ViewTerms(**raw.m, vp_h=_dehom(raw.vh, ~bad), vp_v=_dehom(raw.vv, ~bad), fp_h=raw.fp_h, fp_v=raw.fp_v)


@dataclass(frozen=True)
class ViewScreen:
    """Every view's terms of Sec. III with the reason each view is or is not usable (:func:`screen_views`).

    ``terms``: :class:`ViewTerms` of all views (vanishing points 0 where they do not exist); ``code`` (...,) int
    status (0 = usable for the closed forms: ``closed_form_ok``); ``homography_ok`` (...,) bool: the corners are a
    convex, non-degenerate quadrilateral, so the view's homography ``terms.homography`` exists (the ML refinement
    can use it even when a group of sides is parallel in the image); ``vanishing_ok``: both vanishing points exist
    (|Fp - 1| >= eps of (18)).

    Degenerate inputs found, not used: ``duplicate_of`` (...,) int, the index of an earlier view whose corners all
    lie within ``duplicate_px`` of this view's (-1 for none; a copy carries no new information, and using it would
    shrink every error bar); ``too_small`` (...,) bool, the shortest side is below ``min_side_px``;
    ``vp_z`` (..., 2) the angle between the images of each group's two parallel sides divided by its standard
    deviation at the corner noise ``noise_px`` (inf when no noise is given): below ``vp_z_min`` the side of the
    image on which the vanishing point lies is not determined by the data, (15) is not linearizable and the view is
    rejected (a noise-aware form of the paper's parallelism check (18)). ``closed_form_ok`` = usable by the closed
    forms, ``refine_ok`` = usable by the likelihood (a valid homography, no duplicate, not too small).
    ``reasons``: for a single problem ``(n, 4, 2)``, ``(index, reason)`` of every view that is not
    ``closed_form_ok``.
    """

    terms: ViewTerms
    code: np.ndarray
    homography_ok: np.ndarray
    vanishing_ok: np.ndarray
    reasons: list[tuple[int, str]]
    duplicate_of: np.ndarray | None = None
    too_small: np.ndarray | None = None
    vp_z: np.ndarray | None = None
    closed_form_ok: np.ndarray | None = None
    refine_ok: np.ndarray | None = None


#: Two views whose eight corner coordinates all agree within this (px) are copies: the later one is rejected.
DUPLICATE_PX = 1e-3
#: A view whose shortest side is shorter than this (px) is too small to be measured.
MIN_SIDE_PX = 1.0
#: Smallest accepted significance of a group's vanishing point at the given corner noise (angle between the
#: images of its two sides over the angle's standard deviation); see :class:`ViewScreen`.
VP_Z_MIN = 4.0

#: A corner coordinate beyond this (px) is not an image coordinate (the terms of (12) would overflow).
MAX_COORD_PX = 1e7

_DUPLICATE, _TOO_SMALL, _VP_NOISE, _HUGE = 7, 8, 9, 10


def _side_angle_z(c: np.ndarray, noise_px: float | None) -> np.ndarray:
    """(..., 2): |angle between the two sides of each group| / its standard deviation at ``noise_px``."""
    if noise_px is None:
        return np.full(c.shape[:-2] + (2,), np.inf)
    P1, P2, P3, P4 = (c[..., i, :] for i in range(4))
    out = []
    for d1, d2 in ((P2 - P1, P3 - P4), (P3 - P2, P4 - P1)):
        cr = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        dt = d1[..., 0] * d2[..., 0] + d1[..., 1] * d2[..., 1]
        ang = np.abs(np.arctan2(cr, dt))
        l1 = np.sum(d1 * d1, -1)
        l2 = np.sum(d2 * d2, -1)
        with np.errstate(divide="ignore", invalid="ignore"):
            sd = noise_px * np.sqrt(2.0 * (1.0 / l1 + 1.0 / l2))
            z = np.where(sd > 0, ang / np.where(sd > 0, sd, 1.0), np.inf)
        out.append(np.where(np.isfinite(l1 + l2) & (l1 > 0) & (l2 > 0), z, 0.0))
    return np.stack(out, -1)


def find_duplicates(corners: np.ndarray, duplicate_px: float = DUPLICATE_PX) -> np.ndarray:
    """``duplicate_of`` (..., n): for each view the first earlier view whose corners all lie within
    ``duplicate_px`` (max abs coordinate difference) of its own, else -1. Corners (..., n, 4, 2)."""
    c = np.asarray(corners, dtype=float)
    flat = c.reshape(c.shape[:-2] + (8,))
    n = flat.shape[-2]
    if n <= 256:  # small: all pairs at once
        d = np.max(np.abs(flat[..., :, None, :] - flat[..., None, :, :]), -1)  # (..., n, n)
        close = (d <= duplicate_px) & np.tril(np.ones((n, n), dtype=bool), -1)  # j < i
        first = np.argmax(close, -1)
        return np.where(np.any(close, -1), first, -1)
    # many views: memory linear in n; a copy's first coordinate is within duplicate_px, so sort by it and compare
    # each view with the views of that window only
    rows = flat.reshape(-1, n, 8)
    out = np.full(rows.shape[:-1], -1)
    for b, f in enumerate(rows):
        order = np.argsort(f[:, 0], kind="stable")
        key = f[order, 0]
        lo = np.searchsorted(key, key - duplicate_px, "left")
        hi = np.searchsorted(key, key + duplicate_px, "right")
        for p in np.flatnonzero(hi - lo > 1):
            cand = order[lo[p]:hi[p]]
            i = order[p]
            cand = cand[cand < i]
            if len(cand):
                hit = cand[np.max(np.abs(f[cand] - f[i]), -1) <= duplicate_px]
                if len(hit):
                    out[b, i] = int(hit.min())
    return out.reshape(flat.shape[:-1])


def screen_views(corners: np.ndarray, fp_eps: float = FP_EPS, *, noise_px: float | None = None,
                 duplicate_px: float = DUPLICATE_PX, min_side_px: float = MIN_SIDE_PX,
                 vp_z_min: float | None = None) -> ViewScreen:
    """Screen views ``(..., 4, 2)`` for the closed forms and the refinement without raising (see :class:`ViewScreen`).

    Besides the checks of :func:`view_terms` (degenerate or non-convex quadrilaterals, |Fp - 1| < ``fp_eps``), finds
    copies (``duplicate_px``), views too small to measure (``min_side_px``) and, when the corner noise ``noise_px``
    is given, groups whose vanishing point is not determined at that noise (``vp_z_min``). The order of the
    reasons: degenerate, not convex, too small, duplicate, parallel sides (18), vanishing point within the noise.
    """
    c = check_corners(corners)
    vp_z_min = VP_Z_MIN if vp_z_min is None else vp_z_min
    if noise_px is not None and not (np.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    with np.errstate(over="ignore", invalid="ignore"):  # huge coordinates are screened below, not warned about
        return _screen(c, fp_eps, noise_px, duplicate_px, min_side_px, vp_z_min)


def _screen(c, fp_eps, noise_px, duplicate_px, min_side_px, vp_z_min) -> ViewScreen:
    raw = _raw_terms(c, fp_eps)
    ok = raw.code == _OK
    terms = ViewTerms(**raw.m, vp_h=_dehom(raw.vh, ok), vp_v=_dehom(raw.vv, ok), fp_h=raw.fp_h, fp_v=raw.fp_v)
    hom = (raw.code != _DEGEN_QUAD) & (raw.code != _NOT_CONVEX)
    sides = np.linalg.norm(np.roll(c, -1, axis=-2) - c, axis=-1)  # (..., 4)
    small = ~(np.min(sides, -1) >= min_side_px)
    if c.ndim >= 3:
        dup = find_duplicates(c, duplicate_px)
    else:
        dup = np.full(c.shape[:-2], -1)
    z = _side_angle_z(c, noise_px)
    vp_bad = np.any(z < vp_z_min, -1)
    huge = ~(np.max(np.abs(c), axis=(-2, -1)) <= MAX_COORD_PX)
    code = np.where(huge, _HUGE, raw.code)
    hom = hom & ~huge
    geo_ok = hom
    code = np.where(geo_ok & small, _TOO_SMALL, code)
    code = np.where(geo_ok & ~small & (dup >= 0), _DUPLICATE, code)
    code = np.where((code == _OK) & vp_bad, _VP_NOISE, code).astype(np.int8)
    cf_ok = code == _OK
    refine_ok = hom & ~small & (dup < 0)
    reasons = []
    if c.ndim == 3:
        for i in np.flatnonzero(~cf_ok):
            k = int(code[i])
            if k == _HUGE:
                why = (f"corner coordinates up to {float(np.max(np.abs(c[i]))):.3g} px, beyond {MAX_COORD_PX:g} px: not "
                       "image coordinates")
            elif k == _TOO_SMALL:
                why = (f"too small: shortest side {float(np.min(sides[i])):.3g} px < {min_side_px:g} px "
                       "(the corners cannot be measured)")
            elif k == _DUPLICATE:
                why = (f"duplicate of view {int(dup[i])} (every corner within {duplicate_px:g} px): a copy carries "
                       "no new information")
            elif k == _VP_NOISE:
                g = int(np.argmin(z[i]))
                pair = ("P1P2 and P4P3", "P2P3 and P1P4")[g]
                why = (f"vanishing point not determined at the noise: sides {pair} are {float(z[i, g]):.2g} standard "
                       f"deviations from parallel at {noise_px:g} px (needs {vp_z_min:g}); (15) cannot use it")
            else:
                why = _reason(k, raw, (int(i),), fp_eps)
            reasons.append((int(i), why))
    return ViewScreen(terms=terms, code=code, homography_ok=hom, vanishing_ok=ok, reasons=reasons,
                      duplicate_of=dup, too_small=small, vp_z=z, closed_form_ok=cf_ok, refine_ok=refine_ok)


def vanishing_points(corners: np.ndarray, fp_eps: float = FP_EPS) -> tuple[np.ndarray, np.ndarray]:
    """Vanishing points ``(vp_h, vp_v)`` (..., 2) of the world X sides (P1P2, P4P3) and Y sides (P2P3, P1P4).

    ``vp_h = [m'11/m'31, m'21/m'31]``, ``vp_v = [m'12/m'32, m'22/m'32]`` of (20), from :func:`view_terms`; a
    group imaged as parallel lines (no finite vanishing point) raises :class:`DegenerateGeometryError`.
    """
    t = view_terms(corners, fp_eps)
    return t.vp_h, t.vp_v


def _reason(code: int, raw: _Raw, idx: tuple, fp_eps: float) -> str:
    if code == _DEGEN_QUAD:
        return "degenerate quadrilateral (diagonals P1P3 and P2P4 parallel: corners collinear or coincident)"
    if code == _NOT_CONVEX:
        return "corners are not a convex quadrilateral in the order P1..P4 (no rectangle in front of the camera projects to them)"
    fh = float(abs(raw.fp_h[idx] - 1.0))
    fv = float(abs(raw.fp_v[idx] - 1.0))
    if code == _PAR_HV:
        return (f"both groups of sides are parallel in the image (|Fp-1| = {fh:.2g}, {fv:.2g} < eps = {fp_eps:g}): "
                "optical axis perpendicular to the rectangle, no vanishing point")
    if code == _PAR_H:
        return (f"sides P1P2 and P4P3 are parallel in the image (|Fp-1| = {fh:.2g} < eps = {fp_eps:g}): "
                "optical axis perpendicular to them (n_z = 0), no vanishing point")
    if code == _PAR_V:
        return (f"sides P2P3 and P1P4 are parallel in the image (|Fp-1| = {fv:.2g} < eps = {fp_eps:g}): "
                "optical axis perpendicular to them (o_z = 0), no vanishing point")
    if code == _K2_NEG:
        return "vanishing points inconsistent with the principal point: (19) gives k^2 <= 0"
    return "unusable view"


@dataclass
class CalibrationResult:
    """Closed-form intrinsics of model 1, 3 or 4 (``kx == ky`` for models 1 and 3).

    Single problem (corners ``(n, 4, 2)``): floats; ``views_used`` lists the indices of the views in the
    least squares, ``rejected_views`` ``(index, reason)`` pairs. Batched (``(trials, n, 4, 2)``): ``kx .. v0``
    are arrays ``(trials,)``, ``valid`` says which trials were solvable (the others hold 0.0, never NaN),
    ``view_mask`` ``(trials, n)`` which views each trial used; ``views_used``/``rejected_views`` stay empty.
    """

    kx: float | np.ndarray
    ky: float | np.ndarray
    u0: float | np.ndarray
    v0: float | np.ndarray
    model: int
    views_used: list[int] = field(default_factory=list)
    rejected_views: list[tuple[int, str]] = field(default_factory=list)
    principal_point_given: bool = False
    cond: float | np.ndarray = 1.0
    valid: np.ndarray | None = None
    view_mask: np.ndarray | None = None

    @property
    def intrinsics(self) -> Intrinsics:
        if self.valid is not None:
            raise InputError("CalibrationResult.intrinsics: a batched result holds many cameras; use .array")
        return Intrinsics(float(self.kx), float(self.ky), float(self.u0), float(self.v0))

    @property
    def array(self) -> np.ndarray:
        """``[kx, ky, u0, v0]`` (4,) or (trials, 4)."""
        return np.stack([np.asarray(self.kx, float), np.asarray(self.ky, float),
                         np.asarray(self.u0, float), np.asarray(self.v0, float)], -1)


def _solve_batch(raw: _Raw, model: int, pp: np.ndarray | None, cond_max: float):
    """Least squares of (19), (21) or (17) over the usable views of each trial.

    ``raw`` has leading shape ``(T, n)``. Returns ``(k4 (T, 4), ok (T,), use (T, n), cond (T,), why (T,))``
    with ``why`` 0 = ok, 1 = too few views, 2 = ill-conditioned, 3 = negative squared magnification.

    Models 3 and 4 are solved in the augmented linear form that keeps the per-view constant: (20) reads
    ``-(u_hv + u_vv) u0 - (v_hv + v_vv) v0 + c = -(u_hv u_vv + v_hv v_vv)`` with ``c = u0^2 + v0^2 + k^2``,
    and (15) times ``kx^2`` reads ``-(u_hv + u_vv) u0 + v_hv v_vv h2 - (v_hv + v_vv) h3 + c = -u_hv u_vv``
    with ``c = u0^2 + h2 v0^2 + h1`` (h1..h3 of (16)). Differencing two views eliminates ``c`` and gives
    exactly (21) and (17); solving with ``c`` free is the least-squares solution of (21)/(17) over *all
    pairs* of views (sum over pairs of squared differences = n times the sum of squared deviations from
    the mean), so no view is privileged as a reference. ``k`` (model 3) and ``kx`` (model 4) then follow
    from (19)/(15) averaged over the views, which is ``k^2 = c - u0^2 - v0^2`` and
    ``h1 = c - u0^2 - h2 v0^2``. The coordinates are first centred and scaled (the equations are
    equivariant under that map, so the solution is unchanged; it only improves the conditioning), and the
    system is solved by normal equations (batched explicit inverse) with two steps of iterative refinement.
    """
    code = raw.code
    use = code == _OK
    pu = _dehom(raw.vh, use)
    pv = _dehom(raw.vv, use)
    T, n = code.shape
    if model == 1:
        d = pp[:, None, :]
        k2v = -np.sum((pu - d) * (pv - d), axis=-1)  # (19) squared, per view
        use = use & (k2v > 0)
        cnt = use.sum(-1)
        ok = cnt >= 1
        k2 = np.where(ok, np.sum(np.where(use, k2v, 0.0), -1) / np.maximum(cnt, 1), 1.0)
        k = np.sqrt(k2)
        k4 = np.stack([k, k, pp[:, 0], pp[:, 1]], -1)
        why = np.where(ok, 0, 1)
        return np.where(ok[:, None], k4, 0.0), ok, use, np.ones(T), why
    cnt = use.sum(-1)
    enough = cnt >= MIN_VIEWS[model]
    wgt = use.astype(float)
    # centre = mean corner of the used views; scale ~ k (|vp_h - c| |vp_v - c| >= k^2 about the principal point)
    cen = np.sum(raw.centroid * wgt[..., None], 1) / np.maximum(cnt, 1)[:, None]
    qu = pu - cen[:, None, :]
    qv = pv - cen[:, None, :]
    prod = np.linalg.norm(qu, axis=-1) * np.linalg.norm(qv, axis=-1)
    sc = np.sqrt(np.sum(prod * wgt, -1) / np.maximum(cnt, 1))
    sc = np.where(sc > 0, sc, 1.0)
    qu = qu / sc[:, None, None]
    qv = qv / sc[:, None, None]
    su = qu[..., 0] + qv[..., 0]
    sv = qu[..., 1] + qv[..., 1]
    puu = qu[..., 0] * qv[..., 0]
    pvv = qu[..., 1] * qv[..., 1]
    one = np.ones_like(su)
    if model == 3:
        A = np.stack([-su, -sv, one], -1)
        b = -(puu + pvv)
    else:
        A = np.stack([-su, pvv, -sv, one], -1)
        b = -puu
    A = A * wgt[..., None]
    b = b * wgt
    cn = np.sqrt(np.sum(A * A, axis=1))  # column norms (T, p)
    cn = np.where(cn > 0, cn, 1.0)
    Ae = A / cn[:, None, :]
    AeT = np.swapaxes(Ae, 1, 2)
    N = AeT @ Ae  # unit diagonal where a column is non-zero
    rhs = (AeT @ b[..., None])[..., 0]
    # invert; an exactly singular matrix (e.g. repeated views) is replaced by I and flagged
    try:
        Ninv = np.linalg.inv(N)
        sing = np.zeros(T, dtype=bool)
    except np.linalg.LinAlgError:
        det = np.linalg.det(N)
        sing = ~(np.abs(det) > 1e-300)
        Ninv = np.linalg.inv(np.where(sing[:, None, None], np.eye(N.shape[-1]), N))
    # condition number of Ae (sqrt of that of N), estimated as sqrt(trace(N) trace(N^-1)): for a symmetric
    # positive definite N this lies between cond(N) and p^2 cond(N) (p = 3 or 4 unknowns)
    tr = np.einsum("tii->t", N) * np.einsum("tii->t", Ninv)
    cond = np.sqrt(np.where(sing | ~(tr > 0), np.inf, tr))
    solvable = enough & ~sing & (cond < cond_max)
    y = (Ninv @ rhs[..., None])[..., 0]
    r = b - (Ae @ y[..., None])[..., 0]
    y = y + (Ninv @ (AeT @ r[..., None]))[..., 0]  # iterative refinement: each step multiplies the
    r = b - (Ae @ y[..., None])[..., 0]  # error of the normal equations by ~cond(N) eps
    y = y + (Ninv @ (AeT @ r[..., None]))[..., 0]
    x = y / cn
    if model == 3:
        u0n, v0n, c = x[:, 0], x[:, 1], x[:, 2]
        k2 = c - u0n ** 2 - v0n ** 2
        pos = k2 > 0
        k = np.sqrt(np.where(pos, k2, 1.0)) * sc
        k4 = np.stack([k, k, u0n * sc + cen[:, 0], v0n * sc + cen[:, 1]], -1)
    else:
        u0n, h2, h3, c = x[:, 0], x[:, 1], x[:, 2], x[:, 3]
        h2s = np.where(h2 > 0, h2, 1.0)
        v0n = h3 / h2s
        h1 = c - u0n ** 2 - h2s * v0n ** 2
        pos = (h2 > 0) & (h1 > 0)
        kx = np.sqrt(np.where(pos, h1, 1.0)) * sc
        ky = kx / np.sqrt(h2s)
        k4 = np.stack([kx, ky, u0n * sc + cen[:, 0], v0n * sc + cen[:, 1]], -1)
    ok = solvable & pos & np.all(np.isfinite(k4), -1)
    why = np.where(~enough, 1, np.where(~solvable, 2, np.where(~ok, 3, 0)))
    cond = np.where(np.isfinite(cond), cond, 1e300)
    return np.where(ok[:, None], k4, 0.0), ok, use, cond, why


def check_model(model: object) -> int:
    """The camera model 1, 3 or 4 of Sec. III as an int, or :class:`InputError`."""
    if isinstance(model, bool) or model not in (1, 3, 4):
        raise InputError(f"model: expected 1, 3 or 4, got {model!r}")
    return int(model)


def _principal_point(model: int, principal_point, image_size, lead: tuple[int, ...]) -> np.ndarray | None:
    if model != 1:
        return None
    if principal_point is None:
        if image_size is None:
            raise InputError("principal_point: model 1 needs the principal point (or image_size for the image centre)")
        W, H = _check_size(image_size)
        principal_point = ((W - 1) / 2.0, (H - 1) / 2.0)
    pp = np.asarray(principal_point, dtype=float)
    if pp.shape[-1:] != (2,) or not np.all(np.isfinite(pp)):
        raise InputError(f"principal_point: expected two finite numbers [u0, v0], got {principal_point!r}")
    return np.broadcast_to(pp, lead + (2,)).reshape(-1, 2)


def _check_size(image_size) -> tuple[float, float]:
    try:
        W, H = (float(x) for x in image_size)
    except (TypeError, ValueError):
        raise InputError(f"image_size: expected [W, H], got {image_size!r}") from None
    if not (np.isfinite(W) and np.isfinite(H) and W > 0 and H > 0):
        raise InputError(f"image_size: expected positive finite [W, H], got {image_size!r}")
    return W, H


def calibrate(corners: np.ndarray, model: int, principal_point=None, image_size=None,
              fp_eps: float = FP_EPS, cond_max: float = COND_MAX) -> CalibrationResult:
    """Closed-form self-calibration of model 1 (19), 3 (21)+(19) or 4 (16)-(17)+(15) from rectangle views.

    Parameters
    ----------
    corners : (n, 4, 2) or (trials, n, 4, 2) array
        Image corners P1..P4 of Fig. 1 of one rectangle in each of n views (pixels, centres at integers);
        the batched form solves independent trials at once.
    model : {1, 3, 4}
        1: ``kx = ky = k`` with a known principal point, ``k`` from (19) (one view suffices); 3: ``k, u0, v0``
        from (21) and (19) (three views); 4: ``kx, ky, u0, v0`` from (17), (16) and (15) (four views).
    principal_point : (2,) array, optional
        Model 1 only: the known ``(u0, v0)``; without it, the image centre ``((W-1)/2, (H-1)/2)`` of
        ``image_size``.
    image_size : (W, H), optional
        Image size in pixels (model 1's default principal point).
    fp_eps : float
        Threshold on |F_p - 1| of (18) below which a group of sides counts as parallel in the image.
    cond_max : float
        Largest accepted condition number of the stacked system (17)/(21).

    Returns
    -------
    CalibrationResult
        ``kx, ky, u0, v0`` (floats; arrays ``(trials,)`` when batched, with ``valid`` flags), ``views_used``,
        ``rejected_views`` as ``(index, reason)`` pairs, the condition number ``cond``.

    Raises
    ------
    InputError
        Malformed corners, model or principal point.
    DegenerateGeometryError
        Fewer usable views than the model needs, an ill-conditioned stacked system (too few distinct views),
        or equations that give ``kx^2 <= 0`` or ``ky^2 <= 0`` (single problem only; batched trials are flagged
        ``valid == False`` and hold 0.0 instead).

    Notes
    -----
    Views are screened first: degenerate or non-convex quadrilaterals, groups of sides whose image lines are
    parallel within ``fp_eps`` (18) and, for model 1, views whose (19) gives ``k^2 <= 0`` are left out and
    reported. Every model uses all usable views in least squares; for models 3 and 4 this is the least-squares
    solution of (21)/(17) over all pairs of views (derivation in ``_solve_batch``), so no view is privileged.

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. III, eqs. (4)-(21).

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, calibrate, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=4, seed=0)   # exact corners, 4 views
    >>> bool(np.allclose(calibrate(v.corners, 4).array, [2499.9, 2364.1, 367.4, 285.2]))
    True
    """
    model = check_model(model)
    c = check_corners(corners)
    if c.ndim not in (3, 4):
        raise InputError(f"corners: expected shape (n, 4, 2) or (trials, n, 4, 2), got {list(c.shape)}")
    if not (np.isfinite(fp_eps) and 0 <= fp_eps < 1):
        raise InputError(f"fp_eps: expected a number in [0, 1), got {fp_eps!r}")
    batched = c.ndim == 4
    cb = c if batched else c[None]
    T, n = cb.shape[:2]
    if n == 0:
        raise InputError("corners: no views given")
    pp = _principal_point(model, principal_point, image_size, (T,))
    raw = _raw_terms(cb, fp_eps)
    k4, ok, use, cond, why = _solve_batch(raw, model, pp, cond_max)
    if batched:
        return CalibrationResult(kx=k4[:, 0], ky=k4[:, 1], u0=k4[:, 2], v0=k4[:, 3], model=model,
                                 principal_point_given=principal_point is not None, cond=cond,
                                 valid=ok, view_mask=use)
    code = raw.code[0].copy()
    code[(code == _OK) & ~use[0]] = _K2_NEG
    rejected = [(int(i), _reason(int(code[i]), raw, (0, int(i)), fp_eps)) for i in np.flatnonzero(code != _OK)]
    used = [int(i) for i in np.flatnonzero(use[0])]
    if not ok[0]:
        rej = "; ".join(f"view {i}: {r}" for i, r in rejected[:3]) + (" ..." if len(rejected) > 3 else "")
        if why[0] == 1:
            raise DegenerateGeometryError(
                f"corners: only {len(used)} of {n} views usable, model {model} needs at least {MIN_VIEWS[model]}"
                + (f" (rejected {rej})" if rejected else ""))
        if why[0] == 2:
            raise DegenerateGeometryError(
                f"corners: the stacked equations {'(21)' if model == 3 else '(17)'} of the {len(used)} usable views "
                f"are ill-conditioned (condition number {float(cond[0]):.3g} >= {cond_max:g}): the views' poses are "
                "too similar; add views from more distinct poses")
        raise DegenerateGeometryError(
            f"corners: the {len(used)} usable views are inconsistent: the equations give "
            f"{'k^2' if model == 3 else 'kx^2 or ky^2'} <= 0 (too much noise or not one rectangle's corners)")
    return CalibrationResult(kx=float(k4[0, 0]), ky=float(k4[0, 1]), u0=float(k4[0, 2]), v0=float(k4[0, 3]),
                             model=model, views_used=used, rejected_views=rejected,
                             principal_point_given=principal_point is not None, cond=float(cond[0]))
