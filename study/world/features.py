"""Image features from an image alone: a rectangle's corners P1..P4, its edges, a bar's axis and tip, a box's faces.

Pipeline of :func:`detect_quad_edges` (Sec. VI-A: "the Hough transform and least square method"; a coarse
polygon stands in for the Hough transform, the least-squares sub-pixel fit is the same). OpenCV does the
pixel loops; numpy touches only profiles, contours and a few patches, never the whole image or region:

1. *Coarse locate* (1/4 resolution): every 4th pixel of every 4th row (``cv2.resize``, nearest); pixels
   brighter than Otsu's threshold of the grey (or within ``tol`` grey levels of ``color``, RGB distance);
   the largest outer contour gives a region of interest (ROI): its box grown by 4 + 8 px + ``half_width``.
2. *Region* (full resolution, in the ROI): the same test; the largest outer contour (``cv2.findContours``,
   8-connected) filled (``cv2.drawContours``): the component with its holes filled (the P1 marker, anything
   drawn inside the quad), the same mask as scipy's ``binary_fill_holes`` of the 8-connected component
   (tested). A region touching the image border is refused (a corner may be out of the image). Grey is
   BT.601 luma (``cv2.cvtColor``); on renders only anti-aliased boundary pixels can differ from a channel mean.
3. *Coarse lines*: the convex hull of the contour simplified by ``cv2.approxPolyDP`` (2 % of its perimeter);
   of its sides, the four with the most contour pixels within 2 px (a cut corner or a bridge over a notch
   loses, like a weak Hough line), each refitted by total least squares (TLS) on the contour pixels of its
   middle 80 %. Lines are ordered by the direction of their outward normals and intersected into coarse corners.
4. *Sub-pixel edge points* (:func:`edge_points`, all four sides in one ``cv2.remap``): along each side, away
   from the corners, the image is sampled bilinearly along the edge normal, every 1 px along the side and
   every 0.5 px across it over +-``half_width``. With ``c_out`` the mean colour of a profile's 3 outer samples
   and ``c_in`` the quad's colour, the coverage ``alpha(d) = (I(d) - c_out).(c_in - c_out) / |c_in - c_out|^2``
   is a ramp from 1 to 0 and the edge point is its single 50 % crossing. For a box-filtered (anti-aliased)
   straight edge the ramp is symmetric about the true edge, so the crossing is unbiased; pixel centres are at
   integer (u, v). ``c_in`` is the per-channel median of the samples 3-4 px inside the coarse sides over their
   central 70 % (:data:`INNER_DEPTH`): as far from the edge as the ``c_out`` samples, so that a blur biases
   both alike and the biases cancel.
5. *Lines*: TLS on the edge points with two rounds of outlier rejection (3 MAD, floor 0.25 px).
   *Corners*: intersections of adjacent lines.
6. *Checks and order*: the coverage check (:func:`coverage_check`: the fitted quadrilateral must explain the
   segmented region; occluders are tolerated if every side keeps half of its edge points, background-
   coloured notches are not), then P1 is the corner at the marker patch (:func:`_marker_corner`: pixels
   inside the quad whose colour differs from the quad's) and P1 -> P2 -> P3 -> P4 runs so that the signed
   area ``sum(u_i v_{i+1} - u_{i+1} v_i)`` is negative. That is the order of Fig. 1's P1..P4 = [a,b], [-a,b],
   [-a,-b], [a,-b] when the rectangle is seen from its front (+z) side, in an image with v pointing down.
   Without a marker, ``marker=False`` starts at the corner with the smallest ``u + v``.

Every failure raises :class:`FeatureError` naming the image and the reason; bad input raises
:class:`InputError`. On clean 768x576 renders the corners are within 0.025 px RMS of the analytic
projection, like the previous scipy/Hough implementation of this module, at about 10x its speed
(``make bench``: results/bench/detection.csv).
"""
from __future__ import annotations

import itertools
import math
from typing import Any, Sequence

import cv2
import numpy as np

from study.errors import FeatureError, InputError
from study.world.images import bilinear
from study.world.primitives import MARKER_INSET, MARKER_SIZE

MIN_AREA_PX = 150
COARSE_STEP = 4  # subsampling of the coarse locate (pixels)
REGION = 8  # value of the region's pixels in its filled mask


# ------------------------------------------------------------------------------------------------ helpers
def _check_image(rgb: Any, name: str) -> np.ndarray:
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.shape[0] < 8 or img.shape[1] < 8:
        raise InputError(f"{name}: expected an (H, W, 3) RGB image, got shape {list(img.shape)}")
    if img.dtype != np.uint8:
        raise InputError(f"{name}: expected uint8 pixels, got {img.dtype}")
    return np.ascontiguousarray(img[..., :3])


def _color255(color: Sequence[float], name: str) -> np.ndarray:
    c = np.asarray(color, dtype=float).reshape(-1)
    if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
        raise InputError(f"{name}: expected an (r, g, b) colour of floats in [0, 1], got {color!r}")
    return c * 255.0


def _grey(img: np.ndarray) -> np.ndarray:
    """The grey of the segmentation: BT.601 luma ``0.299 r + 0.587 g + 0.114 b`` (``cv2.cvtColor``, 5x
    faster here than the channel mean ``(r + g + b) // 3``)."""
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)


def _color_mask(img: np.ndarray, color255: np.ndarray, tol: float) -> np.ndarray:
    """uint8 mask (255) of the pixels whose RGB distance to ``color255`` is below ``tol`` grey levels."""
    lut = ((np.arange(256, dtype=np.float32)[:, None] - color255.astype(np.float32)[None, :]) ** 2)[None]
    d2 = cv2.transform(cv2.LUT(img, lut), np.ones((1, 3)))
    return cv2.compare(d2, float(tol * tol), cv2.CMP_LT)


def _otsu_level(grey: np.ndarray) -> int:
    """Otsu's threshold ``k`` of a uint8 image: the bright class is ``grey > k``."""
    k, _ = cv2.threshold(grey, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return int(k)


def _outer_contours(mask: np.ndarray) -> tuple:
    return cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)[0]


#: Another region at least this fraction of the chosen (largest) one's area makes the choice ambiguous: a warning.
RIVAL_AREA_RATIO = 0.7


def _filled_px(c: np.ndarray) -> float:
    """Pixel count of the filled region of an outer contour (Pick: area + perimeter / 2 + 1)."""
    return cv2.contourArea(c) + 0.5 * cv2.arcLength(c, True) + 1.0


def _segment(img: np.ndarray, color255: np.ndarray | None, tol: float, grey_level: int | None) -> np.ndarray:
    """uint8 mask (255) of the region's pixels: grey > ``grey_level``, or within ``tol`` of ``color255``."""
    if color255 is None:
        return cv2.compare(_grey(img), grey_level, cv2.CMP_GT)
    return _color_mask(img, color255, tol)


def _region(img: np.ndarray, color: Sequence[float] | None, tol: float, margin: int,
            name: str, rivals: list | None = None) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """The region (module doc, steps 1-2): its outer contour (N, 2) in full-image pixels, its filled mask
    (uint8, :data:`REGION` inside) over the ROI, and the ROI's offset ``(v0, u0)``. ``rivals``, when given, is
    filled with ``(u, v)`` of the chosen region's centre, ``(u, v)`` of another region's centre and its area
    ratio, for every other region at least :data:`RIVAL_AREA_RATIO` as large (coarse image)."""
    rivals = [] if rivals is None else rivals
    H, W = img.shape[:2]
    s = COARSE_STEP
    small = cv2.resize(img, (W // s, H // s), interpolation=cv2.INTER_NEAREST)  # pixel (s*j, s*i)
    level = c255 = None
    if color is None:
        what = "bright quadrilateral"
        grey = _grey(small)
        lo, hi, _, _ = cv2.minMaxLoc(grey)
        if hi - lo < 40:
            raise FeatureError(f"{name}: no {what} found (no contrast)")
        level = _otsu_level(grey)
        small_mask = cv2.compare(grey, level, cv2.CMP_GT)
    else:
        c255 = _color255(color, "color")
        what = f"region of colour {tuple(round(float(c), 3) for c in color)}"
        small_mask = _color_mask(small, c255, tol)
    cs = _outer_contours(small_mask)
    if not cs:
        raise FeatureError(f"{name}: no {what} found")
    big = max(cs, key=_filled_px)
    x, y, w, h = cv2.boundingRect(big)
    # other regions of the same kind nearly as large: the choice of the largest is then a guess (two equal
    # rectangles in one image); the caller warns, naming the one taken and the others
    rivals.clear()
    for c in cs:
        if c is not big and _filled_px(c) >= RIVAL_AREA_RATIO * _filled_px(big) and _filled_px(c) * s * s >= MIN_AREA_PX:
            rx, ry, rw, rh = cv2.boundingRect(c)
            rivals.append(((x + 0.5 * w) * s, (y + 0.5 * h) * s, (rx + 0.5 * rw) * s, (ry + 0.5 * rh) * s,
                           _filled_px(c) / _filled_px(big)))
    g = s + margin
    box = (max(y * s - g, 0), max(x * s - g, 0), min((y + h) * s + g, H), min((x + w) * s + g, W))
    for _ in range(2):
        v0, u0, v1, u1 = box
        mask = _segment(img[v0:v1, u0:u1], c255, tol, level)
        cs = _outer_contours(mask)
        if not cs:
            raise FeatureError(f"{name}: no {what} found")
        cnt = max(cs, key=_filled_px)
        bx, by, bw, bh = cv2.boundingRect(cnt)
        # the region reaches the ROI's edge inside the image: the coarse stage missed part of it
        cut = ((bx == 0 and u0 > 0) or (by == 0 and v0 > 0) or (bx + bw == u1 - u0 and u1 < W)
               or (by + bh == v1 - v0 and v1 < H))
        if not cut:
            break
        box = (0, 0, H, W)
    filled = np.zeros_like(mask)
    cv2.drawContours(filled, [cnt], -1, REGION, cv2.FILLED)
    # the region's pixel count (holes not filled); a contour pixel is visited at most 4 times by the trace
    n_px = len(cnt) // 4 if len(cnt) // 4 >= MIN_AREA_PX else cv2.countNonZero(cv2.bitwise_and(mask, filled))
    if n_px < MIN_AREA_PX:
        raise FeatureError(f"{name}: no {what} found (largest region {int(n_px)} px)")
    if bx + u0 == 0 or by + v0 == 0 or bx + bw + u0 == W or by + bh + v0 == H:
        raise FeatureError(f"{name}: the {what} touches the image border (a corner may be out of the image)")
    return cnt.reshape(-1, 2) + np.array([u0, v0]), filled, (v0, u0)


def _tls(p: np.ndarray) -> np.ndarray:
    """Total-least-squares line ``[nx, ny, c]`` (unit normal, ``n . x = c``) of points (n, 2), closed form."""
    n = len(p)
    q = p - p[0]  # moments about a point of the set (no cancellation)
    M = q.T @ q
    m0, m1 = (np.ones(n) @ q) / n
    sxx, syy, sxy = M[0, 0] - n * m0 * m0, M[1, 1] - n * m1 * m1, M[0, 1] - n * m0 * m1
    th = 0.5 * math.atan2(2.0 * sxy, sxx - syy)  # direction of the largest spread
    n0, n1 = -math.sin(th), math.cos(th)
    return np.array([n0, n1, n0 * (p[0, 0] + m0) + n1 * (p[0, 1] + m1)])


def _intersect(l1: np.ndarray, l2: np.ndarray) -> np.ndarray:
    """Intersection of lines ``n . x = c`` given as ``[nx, ny, c]`` (Cramer's rule)."""
    det = l1[0] * l2[1] - l1[1] * l2[0]
    if abs(det) < 1e-6:
        raise FeatureError("adjacent sides are parallel in the image")
    return np.array([(l1[2] * l2[1] - l1[1] * l2[2]) / det, (l1[0] * l2[2] - l1[2] * l2[0]) / det])


def _coarse_lines(contour: np.ndarray, name: str) -> list[np.ndarray]:
    """Four coarse lines ``[nx, ny, c]`` (module doc, step 3), unoriented and unordered.

    The region's convex hull, simplified by ``cv2.approxPolyDP`` (tolerance 2 % of its perimeter), gives
    candidate sides; like the strongest lines of a Hough transform, the four sides with the most contour
    pixels within 2 px are kept (a cut corner or a short bridge over a notch loses) and refitted by TLS on
    those pixels away from their ends.
    """
    hull = cv2.convexHull(contour.astype(np.int32))
    poly = cv2.approxPolyDP(hull, 0.02 * cv2.arcLength(hull, True), True).reshape(-1, 2).astype(float)
    if len(poly) < 4:
        raise FeatureError(f"{name}: the region is not a quadrilateral (found {len(poly)} sides)")
    pts = contour.astype(float)
    cands = []
    for i in range(len(poly)):  # side i from poly[i] to poly[i + 1]
        a, b = poly[i], poly[(i + 1) % len(poly)]
        L = math.hypot(b[0] - a[0], b[1] - a[1])
        if L < 2:
            continue
        t = (b - a) / L
        q = pts - a
        along = q @ t
        near = np.abs(q @ [-t[1], t[0]]) < 2.0
        support = np.count_nonzero(near & (along > -0.1 * L) & (along < 1.1 * L))
        inner = near & (along > 0.1 * L) & (along < 0.9 * L)
        line = _tls(pts[inner]) if np.count_nonzero(inner) >= 5 else np.array([-t[1], t[0], -t[1] * a[0] + t[0] * a[1]])
        cands.append((support, line))
    if len(cands) < 4:
        raise FeatureError(f"{name}: the region is not a quadrilateral (found {len(cands)} sides)")
    return [ln for _, ln in sorted(cands, key=lambda c: -c[0])[:4]]


def _pixel_colors(img: np.ndarray, px: np.ndarray) -> np.ndarray:
    """RGB float32 (n, 3) of the pixels ``px`` (n, 2) integer (u, v) of ``img`` (one flat gather)."""
    return np.take(img.reshape(-1, 3), px[:, 1] * img.shape[1] + px[:, 0], axis=0).astype(np.float32)


def _sample(img: np.ndarray, off: tuple[int, int], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear RGB samples ``(..., 3)`` of the ROI ``img`` (offset ``off = (v0, u0)``) at full-image
    ``(u, v)`` (pixel centres at integers), by ``cv2.remap``; outside the ROI the border pixel is repeated.
    A uint8 image gives samples rounded to integer grey levels (corners move by <= 0.001 px, measured); a
    float32 image gives exact bilinear interpolation (within 2e-5 grey levels)."""
    shp = u.shape
    mx = np.asarray(u - off[1], np.float32).reshape(shp if u.ndim == 2 else (-1, 1))
    my = np.asarray(v - off[0], np.float32).reshape(shp if v.ndim == 2 else (-1, 1))
    out = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(shp + (3,))


#: depth (px inside the coarse side) of the samples whose median is the quad's colour ``c_in``: with the
#: coarse line ~0.5 px inside the edge they lie 3.5-4.5 px from it, like the 3 outer samples of ``c_out``
INNER_DEPTH = (3.0, 4.0)


def edge_points(img: np.ndarray, off: tuple[int, int], corners: np.ndarray, normals: np.ndarray,
                c_in: np.ndarray | None = None, half_width: float = 5.0, corner_margin: float = 6.0,
                step: float = 1.0, min_contrast: float = 30.0) -> tuple[list[np.ndarray], np.ndarray]:
    """50 %-crossing edge points of the four sides at once (module doc, step 4).

    Side ``k`` runs from ``corners[k - 1]`` to ``corners[k]`` with outward unit normal ``normals[k]``. The
    rules (module doc, step 4): ``corner_margin`` px
    (and at least 8 % of the side) skipped at each end; profiles with a colour contrast below
    ``min_contrast`` or without exactly one crossing (occlusion, the marker) are dropped; the crossing must
    lie within ``half_width - 1.5`` px of the coarse line. Returns 4 arrays (n_k, 2) of full-image points.
    """
    d = np.arange(-half_width, half_width + 1e-9, 0.5)
    a = corners[[3, 0, 1, 2]]  # side k from a[k] = corners[k - 1] to corners[k]
    e = corners - a
    L = np.hypot(e[:, 0], e[:, 1])
    m = np.maximum(corner_margin, 0.08 * L)
    count = np.where(L - 2 * m < 3, 0, np.floor((L - 2 * m + 1e-9) / step).astype(int) + 1)
    if count.sum() == 0:
        return [np.zeros((0, 2))] * 4, np.asarray(c_in if c_in is not None else np.zeros(3), np.float32)
    side = np.repeat(np.arange(4), count)
    s = m[side] + step * (np.arange(len(side)) - np.repeat(np.cumsum(count) - count, count))
    base = a[side] + (s / L[side])[:, None] * e[side]
    nrm = normals[side]
    d32 = d.astype(np.float32)
    pu = base[:, :1].astype(np.float32) + d32 * nrm[:, :1].astype(np.float32)
    pv = base[:, 1:].astype(np.float32) + d32 * nrm[:, 1:].astype(np.float32)
    prof = _sample(img, off, pu, pv).astype(np.float32)  # (S, D, 3)
    c_out = (prof[:, -1] + prof[:, -2] + prof[:, -3]) / 3  # 3 samples (1.5 px) at the outer end
    if c_in is None:  # the quad's colour: median over the central 70 % of the sides of the inner samples
        f = s / L[side]
        win = (d >= -INNER_DEPTH[1] - 1e-9) & (d <= -INNER_DEPTH[0] + 1e-9)
        if not win.any():  # a profile shorter than INNER_DEPTH: its innermost sample
            win = d == d[0]
        central = (f > 0.15) & (f < 0.85)
        inner = (prof[central] if central.any() else prof)[:, win].reshape(-1, 3)
        c_in = np.array([_median(c) for c in inner.T], np.float32)
    dc = np.asarray(c_in, np.float32) - c_out
    nn = np.einsum("si,si->s", dc, dc)
    ok = nn > min_contrast ** 2
    # alpha = (I - c_out).dc / |dc|^2 >= 0.5  <=>  I.dc >= c_out.dc + |dc|^2 / 2 (no division of the profile)
    g = np.matmul(prof, dc[:, :, None])[..., 0]  # I.dc, (S, D)
    g0 = np.einsum("si,si->s", c_out, dc)
    above = g >= (g0 + 0.5 * nn)[:, None]
    cross = above[:, :-1] & ~above[:, 1:]
    ncross = np.count_nonzero(cross, axis=1)
    idx = np.argmax(cross, axis=1)
    r = np.arange(len(base))
    nn1 = np.where(ok, nn, 1.0)
    a0, a1 = (g[r, idx] - g0) / nn1, (g[r, idx + 1] - g0) / nn1
    dd = d[idx] + (a0 - 0.5) / np.where(a0 == a1, 1.0, a0 - a1) * (d[1] - d[0])
    ok &= (ncross == 1) & (np.abs(dd) < half_width - 1.5)
    pts = (base + dd[:, None] * nrm)[ok]
    return np.split(pts, np.searchsorted(side[ok], [1, 2, 3])), np.asarray(c_in, np.float32)


def _median(x: np.ndarray) -> float:
    """Median of a 1-D array (``np.median`` without its overhead)."""
    n = len(x)
    k = n // 2
    if n % 2:
        return float(np.partition(x, k)[k])
    p = np.partition(x, (k - 1, k))
    return 0.5 * float(p[k - 1] + p[k])


#: A side's line RMS above both of these (px; and times the median of the four sides) means it is not one edge.
SIDE_RMS_MIN_PX, SIDE_RMS_RATIO = 0.3, 5.0


def _fit_line(pts: np.ndarray, name: str, side: str) -> tuple[np.ndarray, np.ndarray, float]:
    """TLS line of one side with two rounds of 3-MAD outlier rejection (floor 0.25 px)."""
    if len(pts) < 4:
        raise FeatureError(f"{name}: side {side} has too few clean edge points ({len(pts)}); occluded or too small")
    keep = np.ones(len(pts), bool)
    ln = _tls(pts)
    for _ in range(2):
        r = pts @ ln[:2] - ln[2]
        rk = r[keep]
        mad = 1.4826 * _median(np.abs(rk - _median(rk)))
        new = np.abs(r) <= max(3 * mad, 0.25)
        if np.count_nonzero(new) < 4:
            raise FeatureError(f"{name}: side {side} is not straight (edge points scatter)")
        if np.array_equal(new, keep):  # nothing changed: the next round (and the final fit) would repeat this one
            break
        keep = new
        ln = _tls(pts[keep])
    kept = pts[keep]
    r = kept @ ln[:2] - ln[2]
    return ln, kept, math.sqrt(r @ r / len(r))


_NEXT = {n: np.r_[1:n, 0] for n in (3, 4)}


def _signed_area(c: np.ndarray) -> float:
    """Shoelace area of a polygon (n, 2); negative for P1 -> P4 clockwise on screen (v down)."""
    nxt = _NEXT.get(len(c))
    if nxt is None:
        nxt = np.r_[1:len(c), 0]
    return 0.5 * float(c[:, 0] @ c[nxt, 1] - c[nxt, 0] @ c[:, 1])


_UNIT_SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], np.float32)


def homography_unit_square(quad: np.ndarray) -> np.ndarray:
    """The 3x3 homography taking (0,0), (1,0), (1,1), (0,1) to the 4 image points ``quad`` (4-point
    solve, ``cv2.getPerspectiveTransform``; scaled so that ``H[2, 2] = 1``)."""
    return cv2.getPerspectiveTransform(_UNIT_SQUARE, np.asarray(quad, np.float32))


def _quad_corners(lines: Sequence[np.ndarray], delta: float) -> np.ndarray:
    """Corners (4, 2) of the fitted quad with every side moved out by ``delta`` px (lines cyclically
    ordered, normals outward): ``{x : max_k (n_k . x - c_k) < delta}`` for a convex quad."""
    q = [np.array([ln[0], ln[1], ln[2] + delta]) for ln in lines]
    return np.array([_intersect(q[i], q[(i + 1) % 4]) for i in range(4)])


RASTER_SLACK = 1.0  # px: cv2.fillConvexPoly (shift 8) also fills pixels whose centres lie up to 0.61 px outside


def _dist(lines: Sequence[np.ndarray], u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Signed distance ``max_k (n_k . x - c_k)`` of points ``(u, v)`` to the quad (< 0 inside)."""
    u, v = u.astype(float), v.astype(float)
    d = u * lines[0][0] + v * lines[0][1] - lines[0][2]
    for ln in lines[1:]:
        np.maximum(d, u * ln[0] + v * ln[1] - ln[2], out=d)
    return d


def _exact(nz: np.ndarray | None, lines: Sequence[np.ndarray], off: tuple[int, int], d_lo: float,
           d_hi: float) -> np.ndarray:
    """Full-image pixels (n, 2) of ``cv2.findNonZero`` output ``nz`` (ROI offset ``off``) with
    ``d_lo < dist < d_hi``."""
    if nz is None:
        return np.zeros((0, 2), np.int64)
    nz = nz.reshape(-1, 2)
    u, v = nz[:, 0] + off[1], nz[:, 1] + off[0]
    d = _dist(lines, u, v)
    sel = (d > d_lo) & (d < d_hi)
    return np.stack([u[sel], v[sel]], axis=1).astype(np.int64)


_PAIRS = np.array(list(itertools.combinations(range(4), 2))).T  # the 6 pairs of the 4 lines


def _polyline_dist_range(lines: Sequence[np.ndarray], contour: np.ndarray) -> tuple[float, float]:
    """Exact minimum and maximum of ``dist`` (``_dist``) over the closed polyline through the contour pixels.

    ``dist`` is convex and piecewise linear along each step: its maximum is at an end, and so is its
    minimum where one line is the largest at both ends (that line is then the largest all along); the few
    steps around a corner are minimised over their ends and the points where two lines' values cross."""
    u, v = contour[:, 0].astype(float), contour[:, 1].astype(float)
    F = [u * ln[0] + v * ln[1] - ln[2] for ln in lines]  # line values at the contour pixels
    d = np.maximum(np.maximum(F[0], F[1]), np.maximum(F[2], F[3]))
    turn = np.zeros(len(d), bool)  # steps i -> i + 1 whose largest line changes
    for f in F:
        top = f >= d
        turn |= top != np.roll(top, -1)
    lo = float(d.min())
    idx = np.nonzero(turn)[0]
    if len(idx):
        Fm = np.stack(F, axis=1)
        a = Fm[idx]  # line values at the step's start and their slopes along the step
        b = Fm[(idx + 1) % len(d)] - a
        i, j = _PAIRS
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = (a[:, j] - a[:, i]) / (b[:, i] - b[:, j])
        cross = np.clip(np.where(np.isnan(cross), 0.0, cross), 0.0, 1.0)  # +-inf clipped to 1 / 0
        tau = np.concatenate([np.zeros((len(a), 1)), np.ones((len(a), 1)), cross], axis=1)  # (m, 8) candidates
        lo = min(lo, float((a[:, None, :] + tau[..., None] * b[:, None, :]).max(axis=2).min()))
    return lo, float(d.max())


_PROBE_F = np.linspace(0.1, 0.9, 10)[:, None]  # the probes' positions along each side


def coverage_check(img: np.ndarray, lines: Sequence[np.ndarray], corners: np.ndarray, contour: np.ndarray,
                   comp: np.ndarray, off: tuple[int, int], thr: float, poly_area: float, name: str,
                   fast_path: bool = True) -> None:
    """The coverage check (module doc, step 6): raises :class:`FeatureError` unless the fitted quad explains
    the region. With ``dist`` the distance to the fitted quad (``_dist``) and ``comp`` the region over the ROI:

    * ``ring`` (not in the region, ``2 < dist < 5``) must hold >= 10 pixels (background around the quad);
    * ``extra`` (in the region, ``dist > 1.5``) plus ``notch`` (not in the region, ``dist < -1.5``, within
      ``thr`` grey levels of the background colour: the median of every other ring pixel) must not exceed
      2 % of the quad's area + 10 px.

    The decisions are those of the exact sets, but no distance map of the whole ROI is made:

    * Fast path (the usual case): ``extra`` is empty if every contour pixel has ``dist <= 1.5`` (``dist`` is
      convex, the region lies in the contour's hull); no pixel of ``Q(-1.5) = {dist < -1.5}`` is outside the
      region (no ``hole``, so no ``notch``) if the closed polyline through the contour pixels (the region's
      boundary) stays at ``dist >= -1.5`` (:func:`_polyline_dist_range`) and the quad's centre, inside
      ``Q(-1.5)``, is in the region; the ring has >= 10 pixels if 10 of 40 probe pixels 3.5 px outside the
      sides are ring pixels.
    * Otherwise nested offset quads are rasterised into one level map (0 outside ``Q(5)``, 1 in ``Q(5)``, 2 in
      ``Q(2 - s)``, 3 in ``Q(1.5 - s)``, 4 in ``Q(-1.5)``, ``s`` the raster slack); with the region bit it gives
      a superset of each set, whose pixels are then tested by their exact distance.
    """
    shape = comp.shape
    f = _PROBE_F
    a = corners[[3, 0, 1, 2]]  # side k from corners[k - 1] to corners[k]
    nrm = np.array([ln[:2] for ln in lines])
    probe = np.rint((a[:, None] + f * (corners - a)[:, None] + 3.5 * nrm[:, None]).reshape(-1, 2)).astype(
        np.int64) - [off[1], off[0]]
    probe = probe[(probe >= 0).all(axis=1) & (probe[:, 0] < shape[1]) & (probe[:, 1] < shape[0])]
    dp = _dist(lines, probe[:, 0] + off[1], probe[:, 1] + off[0])
    n_ring = np.count_nonzero((dp > 2.0) & (dp < 5.0) & (comp[probe[:, 1], probe[:, 0]] == 0))
    cen = np.rint(corners.mean(axis=0)).astype(int) - [off[1], off[0]]
    d_lo, d_hi = _polyline_dist_range(lines, contour)
    if fast_path and (n_ring >= 10 and d_hi <= 1.5 and d_lo >= -1.5
            and 0 <= cen[0] < shape[1] and 0 <= cen[1] < shape[0] and comp[cen[1], cen[0]]
            and _dist(lines, np.array([cen[0] + off[1]]), np.array([cen[1] + off[0]]))[0] < -1.5):
        return
    level = np.zeros(comp.shape, np.uint8)
    for value, delta in ((1, 5.0), (2, 2.0 - RASTER_SLACK), (3, 1.5 - RASTER_SLACK), (4, -1.5)):
        pts = _quad_corners(lines, delta) - [off[1], off[0]]
        cv2.fillConvexPoly(level, np.rint(pts * 256).astype(np.int32), value, cv2.LINE_8, 8)
    code = cv2.bitwise_or(level, comp)  # + REGION (8) in the region
    ring_c = cv2.findNonZero(cv2.inRange(code, 1, 1))
    # >= 10 exact ring pixels among a subsample of the candidates suffices; else count them all
    if ring_c is None or (len(_exact(ring_c[::8], lines, off, 2.0, 5.0)) < 10
                          and len(_exact(ring_c, lines, off, 2.0, 5.0)) < 10):
        raise FeatureError(f"{name}: the quadrilateral fills its surroundings (no background around it)")
    extra_c, hole_c = cv2.inRange(code, REGION, REGION + 2), cv2.inRange(code, 4, 4)
    limit = 0.02 * poly_area + 10
    if cv2.countNonZero(extra_c) + cv2.countNonZero(hole_c) <= limit:  # upper bounds of extra and notch
        return
    extra = len(_exact(cv2.findNonZero(extra_c), lines, off, 1.5, np.inf))
    hole = _exact(cv2.findNonZero(hole_c), lines, off, -np.inf, -1.5)
    ring = _exact(ring_c, lines, off, 2.0, 5.0)
    c_bg = np.array([_median(c) for c in _pixel_colors(img, ring[::2]).T], np.float32)
    hc = _pixel_colors(img, hole) - c_bg
    notch = int((np.einsum("ij,ij->i", hc, hc) < thr ** 2).sum())
    if extra + notch > limit:
        raise FeatureError(f"{name}: the region is not a quadrilateral")


#: Most pixels of a marker patch that :func:`_marker_corner` tests (a larger patch is subsampled on a grid).
MARKER_SAMPLES = 100


def _marker_corner(img: np.ndarray, lines: Sequence[np.ndarray], corners: np.ndarray, c_quad: np.ndarray,
                   thr: float, name: str) -> tuple[int, np.ndarray | None]:
    """Index of the corner that carries the P1 marker and the marker's centroid (full-image pixels).

    For each corner taken as P1 the quad's homography maps pixels to
    rectangle coordinates ``(s, t)``; the score is the fraction of the marker patch ``s, t`` in
    ``[MARKER_INSET, MARKER_INSET + MARKER_SIZE]`` (shrunk by 15 % of its size) whose pixels lie > 1 px
    inside the fitted quad and differ from the quad's colour by more than ``thr`` grey levels. Only the
    pixels of the rasterised patch (a superset) are tested, every ``k``-th pixel of every ``k``-th row when a
    patch has more than :data:`MARKER_SAMPLES` pixels (``k`` the smallest step that keeps about that many). Best
    >= 0.6 and runner-up < 0.35, else refused.
    """
    H, W = img.shape[:2]
    lo, hi = MARKER_INSET + 0.15 * MARKER_SIZE, MARKER_INSET + 0.85 * MARKER_SIZE
    Hm = homography_unit_square(corners)
    Hi = np.linalg.inv(Hm)
    # the four candidate patches in the unit square of corners[0] as P1: corner i taken as P1 turns the square
    # by i quarter turns, (x, y) -> (1 - y, x); patch i is [lo, hi]^2 turned i times (disjoint: hi < 1/2)
    sq = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]])
    pat = np.empty((4, 4, 2))
    pat[0] = sq
    for i in range(1, 4):
        pat[i, :, 0], pat[i, :, 1] = 1.0 - pat[i - 1, :, 1], pat[i - 1, :, 0]
    q = np.c_[pat.reshape(16, 2), np.ones(16)] @ Hm.T
    q = (q[:, :2] / q[:, 2:]).reshape(4, 4, 2)  # the patches in the image (convex)
    c0, r0 = np.maximum(np.floor(q.reshape(16, 2).min(axis=0)).astype(int) - 1, 0)
    c1, r1 = np.minimum(np.ceil(q.reshape(16, 2).max(axis=0)).astype(int) + 2, [W, H])
    scores, hits = [0.0] * 4, [None] * 4
    nz = None
    # a patch of more than MARKER_SAMPLES pixels is tested on every k-th pixel of every k-th row
    k = max(1, int(math.sqrt(max(abs(_signed_area(qi)) for qi in q) / MARKER_SAMPLES)))
    if c1 - c0 >= 2 and r1 - r0 >= 2:
        blk = np.zeros((r1 - r0, c1 - c0), np.uint8)
        for i in range(4):  # patch i's raster (value i + 1), a superset of it (RASTER_SLACK), tested exactly below;
            # the rasters are disjoint: the patches lie (1 - 2 hi) of a side > 7 px apart in any region this size
            cv2.fillConvexPoly(blk, np.rint((q[i] - [c0, r0]) * 256).astype(np.int32), i + 1, cv2.LINE_8, 8)
        if k > 1:
            blk = np.ascontiguousarray(blk[::k, ::k])
        nz = cv2.findNonZero(blk)
    if nz is not None:
        nz = nz.reshape(-1, 2)
        pid = blk[nz[:, 1], nz[:, 0]].astype(np.intp) - 1
        u, v = nz[:, 0] * k + float(c0), nz[:, 1] * k + float(r0)
        w = Hi[2, 0] * u + Hi[2, 1] * v + Hi[2, 2]
        s_ = (Hi[0, 0] * u + Hi[0, 1] * v + Hi[0, 2]) / w
        t_ = (Hi[1, 0] * u + Hi[1, 1] * v + Hi[1, 2]) / w
        lo_s, hi_s = pat[:, :, 0].min(axis=1), pat[:, :, 0].max(axis=1)
        lo_t, hi_t = pat[:, :, 1].min(axis=1), pat[:, :, 1].max(axis=1)
        sel = (s_ > lo_s[pid]) & (s_ < hi_s[pid]) & (t_ > lo_t[pid]) & (t_ < hi_t[pid])
        u, v, pid = u[sel], v[sel], pid[sel]
        n = np.bincount(pid, minlength=4)
        # only pixels > 1 px inside the quad count (a patch is convex: all of its pixels are if its corners are)
        inside = _dist(lines, u, v) < -1.0
        u, v, pid = u[inside], v[inside], pid[inside]
        col = np.take(img.reshape(-1, 3), (v * W + u).astype(np.int64), axis=0).astype(np.float32) - c_quad
        hit = np.einsum("ij,ij->i", col, col) > thr * thr
        nh = np.bincount(pid[hit], minlength=4)
        for i in range(4):
            if n[i] >= 4:
                scores[i] = nh[i] / n[i]
            m = hit & (pid == i)
            hits[i] = (u[m], v[m])
    order = np.argsort(scores)[::-1]
    best, second = scores[order[0]], scores[order[1]]
    if best < 0.6:
        raise FeatureError(f"{name}: no P1 marker inside the quadrilateral (seen from the back, or unmarked)")
    if second >= 0.35:
        raise FeatureError(f"{name}: the P1 marker is ambiguous (off-colour patches at two corners)")
    u, v = hits[order[0]]
    return int(order[0]), np.array([u.mean(), v.mean()])


# ------------------------------------------------------------------------------------------- public API
def detect_quad_edges(rgb: np.ndarray, color: Sequence[float] | None = None, *, marker: bool = True,
                      tol: float = 60.0, half_width: float = 5.0, min_contrast: float = 30.0,
                      name: str = "image") -> dict:
    """A quadrilateral's four sides and corners P1..P4 from an image (module doc, steps 1-6).

    Parameters
    ----------
    rgb : (H, W, 3) or (H, W, 4) uint8 array
        The image.
    color : (r, g, b) floats in [0, 1], optional
        The region's colour (RGB distance < ``tol`` grey levels); default: the largest region brighter than
        Otsu's threshold of the grey.
    marker : bool
        Order the corners by the P1 marker patch; ``False`` starts at the corner with the smallest ``u + v``.
    tol : float
        Colour tolerance (grey levels) of the segmentation and of the marker and notch tests (at least 40).
    half_width : float
        Half length (px) of the edge profiles across each side.
    min_contrast : float
        Least colour contrast (grey levels) between a profile's two ends.
    name : str
        Name of the image in error messages.

    Returns
    -------
    dict
        ``{"corners": (4, 2) P1..P4, "lines": (4, 3) [nx, ny, c] with nx u + ny v = c for the sides P1P2,
        P2P3, P3P4, P4P1, "edge_points": 4 arrays (n_i, 2), "line_rms": (4,) px, "marker_uv": (2,) or None,
        "area_px": float, "warnings": [str]}`` (``warnings``: other regions nearly as large as the one taken).

    Raises
    ------
    FeatureError
        No clean quadrilateral (no region, a region touching the border, not four sides, an occluded side,
        a missing or ambiguous marker, ...), with the image's name and the reason.
    InputError
        ``rgb`` is not an 8-bit RGB image or ``color`` is not a colour.
    """
    img = _check_image(rgb, name)
    H, W = img.shape[:2]
    margin = 8 + int(np.ceil(half_width))
    rivals: list = []
    contour, comp, off = _region(img, color, tol, margin, name, rivals)
    cen = contour.mean(axis=0)
    # outward normals (region inside), lines ordered by the normal's direction
    L = []
    for ln in _coarse_lines(contour, name):
        L.append(-ln if ln[:2] @ cen > ln[2] else ln)
    L = [L[i] for i in np.argsort([np.arctan2(ln[1], ln[0]) for ln in L])]
    try:
        corners = np.array([_intersect(L[i], L[(i + 1) % 4]) for i in range(4)])
    except FeatureError:
        raise FeatureError(f"{name}: the region is not a quadrilateral (parallel adjacent sides)") from None
    # corners[i] joins lines i and i+1; side k (line k) runs from corners[k-1] to corners[k]
    if not np.all(np.isfinite(corners)) or np.any(np.abs(corners - cen) > 4 * max(H, W)):
        raise FeatureError(f"{name}: the region is not a quadrilateral (sides do not close)")
    if (corners[:, 0].min() < 0 or corners[:, 1].min() < 0 or corners[:, 0].max() > W - 1
            or corners[:, 1].max() > H - 1):
        raise FeatureError(f"{name}: a corner is out of the image")
    # sub-pixel edges and least-squares lines
    normals = np.array([ln[:2] for ln in L])
    pts, c_quad = edge_points(img, (0, 0), corners, normals, half_width=half_width, min_contrast=min_contrast)
    fitted, epts, rms = [], [], []
    for k in range(4):
        ln, kept, r = _fit_line(pts[k], name, f"{k + 1}")
        fitted.append(-ln if ln[:2] @ normals[k] < 0 else ln)
        epts.append(kept)
        rms.append(r)
    # a side whose edge points do not lie on one line as well as the others' do took in another edge (an occluder's
    # side run along it, as a tool over a corner): its line, and the two corners on it, would be off by pixels
    rms_a = np.array(rms)
    worst = int(np.argmax(rms_a))
    med_rms = 0.5 * float(np.partition(rms_a, (1, 2))[1:3].sum())  # the median of the four
    if rms_a[worst] > max(SIDE_RMS_MIN_PX, SIDE_RMS_RATIO * med_rms):
        raise FeatureError(f"{name}: side {worst + 1} is not one straight edge (line RMS {rms_a[worst]:.2f} px against "
                           f"{med_rms:.2f} px of the others): occluded or not a quadrilateral")
    corners = np.array([_intersect(fitted[i], fitted[(i + 1) % 4]) for i in range(4)])
    # coverage check: the quad must explain the region; occluders are tolerated if every side keeps at
    # least half of its edge points, background-coloured notches (not a quadrilateral) are not
    poly_area = abs(_signed_area(corners))
    thr = max(tol, 40.0)
    coverage_check(img, fitted, corners, contour, comp, off, thr, poly_area, name)
    for k in range(4):
        usable = max(float(np.linalg.norm(corners[k] - corners[k - 1])) * 0.84 - 12.0, 1.0)
        if len(epts[k]) < 0.5 * usable:
            raise FeatureError(f"{name}: side {k + 1} is occluded ({len(epts[k])} clean edge points of ~{usable:.0f})")
    # order: P1 at the marker, P1->P2->P3->P4 with negative signed area (front view, v down)
    if _signed_area(corners) > 0:
        corners = corners[::-1].copy()
    marker_uv = None
    if marker:
        start, marker_uv = _marker_corner(img, fitted, corners, c_quad, thr, name)
    else:
        start = int(np.argmin(corners.sum(axis=1)))
    corners = corners[[(start + i) % 4 for i in range(4)]]
    # the fitted line through corners P_i and P_i+1 (zero residual at both) is side P_i P_i+1
    lines_out, pts_out, rms_out = [], [], []
    Fl = np.array(fitted)
    res = np.abs(corners @ Fl[:, :2].T - Fl[:, 2])  # (corner, line)
    pair = res + res[_NEXT[4]]  # corners i and i + 1 against every line
    for i in range(4):
        best = int(np.argmin(pair[i]))
        lines_out.append(fitted[best])
        pts_out.append(epts[best])
        rms_out.append(rms[best])
    warns = [f"{len(rivals) + 1} regions of nearly the same size: took the one centred near ({r[0]:.0f}, {r[1]:.0f}) "
             f"px, not the one near ({r[2]:.0f}, {r[3]:.0f}) px ({100 * r[4]:.0f} % of its area); give --color or crop "
             "the image if that is the wrong one" for r in rivals[:3]]
    return {"corners": corners, "lines": np.array(lines_out), "edge_points": pts_out,
            "line_rms": np.array(rms_out), "marker_uv": marker_uv, "area_px": poly_area, "warnings": warns}


def detect_rectangle(rgb: np.ndarray, color: Sequence[float] | None = None, *, marker: bool = True,
                     tol: float = 60.0, name: str = "image") -> np.ndarray:
    """Corners P1..P4 of a rectangle in an image, to sub-pixel precision, in the order of Fig. 1.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array
        The image.
    color : (r, g, b) floats in [0, 1], optional
        The rectangle's colour; default: the largest bright quadrilateral (Otsu threshold).
    marker : bool
        The rectangle carries the P1 marker patch (:mod:`study.world.primitives`); without it the corners start
        at the one with the smallest ``u + v``.
    tol : float
        Colour tolerance (RGB distance, grey levels) of the segmentation.
    name : str
        Name of the image in error messages.

    Returns
    -------
    (4, 2) array
        ``[u, v]`` of P1..P4 (pixel centres at integers): the intersections of least-squares lines through
        sub-pixel edge points (the 50 % coverage crossings along each side's normal); P1 -> P4 with negative
        signed area (the front of the rectangle seen in an image with v down).

    Raises
    ------
    FeatureError
        No clean quadrilateral (occluded side, region touching the image border, ambiguous marker, ...).

    References
    ----------
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, Sec. VI-A ("the Hough transform and least square method");
    :func:`detect_quad_edges` describes the pipeline.

    Examples
    --------
    >>> import numpy as np
    >>> from study import detect_rectangle
    >>> from study.world.drawn import draw_quad          # an exactly drawn test image
    >>> C = [[100.3, 80.7], [110.9, 300.2], [420.6, 330.4], [400.1, 60.8]]
    >>> img = np.repeat(draw_quad((480, 400), C, inside=220, outside=60, seed=1)[..., None], 3, axis=2)
    >>> bool(np.abs(detect_rectangle(img, marker=False) - C).max() < 0.1)
    True
    """
    return detect_quad_edges(rgb, color, marker=marker, tol=tol, name=name)["corners"]


# ----------------------------------------------------------------------------------------- bars and boxes
def color_mask(img: np.ndarray, color255: np.ndarray, tol: float) -> np.ndarray:
    """Boolean mask of the pixels whose RGB distance to ``color255`` is below ``tol`` grey levels.

    The float32 squared difference of each channel comes from a 256-entry table per channel (``cv2.LUT``), the
    three are summed in channel order: the float32 values of ``sum((img - color255) ** 2)`` without a float
    copy of the image."""
    c = np.asarray(color255, np.float32).reshape(3)
    lut = np.ascontiguousarray(((np.arange(256, dtype=np.float32)[:, None] - c[None, :]) ** 2)[None])
    sq = cv2.LUT(np.ascontiguousarray(img[..., :3]), lut)
    return (sq[..., 0] + sq[..., 1]) + sq[..., 2] < np.float32(tol) * np.float32(tol)


def _largest_component(mask: np.ndarray, name: str, what: str,
                       min_area: int = MIN_AREA_PX) -> tuple[np.ndarray, tuple[int, int]]:
    """The largest 8-connected component of ``mask`` (``cv2.connectedComponentsWithStats``; labels in raster
    order of their first pixel, the first of equal sizes wins), cropped to its bounding box grown by 6 px
    (clamped to the image), and the crop's offset ``(v0, u0)``. Refuses a component touching the image border."""
    n, lab, stats, _ = cv2.connectedComponentsWithStats(np.asarray(mask, np.uint8), connectivity=8, ltype=cv2.CV_32S)
    if n <= 1:
        raise FeatureError(f"{name}: no {what} found")
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    size = int(stats[k, cv2.CC_STAT_AREA])
    if size < min_area:
        raise FeatureError(f"{name}: no {what} found (largest region {size} px)")
    u, v, w, h = (int(x) for x in stats[k, :4])
    H, W = mask.shape
    if v == 0 or u == 0 or v + h == H or u + w == W:
        raise FeatureError(f"{name}: the {what} touches the image border (a corner may be out of the image)")
    v0, u0 = max(v - 6, 0), max(u - 6, 0)
    v1, u1 = min(v + h + 6, H), min(u + w + 6, W)
    return lab[v0:v1, u0:u1] == k, (v0, u0)


def _dilate(mask: np.ndarray, iterations: int) -> np.ndarray:
    """Binary dilation by the 3x3 cross, ``iterations`` times (scipy.ndimage.binary_dilation's default)."""
    return cv2.dilate(mask.astype(np.uint8), _CROSS, iterations=iterations).astype(bool)


_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def _disk_centre(img: np.ndarray, mask: np.ndarray, off: tuple[int, int], c_disk: np.ndarray, c_skip: np.ndarray,
                 tol: float, name: str) -> np.ndarray:
    """Centre of a disk-shaped blob (``mask``, a window of ``img`` at offset ``off = (v0, u0)``): 50 %-crossing
    edge points on 72 radial profiles from the blob's centroid, skipping directions where the outside is
    ``c_skip`` (the bar entering the tip sphere), then an algebraic least-squares circle fit; twice, from the
    refined centre."""
    vv, uu = np.nonzero(mask)
    c = np.array([(uu + off[1]).mean(), (vv + off[0]).mean()])
    r0 = np.sqrt(mask.sum() / np.pi)
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    hw = min(4.0, 0.8 * r0)
    for _ in range(2):
        d = np.arange(-hw, hw + 1e-9, 0.25)
        base = c + r0 * dirs
        P = base[:, None, :] + d[None, :, None] * dirs[:, None, :]
        prof = bilinear(img, P[..., 0], P[..., 1])
        c_out = prof[:, -2:].mean(axis=1)
        # skip directions that meet the bar anywhere on the profile, and their angular neighbours
        hits = (((prof - c_skip) ** 2).sum(axis=2) < tol ** 2).any(axis=1)
        hits = hits | np.roll(hits, 1) | np.roll(hits, -1) | np.roll(hits, 2) | np.roll(hits, -2)
        ok = ~hits
        dc = c_disk - c_out
        nn = np.einsum("si,si->s", dc, dc)
        ok &= nn > 30.0 ** 2
        alpha = np.einsum("sdi,si->sd", prof - c_out[:, None, :], dc) / np.where(ok, nn, 1.0)[:, None]
        above = alpha >= 0.5
        cross = above[:, :-1] & ~above[:, 1:]
        ok &= cross.sum(axis=1) == 1
        idx = np.argmax(cross, axis=1)
        a0, a1 = alpha[np.arange(72), idx], alpha[np.arange(72), idx + 1]
        dd = d[idx] + (a0 - 0.5) / np.where(a0 == a1, 1.0, a0 - a1) * (d[1] - d[0])
        pts = (base + dd[:, None] * dirs)[ok]
        if len(pts) < 12:
            raise FeatureError(f"{name}: the bar tip is not a clean disk (occluded or too small)")
        A = np.c_[2 * pts, np.ones(len(pts))]
        sol = np.linalg.lstsq(A, (pts ** 2).sum(axis=1), rcond=None)[0]
        c = sol[:2]
        r0 = float(np.sqrt(max(sol[2] + c @ c, 1.0)))
    return c


def _window(crops: Sequence[tuple[np.ndarray, tuple[int, int]]]) -> tuple[tuple[int, int, int, int], list[np.ndarray]]:
    """The bounding window ``(v0, u0, v1, u1)`` of cropped masks ``(crop, (v0, u0))`` and each mask placed in it."""
    v0 = min(off[0] for _, off in crops)
    u0 = min(off[1] for _, off in crops)
    v1 = max(off[0] + c.shape[0] for c, off in crops)
    u1 = max(off[1] + c.shape[1] for c, off in crops)
    out = []
    for c, off in crops:
        m = np.zeros((v1 - v0, u1 - u0), bool)
        m[off[0] - v0:off[0] - v0 + c.shape[0], off[1] - u0:off[1] - u0 + c.shape[1]] = c
        out.append(m)
    return (v0, u0, v1, u1), out


def _weighted_blob(img: np.ndarray, mask: np.ndarray, off: tuple[int, int],
                   color255: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (full image) around ``mask`` (a window of ``img`` at offset ``off``, at least 5 px
    inside the window or at the image's edge) and their coverage weights of ``color255`` against the local
    background (the median colour of a ring around the mask)."""
    grown = _dilate(mask, 2)
    ring = _dilate(grown, 3) & ~grown
    bg = np.median(img[ring].astype(float), axis=0) if ring.any() else np.zeros(3)
    vv, uu = np.nonzero(grown)
    pix = img[vv, uu].astype(float)
    dc = color255 - bg
    w = np.clip((pix - bg) @ dc / max(dc @ dc, 1.0), 0.0, 1.0)
    return np.stack([uu + off[1], vv + off[0]], axis=1).astype(float), w


def detect_bar(rgb: np.ndarray, color: Sequence[float], tip_color: Sequence[float], *, tol: float = 60.0,
               name: str = "image") -> np.ndarray:
    """Two points ``[base end, tip end]`` (2, 2) on the image of a bar's axis (:class:`study.world.render.Bar`).

    The axis is the coverage-weighted principal axis of the bar's pixels; the tip point is the
    centre of a circle fitted to sub-pixel edge points of the tip sphere's outline (the image of the tip
    ``p1``, up to the perspective offset of a sphere's outline centre, ~ r^2/z^2 of its image distance
    from the principal point); the base point is the axis point at the far end of the bar's pixels.
    Raises :class:`FeatureError` when the bar or its tip is not found.
    """
    img = _check_image(rgb, name)
    c_bar = _color255(color, "color")
    c_tip = _color255(tip_color, "tip_color")
    # both components in one window of the image (each crop has a 6 px margin: every dilation below stays
    # inside it, or stops at the image's edge as a dilation of the whole image would)
    (v0, u0, v1, u1), (tip, bar) = _window([_largest_component(color_mask(img, c_tip, tol), name, "bar tip", 12),
                                           _largest_component(color_mask(img, c_bar, tol), name, "bar", 20)])
    if not (_dilate(tip, 3) & bar).any():
        raise FeatureError(f"{name}: the bar tip does not touch the bar")
    tip_uv = _disk_centre(img, tip, (v0, u0), c_tip, c_bar, tol, name)
    bp, bw = _weighted_blob(img[v0:v1, u0:u1], bar & ~_dilate(tip, 2), (v0, u0), c_bar)
    c = (bp * bw[:, None]).sum(axis=0) / bw.sum()
    C = ((bp - c) * bw[:, None]).T @ (bp - c) / bw.sum()
    evals, evecs = np.linalg.eigh(C)
    if evals[1] < 4 * max(evals[0], 1e-9):
        raise FeatureError(f"{name}: the bar region is not elongated")
    d = evecs[:, 1]
    # the axis through the tip centre along d: use both to fix the line (tip centre is on the axis image)
    s = (bp - tip_uv) @ d
    if np.median(s) > 0:
        d, s = -d, -s
    # base end: the far end of the bar pixels (coverage > 0.5) along -d from the tip
    far = s[bw > 0.5].min()
    base_uv = tip_uv + far * d
    return np.array([base_uv, tip_uv])


def detect_box_faces(rgb: np.ndarray, color: Sequence[float], *, min_face_px: int = 300,
                     name: str = "image") -> list[dict]:
    """The visible faces of a box of base ``color`` (:class:`study.world.render.Box`: each face is the base colour
    times a fixed shade in [0.55, 1]), each as :func:`detect_quad_edges` output (``marker=False``: corners
    start at the smallest ``u + v``) plus ``"shade"``; largest face first.

    Pixels whose colour is a multiple ``s`` of the base colour (residual < 12 grey levels, s in [0.5, 1.02])
    form the box; peaks of the histogram of ``s`` are the faces. The corners shared by two faces come from
    both faces' fitted sides, so the box's edges (Sec. IV-B2: three edge directions give the rigid-object
    pose) are the faces' ``lines``. Faces that fail (edge-on slivers, occluded faces, two faces of equal
    shade merged) are skipped; FeatureError when no face is left.
    """
    img = _check_image(rgb, name)
    c = _color255(color, "color")
    f = img.astype(np.float32)
    sc = f @ c / float(c @ c)
    res = np.linalg.norm(f - sc[..., None] * c, axis=-1)
    box = (res < 12.0) & (sc > 0.5) & (sc < 1.02)
    comp, (ov, ou) = _largest_component(box, name, f"box of colour {tuple(round(float(x), 3) for x in color)}")
    s_in = sc[ov:ov + comp.shape[0], ou:ou + comp.shape[1]][comp]
    hist = np.bincount(np.clip(np.rint((s_in - 0.5) / 0.005).astype(int), 0, 104), minlength=105)
    peaks = []  # (shade, pixels) of every shade cluster of >= 20 px; faces are those >= min_face_px
    h = hist.copy()
    while True:
        j = int(np.argmax(h))
        if h[j] < 20:
            break
        lo, hi = max(j - 3, 0), min(j + 4, len(h))
        peaks.append((0.5 + 0.005 * j, int(hist[lo:hi].sum())))
        h[lo:hi] = 0
    big = [p for p in peaks if p[1] >= min_face_px]
    if not big:
        raise FeatureError(f"{name}: no box face found")
    faces, failed = [], []
    shades = np.array([p[0] for p in peaks])
    for shade, _ in sorted(big, key=lambda p: -p[1]):
        others = np.abs(shades - shade)
        gap = float(others[others > 1e-9].min()) if len(shades) > 1 else 0.2
        fc = np.clip(shade * c / 255.0, 0, 1)
        tol_f = float(max(3.0, min(40.0, 0.45 * gap * np.linalg.norm(c))))
        try:
            d = detect_quad_edges(img, fc, marker=False, tol=tol_f, min_contrast=min(30.0, 0.8 * gap * np.linalg.norm(c)),
                                  name=f"{name} (box face, shade {shade:.3f})")
        except FeatureError as exc:  # an edge-on sliver or an occluded face: skipped, reported if none is left
            failed.append(str(exc))
            continue
        d["shade"] = shade
        faces.append(d)
    if not faces:
        raise FeatureError(f"{name}: no clean box face ({failed[0]})")
    return faces
