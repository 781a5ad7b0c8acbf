"""Image features from an image alone: a rectangle's corners P1..P4, its edges, a bar's axis and tip.

Pipeline of :func:`detect_quad_edges` (Sec. VI-A: "the Hough transform and least square method"):

1. *Segmentation*: pixels near the given colour (RGB distance < ``tol`` grey levels), or, with no colour,
   pixels brighter than Otsu's threshold; the largest 8-connected component, holes filled (the P1 marker
   and anything drawn inside the quad). A component touching the image border is refused (a corner may be
   out of the image).
2. *Coarse lines*: a sequential Hough transform (1 deg x 1 px, refined by TLS on its support) on the component's boundary pixels: the
   strongest line, its supporting pixels removed, four times. Lines are ordered around the centroid and
   intersected into coarse corners.
3. *Sub-pixel edge points*: along each side, away from the corners, the image is sampled (bilinearly)
   along the edge normal; with ``c_in`` and ``c_out`` the mean colours at the profile's two ends, the
   coverage ``alpha(d) = (I(d) - c_out).(c_in - c_out) / |c_in - c_out|^2`` is a ramp from 1 to 0, and
   the edge point is its 50 % crossing. For a box-filtered (anti-aliased) straight edge the ramp is
   symmetric about the true edge, so the crossing is unbiased; pixel centres are at integer (u, v).
4. *Lines*: total least squares on the edge points with two rounds of outlier rejection (3 MAD).
   *Corners*: intersections of adjacent lines.
5. *Order*: P1 is the corner nearest the marker patch (pixels inside the quad whose colour differs from the
   quad's); P1 -> P2 -> P3 -> P4 runs so that the signed area ``sum(u_i v_{i+1} - u_{i+1} v_i)`` is
   negative. That is the order of Fig. 1's P1..P4 = [a,b], [-a,b], [-a,-b], [a,-b] when the rectangle is
   seen from its front (+z) side, in an image with v pointing down. Without a marker, ``marker=False``
   starts at the corner with the smallest ``u + v``.

A check that the fitted quadrilateral covers the segmented region (area agreement) rejects occluded or
non-quadrilateral regions. Every failure raises :class:`FeatureError` naming the image and the reason.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from study.errors import FeatureError, InputError
from study.world.primitives import MARKER_INSET, MARKER_SIZE

MIN_AREA_PX = 150


# ------------------------------------------------------------------------------------------------ helpers
def _check_image(rgb: Any, name: str) -> np.ndarray:
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] not in (3, 4) or img.shape[0] < 8 or img.shape[1] < 8:
        raise InputError(f"{name}: expected an (H, W, 3) RGB image, got shape {list(img.shape)}")
    if img.dtype != np.uint8:
        raise InputError(f"{name}: expected uint8 pixels, got {img.dtype}")
    return img[..., :3]


def _color255(color: Sequence[float], name: str) -> np.ndarray:
    c = np.asarray(color, dtype=float).reshape(-1)
    if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
        raise InputError(f"{name}: expected an (r, g, b) colour of floats in [0, 1], got {color!r}")
    return c * 255.0


def color_mask(img: np.ndarray, color255: np.ndarray, tol: float) -> np.ndarray:
    """Pixels whose RGB distance to ``color255`` is below ``tol`` grey levels."""
    d = img.astype(np.float32) - color255.astype(np.float32)
    return np.einsum("...i,...i->...", d, d) < tol * tol


def _otsu(gray: np.ndarray) -> float:
    hist = np.bincount(gray.ravel(), minlength=256).astype(float)
    p = hist / hist.sum()
    w = np.cumsum(p)
    mu = np.cumsum(p * np.arange(256))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (mu[-1] * w - mu) ** 2 / (w * (1 - w))
    s[~np.isfinite(s)] = 0
    return float(np.argmax(s)) + 0.5


def _largest_component(mask: np.ndarray, name: str, what: str,
                       min_area: int = MIN_AREA_PX) -> tuple[np.ndarray, tuple[int, int]]:
    """The largest 8-connected component of ``mask``, cropped to its bounding box grown by 6 px (clamped
    to the image), and the crop's offset ``(v0, u0)``. Refuses a component touching the image border."""
    from scipy import ndimage

    lab, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        raise FeatureError(f"{name}: no {what} found")
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    k = int(np.argmax(sizes))
    if sizes[k] < min_area:
        raise FeatureError(f"{name}: no {what} found (largest region {int(sizes[k])} px)")
    sv, su = ndimage.find_objects(lab)[k - 1]
    H, W = mask.shape
    if sv.start == 0 or su.start == 0 or sv.stop == H or su.stop == W:
        raise FeatureError(f"{name}: the {what} touches the image border (a corner may be out of the image)")
    v0, u0 = max(sv.start - 6, 0), max(su.start - 6, 0)
    v1, u1 = min(sv.stop + 6, H), min(su.stop + 6, W)
    return lab[v0:v1, u0:u1] == k, (v0, u0)


def _region(img: np.ndarray, color: Sequence[float] | None, tol: float, name: str) -> tuple[np.ndarray, tuple[int, int]]:
    from scipy import ndimage

    if color is None:
        gray = (img[..., 0].astype(np.uint16) + img[..., 1] + img[..., 2]) // 3
        what = "bright quadrilateral"
        if int(gray.max()) - int(gray.min()) < 40:
            raise FeatureError(f"{name}: no {what} found (no contrast)")
        mask = gray > _otsu(gray.astype(np.uint8))
    else:
        mask = color_mask(img, _color255(color, "color"), tol)
        what = f"region of colour {tuple(round(float(c), 3) for c in color)}"
    comp, off = _largest_component(mask, name, what)
    return ndimage.binary_fill_holes(comp), off


def _hough_lines(pts: np.ndarray, n_lines: int, name: str) -> list[tuple[float, float]]:
    """Sequential Hough transform: ``n_lines`` lines ``(theta, rho)``, ``u cos + v sin = rho``."""
    thetas = np.deg2rad(np.arange(0.0, 180.0, 1.0))
    cs, sn = np.cos(thetas), np.sin(thetas)
    lines = []
    if len(pts) > 1000:  # the coarse lines do not need every boundary pixel; a fixed random subset
        # (a regular stride would alias with the row-major order and drop whole sides)
        pts = pts[np.sort(np.random.default_rng(0).choice(len(pts), 1000, replace=False))]
    rho_all = pts[:, :1] * cs + pts[:, 1:] * sn  # (N, T), computed once
    off = np.floor(rho_all.min()) - 1
    ri_all = np.rint(rho_all - off).astype(np.int64)
    nr = int(ri_all.max()) + 1
    flat_all = ri_all + nr * np.arange(len(thetas))
    left = np.ones(len(pts), bool)
    for _ in range(n_lines):
        if left.sum() < 10:
            raise FeatureError(f"{name}: the region is not a quadrilateral (found {len(lines)} sides)")
        acc = np.bincount(flat_all[left].ravel(), minlength=nr * len(thetas))
        j = int(np.argmax(acc))
        ti, rj = divmod(j, nr)
        th, r = thetas[ti], rj + off
        # refine (theta, rho) on the supporting points by total least squares
        d = pts[:, 0] * np.cos(th) + pts[:, 1] * np.sin(th) - r
        sup = left & (np.abs(d) < 1.5)
        if sup.sum() >= 5:
            q = pts[sup]
            c = q.mean(axis=0)
            _, _, vt = np.linalg.svd(q - c, full_matrices=False)
            nrm = vt[1]
            th, r = float(np.arctan2(nrm[1], nrm[0])), float(nrm @ c)
        lines.append((th, r))
        d = pts[:, 0] * np.cos(th) + pts[:, 1] * np.sin(th) - r
        left &= np.abs(d) > 2.5
    return lines


def _intersect(l1: np.ndarray, l2: np.ndarray) -> np.ndarray:
    """Intersection of lines ``n . x = c`` given as ``[nx, ny, c]``."""
    A = np.array([l1[:2], l2[:2]])
    det = np.linalg.det(A)
    if abs(det) < 1e-6:
        raise FeatureError("adjacent sides are parallel in the image")
    return np.linalg.solve(A, np.array([l1[2], l2[2]]))


def _tls(p: np.ndarray) -> np.ndarray:
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    n = vt[1]
    return np.array([n[0], n[1], n @ c])


def _bilinear(img: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear samples ``(..., 3)`` of ``img`` at (u, v) (pixel centres at integers), clamped at borders."""
    H, W = img.shape[:2]
    u = np.clip(u, 0, W - 1.000001)
    v = np.clip(v, 0, H - 1.000001)
    u0 = np.floor(u).astype(np.int64)
    v0 = np.floor(v).astype(np.int64)
    fu = (u - u0)[..., None]
    fv = (v - v0)[..., None]
    f = img
    g = np.float32
    return ((1 - fu) * (1 - fv) * f[v0, u0].astype(g) + fu * (1 - fv) * f[v0, u0 + 1].astype(g)
            + (1 - fu) * fv * f[v0 + 1, u0].astype(g) + fu * fv * f[v0 + 1, u0 + 1].astype(g))


def subpixel_edge_points(img: np.ndarray, a: np.ndarray, b: np.ndarray, outward: np.ndarray,
                         half_width: float = 5.0, corner_margin: float = 6.0, step: float = 1.0,
                         min_contrast: float = 30.0, c_in: np.ndarray | None = None) -> np.ndarray:
    """50 %-crossing edge points along the side from corner ``a`` to ``b`` (see the module doc, step 3).

    Samples every ``step`` px along the side, skipping ``corner_margin`` px (and at least 8 % of the side)
    at each end; ``outward`` is the unit normal pointing out of the quad. Profiles with a colour contrast
    below ``min_contrast`` grey levels (occlusion, the marker) or without a single clean crossing are
    dropped. ``c_in`` (the quad's colour) replaces the profile's inner-end mean when given, so that the
    marker or another object inside the quad cannot bias the crossing (such profiles cross twice).
    """
    L = float(np.linalg.norm(b - a))
    tdir = (b - a) / L
    m = max(corner_margin, 0.08 * L)
    if L - 2 * m < 3:
        return np.zeros((0, 2))
    s = np.arange(m, L - m + 1e-9, step)
    d = np.arange(-half_width, half_width + 1e-9, 0.5)
    base = a + s[:, None] * tdir
    P = base[:, None, :] + d[None, :, None] * outward
    prof = _bilinear(img, P[..., 0], P[..., 1])  # (S, D, 3)
    k = 3  # samples (1.5 px) averaged at each end
    c_in = prof[:, :k].mean(axis=1) if c_in is None else np.broadcast_to(np.asarray(c_in, np.float32), (len(s), 3))
    c_out = prof[:, -k:].mean(axis=1)
    dc = c_in - c_out
    nn = np.einsum("si,si->s", dc, dc)
    ok = nn > min_contrast ** 2
    alpha = np.einsum("sdi,si->sd", prof - c_out[:, None, :], dc) / np.where(ok, nn, 1.0)[:, None]
    # the crossing nearest the profile centre where alpha goes from >= 0.5 to < 0.5
    above = alpha >= 0.5
    cross = above[:, :-1] & ~above[:, 1:]
    ncross = cross.sum(axis=1)
    ok &= ncross >= 1
    idx = np.argmax(cross, axis=1)
    a0 = alpha[np.arange(len(s)), idx]
    a1 = alpha[np.arange(len(s)), idx + 1]
    frac = (a0 - 0.5) / np.where(a0 - a1 == 0, 1.0, a0 - a1)
    dd = d[idx] + frac * (d[1] - d[0])
    ok &= (ncross == 1) & (np.abs(dd) < half_width - 1.5)
    return (base + dd[:, None] * outward)[ok]


def _fit_line(pts: np.ndarray, name: str, side: str) -> tuple[np.ndarray, np.ndarray, float]:
    if len(pts) < 4:
        raise FeatureError(f"{name}: side {side} has too few clean edge points ({len(pts)}); occluded or too small")
    keep = np.ones(len(pts), bool)
    for _ in range(2):
        ln = _tls(pts[keep])
        r = pts @ ln[:2] - ln[2]
        mad = 1.4826 * np.median(np.abs(r[keep] - np.median(r[keep])))
        keep = np.abs(r) <= max(3 * mad, 0.25)
        if keep.sum() < 4:
            raise FeatureError(f"{name}: side {side} is not straight (edge points scatter)")
    ln = _tls(pts[keep])
    r = pts[keep] @ ln[:2] - ln[2]
    return ln, pts[keep], float(np.sqrt(np.mean(r ** 2)))


def _signed_area(c: np.ndarray) -> float:
    u, v = c[:, 0], c[:, 1]
    return float(np.sum(u * np.roll(v, -1) - np.roll(u, -1) * v) / 2)


def homography_unit_square(quad: np.ndarray) -> np.ndarray:
    """The 3x3 homography taking (0,0), (1,0), (1,1), (0,1) to the 4 image points ``quad`` (4-point DLT)."""
    src = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    A = []
    for (x, y), (u, v) in zip(src, quad):
        A.append([x, y, 1, 0, 0, 0, -u * x, -u * y, -u])
        A.append([0, 0, 0, x, y, 1, -v * x, -v * y, -v])
    _, _, vt = np.linalg.svd(np.array(A))
    return vt[-1].reshape(3, 3)


def _marker_corner(differs: np.ndarray, gu: np.ndarray, gv: np.ndarray, corners: np.ndarray,
                   name: str) -> tuple[int, np.ndarray]:
    """Index of the corner that carries the P1 marker and the marker's centroid.

    For each corner ``C_i`` taken as P1, the homography of the quad (``C_i, C_i+1, C_i+2, C_i-1`` from the
    unit square) maps pixels to rectangle coordinates ``(s, t)``; the marker of :class:`study.world.render.Quad`
    is the patch ``s, t`` in ``[MARKER_INSET, MARKER_INSET + MARKER_SIZE]``. The score is the fraction of
    that patch (shrunk by 15 % of its size against anti-aliasing) whose colour differs from the quad's; the
    best corner must score >= 0.6 and the runner-up < 0.35, else the marker is missing or ambiguous.
    """

    lo, hi = MARKER_INSET + 0.15 * MARKER_SIZE, MARKER_INSET + 0.85 * MARKER_SIZE
    sq_unit = np.array([[lo, lo, 1.0], [hi, lo, 1.0], [hi, hi, 1.0], [lo, hi, 1.0]])
    u_org, v_org = gu[0, 0], gv[0, 0]
    scores, cents = [], []
    for i in range(4):
        Hm = homography_unit_square(corners[[i, (i + 1) % 4, (i + 2) % 4, (i + 3) % 4]])
        img_sq = sq_unit @ Hm.T
        img_sq = img_sq[:, :2] / img_sq[:, 2:]
        # only the pixels in the bounding box of the marker square's image
        c0 = int(max(np.floor(img_sq[:, 0].min()) - u_org, 0))
        c1 = int(min(np.ceil(img_sq[:, 0].max()) - u_org + 1, gu.shape[1]))
        r0 = int(max(np.floor(img_sq[:, 1].min()) - v_org, 0))
        r1 = int(min(np.ceil(img_sq[:, 1].max()) - v_org + 1, gu.shape[0]))
        if c1 - c0 < 2 or r1 - r0 < 2:
            scores.append(0.0)
            cents.append(None)
            continue
        bu, bv, bd = gu[r0:r1, c0:c1], gv[r0:r1, c0:c1], differs[r0:r1, c0:c1]
        Hi = np.linalg.inv(Hm)
        w = Hi[2, 0] * bu + Hi[2, 1] * bv + Hi[2, 2]
        s_ = (Hi[0, 0] * bu + Hi[0, 1] * bv + Hi[0, 2]) / w
        t_ = (Hi[1, 0] * bu + Hi[1, 1] * bv + Hi[1, 2]) / w
        sq = (s_ > lo) & (s_ < hi) & (t_ > lo) & (t_ < hi)
        n = sq.sum()
        hit = sq & bd
        scores.append(hit.sum() / n if n >= 4 else 0.0)
        cents.append(np.array([bu[hit].mean(), bv[hit].mean()]) if hit.any() else None)
    order = np.argsort(scores)[::-1]
    best, second = scores[order[0]], scores[order[1]]
    if best < 0.6:
        raise FeatureError(f"{name}: no P1 marker inside the quadrilateral (seen from the back, or unmarked)")
    if second >= 0.35:
        raise FeatureError(f"{name}: the P1 marker is ambiguous (off-colour patches at two corners)")
    return int(order[0]), cents[order[0]]


# ------------------------------------------------------------------------------------------- public API
def detect_quad_edges(rgb: np.ndarray, color: Sequence[float] | None = None, *, marker: bool = True,
                      tol: float = 60.0, half_width: float = 5.0, min_contrast: float = 30.0,
                      name: str = "image") -> dict:
    """A quadrilateral's four sides and corners P1..P4 from an image (module doc, steps 1-5).

    Returns ``{"corners": (4, 2) P1..P4, "lines": (4, 3) [nx, ny, c] with nx u + ny v = c for the sides
    P1P2, P2P3, P3P4, P4P1, "edge_points": 4 arrays (n_i, 2), "line_rms": (4,) px, "marker_uv": (2,) or
    None, "area_px": float}``. Raises :class:`FeatureError` when no clean quadrilateral is found.
    """
    from scipy import ndimage

    img = _check_image(rgb, name)
    H, W = img.shape[:2]
    comp, (ov, ou) = _region(img, color, tol, name)
    boundary = comp & ~ndimage.binary_erosion(comp, structure=np.ones((3, 3), bool))
    vv, uu = np.nonzero(boundary)
    pts = np.stack([uu + ou, vv + ov], axis=1).astype(float)
    lines = _hough_lines(pts, 4, name)
    cv, cu = np.nonzero(comp)
    cen = np.array([cu.mean() + ou, cv.mean() + ov])
    # outward normals (centroid on the negative side), lines ordered by the normal's direction
    L = []
    for th, r in lines:
        n = np.array([np.cos(th), np.sin(th)])
        c = r
        if n @ cen > c:
            n, c = -n, -c
        L.append(np.array([n[0], n[1], c]))
    ang = [np.arctan2(l[1], l[0]) for l in L]
    L = [L[i] for i in np.argsort(ang)]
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
    # the quad's colour: median of samples 3 px inside the coarse sides (robust to the marker, to a hole
    # in the middle of a frame-shaped object and to what shows through it)
    inner = []
    for k in range(4):
        a, b = corners[k - 1], corners[k]
        f = np.linspace(0.15, 0.85, 24)[:, None]
        inner.append(a + f * (b - a) - 3.0 * L[k][:2])
    inner = np.concatenate(inner)
    c_quad = np.median(_bilinear(img, inner[:, 0], inner[:, 1]), axis=0)
    # sub-pixel edges and least-squares lines
    fitted, epts, rms = [], [], []
    for k in range(4):
        a, b = corners[k - 1], corners[k]
        e = subpixel_edge_points(img, a, b, L[k][:2], half_width=half_width, c_in=c_quad,
                                 min_contrast=min_contrast)
        ln, kept, r = _fit_line(e, name, f"{k + 1}")
        if ln[:2] @ L[k][:2] < 0:
            ln = -ln
        fitted.append(ln)
        epts.append(kept)
        rms.append(r)
    corners = np.array([_intersect(fitted[i], fitted[(i + 1) % 4]) for i in range(4)])
    # coverage check: the quad must explain the region; occluders are tolerated if every side keeps at
    # least half of its edge points, background-coloured notches (not a quadrilateral) are not
    gv, gu = np.mgrid[ov:ov + comp.shape[0], ou:ou + comp.shape[1]]
    dist = np.max([ln[0] * gu + ln[1] * gv - ln[2] for ln in fitted], axis=0)  # < 0 inside
    poly_area = abs(_signed_area(corners))
    crop = img[ov:ov + comp.shape[0], ou:ou + comp.shape[1]]
    ring = (dist > 2.0) & (dist < 5.0) & ~comp
    if ring.sum() < 10:
        raise FeatureError(f"{name}: the quadrilateral fills its surroundings (no background around it)")
    c_bg = np.median(crop[ring][::2].astype(np.float32), axis=0)
    extra = int((comp & (dist > 1.5)).sum())
    hole = ~comp & (dist < -1.5)
    notch = int((((crop[hole].astype(np.float32) - c_bg) ** 2).sum(axis=1) < max(tol, 40.0) ** 2).sum())
    if extra + notch > 0.02 * poly_area + 10:
        raise FeatureError(f"{name}: the region is not a quadrilateral")
    for k in range(4):
        usable = max(float(np.linalg.norm(corners[k] - corners[k - 1])) * 0.84 - 12.0, 1.0)
        if len(epts[k]) < 0.5 * usable:
            raise FeatureError(f"{name}: side {k + 1} is occluded ({len(epts[k])} clean edge points of ~{usable:.0f})")
    # order: P1 at the marker, P1->P2->P3->P4 with negative signed area (front view, v down)
    if _signed_area(corners) > 0:
        corners = corners[::-1].copy()
    marker_uv = None
    if marker:
        differs = dist < -1.0
        differs[differs] = ((crop[differs].astype(np.float32) - c_quad) ** 2).sum(axis=1) > max(tol, 40.0) ** 2
        start, marker_uv = _marker_corner(differs, gu, gv, corners, name)
    else:
        start = int(np.argmin(corners.sum(axis=1)))
    corners = corners[[(start + i) % 4 for i in range(4)]]
    # the fitted line through corners P_i and P_i+1 (zero residual at both) is side P_i P_i+1
    lines_out, pts_out, rms_out = [], [], []
    for i in range(4):
        p, q = corners[i], corners[(i + 1) % 4]
        best = min(range(4), key=lambda j: abs(fitted[j][:2] @ p - fitted[j][2]) + abs(fitted[j][:2] @ q - fitted[j][2]))
        lines_out.append(fitted[best])
        pts_out.append(epts[best])
        rms_out.append(rms[best])
    return {"corners": corners, "lines": np.array(lines_out), "edge_points": pts_out,
            "line_rms": np.array(rms_out), "marker_uv": marker_uv, "area_px": poly_area}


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
    """
    return detect_quad_edges(rgb, color, marker=marker, tol=tol, name=name)["corners"]


def _disk_centre(img: np.ndarray, mask: np.ndarray, c_disk: np.ndarray, c_skip: np.ndarray, tol: float,
                 name: str) -> np.ndarray:
    """Centre of a disk-shaped blob: 50 %-crossing edge points on 72 radial profiles from the blob's
    centroid, skipping directions where the outside is ``c_skip`` (the bar entering the tip sphere), then an
    algebraic least-squares circle fit; twice, from the refined centre."""
    vv, uu = np.nonzero(mask)
    c = np.array([uu.mean(), vv.mean()])
    r0 = np.sqrt(mask.sum() / np.pi)
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    hw = min(4.0, 0.8 * r0)
    for _ in range(2):
        d = np.arange(-hw, hw + 1e-9, 0.25)
        base = c + r0 * dirs
        P = base[:, None, :] + d[None, :, None] * dirs[:, None, :]
        prof = _bilinear(img, P[..., 0], P[..., 1])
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


def _full(crop: np.ndarray, off: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
    m = np.zeros(shape, bool)
    m[off[0]:off[0] + crop.shape[0], off[1]:off[1] + crop.shape[1]] = crop
    return m


def _weighted_blob(img: np.ndarray, mask: np.ndarray, color255: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates around ``mask`` and their coverage weights of ``color255`` against the local
    background (the median colour of a ring around the mask)."""
    from scipy import ndimage

    grown = ndimage.binary_dilation(mask, iterations=2)
    ring = ndimage.binary_dilation(grown, iterations=3) & ~grown
    bg = np.median(img[ring].astype(float), axis=0) if ring.any() else np.zeros(3)
    vv, uu = np.nonzero(grown)
    pix = img[vv, uu].astype(float)
    dc = color255 - bg
    w = np.clip((pix - bg) @ dc / max(dc @ dc, 1.0), 0.0, 1.0)
    return np.stack([uu, vv], axis=1).astype(float), w


def detect_bar(rgb: np.ndarray, color: Sequence[float], tip_color: Sequence[float], *, tol: float = 60.0,
               name: str = "image") -> np.ndarray:
    """Two points ``[base end, tip end]`` (2, 2) on the image of a bar's axis (:class:`study.world.render.Bar`).

    The axis is the coverage-weighted principal axis of the bar's pixels; the tip point is the
    centre of a circle fitted to sub-pixel edge points of the tip sphere's outline (the image of the tip
    ``p1``, up to the perspective offset of a sphere's outline centre, ~ r^2/z^2 of its image distance
    from the principal point); the base point is the axis point at the far end of the bar's pixels.
    Raises :class:`FeatureError` when the bar or its tip is not found.
    """
    from scipy import ndimage

    img = _check_image(rgb, name)
    c_bar = _color255(color, "color")
    c_tip = _color255(tip_color, "tip_color")
    tip = _full(*_largest_component(color_mask(img, c_tip, tol), name, "bar tip", 12), img.shape[:2])
    bar = _full(*_largest_component(color_mask(img, c_bar, tol), name, "bar", 20), img.shape[:2])
    if not (ndimage.binary_dilation(tip, iterations=3) & bar).any():
        raise FeatureError(f"{name}: the bar tip does not touch the bar")
    tip_uv = _disk_centre(img, tip, c_tip, c_bar, tol, name)
    bp, bw = _weighted_blob(img, bar & ~ndimage.binary_dilation(tip, iterations=2), c_bar)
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
