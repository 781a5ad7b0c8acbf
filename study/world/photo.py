"""Rectangles in real photographs: sub-pixel straight edges from the image gradient, corners by intersection.

(The detector of :mod:`study.world.features` is made for clean renders with a P1 marker; this one is for
photographs, where a binarised outline is biased by uneven light and a corner may be covered or cut off.)

Targets: a white sheet or card, a board face, a box face; grey or colour; JPEG; cluttered background,
uneven light; partly covered by a hand or cut by the image border; seen through a lens with radial
distortion (the sides are then gently curved, and the detector follows the curve).

Pipeline of :func:`detect_photo_rectangles`:

1. *Coarse candidates* (only to know roughly where to look; no position is taken from them). Several
   binary masks (global Otsu threshold, the Otsu split of the brighter class, a local-mean threshold, and an
   Otsu and a local-mean threshold of the photograph with dark hands, arms and print removed by a closing of
   :data:`OCCLUDER_PX`; or, with ``color``, colour distances at three tolerances), each opened by 3x3 to cut one-pixel bridges;
   every large 8-connected component -> convex hull (this closes notches cut by a hand and gaps in a
   sheet's margin) -> Douglas-Peucker polygon whose edges lying on the image border are dropped -> the four
   longest remaining edges in cyclic order -> their intersections. Corners may lie outside the image.
   Only when no hull candidate survives step 2 are the components' own outlines tried instead (clutter as
   bright as the sheet touching a side makes the hull bulge over it; the outline keeps the side's pieces).
2. *Edge points from the gradient* (:func:`side_edge_points`). The image (or, for colour, its projection on
   the inside-outside colour difference) is differentiated with a Gaussian derivative (sigma 1 px). Along
   each side, every 1 px, the signed derivative across the side is sampled (bilinearly, 0.5 px steps) along
   the outward normal; its peak is located to sub-pixel precision by a parabola through the three samples
   around the maximum. Pass 1 searches a wide window about the chord and fits a quadratic ``d(s)`` by
   RANSAC (seeded; at most gently bowed, sagitta <= max(2 px, 4 % of the side); a straight line when the
   edge was seen on less than 70 % of the side, so no curvature is extrapolated), pass 2 searches
   +-2.5 px about that curve, so a side bent by radial distortion is followed along its whole length. A
   peak is kept when its polarity is right (bright inside for ``polarity="bright"``), it is strong (>= ``min_contrast`` grey levels per px and >= 30 % of the
   side's median peak), the gradient direction is within 20 deg of the normal, and it lies within 1.5 px of
   the curve. Occluded stretches (a hand) and parts outside the image give no points.
3. *Lines and corners*: total-least-squares line per side on its edge points (with 3-MAD rejection), the
   corners are the intersections of adjacent lines (inside the image or not); steps 2-3 are repeated
   twice from the new corners (a coarse corner pulled away by an occluder or clutter is recovered).
4. *Order* (:func:`order_corners`): P1 is the corner with the smallest ``u + v`` (the top-left one),
   P1 -> P2 -> P3 -> P4 runs with negative signed area ``sum(u_i v_{i+1} - u_{i+1} v_i) / 2`` in (u, v),
   v down (P2 is then the next corner counter-clockwise on the screen, usually the bottom-left one).
   Calibration does not need to know which physical corner P1 is.
5. *Score*: the length of the sides supported by edge points (px). Candidates are ranked by it; near
   duplicates are merged. They are refined largest first, and one whose coarse perimeter bounds its score
   (:data:`SCORE_BOUND`) below a rival's (:data:`RIVAL_SCORE_RATIO` of the best so far), or that lies within
   :data:`DUP_SKIP_PX` of a refined detection, is skipped.

The edge points of every side are returned (for a plumb-line distortion estimate); :func:`refit` refits
the lines and corners after a point transform (e.g. undistortion).

A uniform dark frame around the picture (2-6 black rows/columns in these JPEGs) is detected
(:func:`valid_box`) and treated as the image border.

Known biases (measured on drawn images, tests/world/test_photo.py): < 0.05 px for unsaturated grey
edges with clutter, uneven light and JPEG; a saturated (clipped) bright side moves by up to ~0.4 px; an
edge that differs in chroma only is biased up to ~0.2 px by JPEG's chroma subsampling.

How often the sheet's outline is found (within 3 px; :func:`study.world.drawn.held_sheets`, 6 drawn views per
case, a wall ~30 grey levels from the sheet): a bright sheet plain, with text or with a photograph, held by up to
one hand: 6/6 each; by two hands: plain 6/6, text 3/6, photograph 4/6. A sheet darker than a white wall: plain 6/6
(one hand 6/6, two 5/6), with text 2-3/6, with a photograph 0/6 (the darker photograph is taken for the outline).

Every failure raises :class:`study.errors.FeatureError` with a one-line reason.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import cv2
import numpy as np
from scipy import ndimage

from study.errors import FeatureError, InputError
from study.geometry.vanishing import fit_line_robust, intersect_lines
from study.world.images import bilinear, read_png

#: Gaussian derivative scale (px).
SIGMA = 1.0
#: Sample step along a side (px) and along the normal (px).
STEP_S, STEP_D = 1.0, 0.5
#: Half width of the pass-2 search about the predicted curve (px), and the gate on the peak's distance.
HW2, GATE = 2.5, 1.5
#: Largest angle between gradient and side normal at an accepted edge point.
MAX_ANGLE_DEG = 20.0
#: The edge strength (grey levels per px) of the second try when no candidate survives at ``min_contrast``: a
#: white sheet on a white wall or light desk (25 grey levels apart, slightly blurred, gives about 8 per px).
#: Still about 7 standard deviations of the derivative's noise for 1.5 grey levels of pixel noise.
LOW_CONTRAST = 3.0


# ------------------------------------------------------------------------------------------------ helpers
def read_photo(path: str, name: str | None = None) -> np.ndarray:
    """A photograph as ``(H, W) uint8`` when it is grey (also an RGB file with three equal channels), else
    ``(H, W, 3) uint8`` RGB. A missing or unreadable file raises :class:`InputError` naming it."""
    rgb = read_png(path, keep_grey=True)
    if rgb.ndim == 3 and np.array_equal(rgb[..., 0], rgb[..., 1]) and np.array_equal(rgb[..., 0], rgb[..., 2]):
        return rgb[..., 0].copy()
    return rgb


def as_image(image: object, name: str) -> np.ndarray:
    """``image`` as float32 (H, W) grey or (H, W, 3) colour (an alpha channel dropped), or :class:`InputError`."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = img[..., :3]
    elif img.ndim != 2:
        raise InputError(f"{name}: expected an (H, W) grey or (H, W, 3) colour image, got shape {list(img.shape)}")
    if img.shape[0] < 16 or img.shape[1] < 16:
        raise InputError(f"{name}: image too small ({img.shape[1]} x {img.shape[0]})")
    if not np.issubdtype(img.dtype, np.number) or not np.all(np.isfinite(img)):
        raise InputError(f"{name}: expected finite numeric pixels")
    return img.astype(np.float32)


def signed_area(c: np.ndarray) -> float:
    """``sum(u_i v_{i+1} - u_{i+1} v_i) / 2`` of a polygon (n, 2); negative for counter-clockwise on screen."""
    u, v = c[:, 0], c[:, 1]
    return float(np.sum(u * np.roll(v, -1) - np.roll(u, -1) * v) / 2)


def order_corners(corners: np.ndarray) -> np.ndarray:
    """Permutation ``idx`` (4,) such that ``corners[idx]`` is P1..P4 of the stated convention.

    P1 = the corner with the smallest ``u + v``; P1 -> P2 -> P3 -> P4 with negative signed area (v down).
    """
    c = np.asarray(corners, float)
    cyc = np.arange(4) if signed_area(c) < 0 else np.arange(4)[::-1]
    start = int(np.argmin(c[cyc].sum(axis=1)))
    return cyc[(start + np.arange(4)) % 4]


def _intersect(l1: np.ndarray, l2: np.ndarray, name: str = "image") -> np.ndarray:
    """Intersection of two lines; :class:`FeatureError` when they are (nearly) parallel."""
    A = np.array([l1[:2], l2[:2]])
    if abs(np.linalg.det(A)) < 1e-9:
        raise FeatureError(f"{name}: adjacent sides are parallel in the image (not a quadrilateral)")
    return intersect_lines(l1, l2)


def valid_box(gray: np.ndarray, dark: float = 25.0, max_px: int = 12) -> tuple[int, int, int, int]:
    """``(u_lo, v_lo, u_hi, v_hi)`` of the picture inside a uniform dark frame (some cameras and JPEG
    converters leave 2-6 black rows/columns at the border): rows/columns from each border whose median is
    below ``dark`` grey levels are dropped, at most ``max_px`` per border."""
    H, W = gray.shape
    lo_v = 0
    while lo_v < max_px and np.median(gray[lo_v]) < dark:
        lo_v += 1
    hi_v = H - 1
    while H - 1 - hi_v < max_px and np.median(gray[hi_v]) < dark:
        hi_v -= 1
    lo_u = 0
    while lo_u < max_px and np.median(gray[:, lo_u]) < dark:
        lo_u += 1
    hi_u = W - 1
    while W - 1 - hi_u < max_px and np.median(gray[:, hi_u]) < dark:
        hi_u -= 1
    return lo_u, lo_v, hi_u, hi_v


@dataclass
class Gradient:
    """Gaussian-derivative gradient of every channel: ``g`` (H, W, C, 2) = d/du, d/dv; ``img`` (H, W, C);
    ``box`` = (u_lo, v_lo, u_hi, v_hi), the picture area (:func:`valid_box`); samples closer than
    ``3 sigma`` to its border are not used."""

    img: np.ndarray
    g: np.ndarray
    box: tuple[int, int, int, int]
    sigma: float = SIGMA

    @classmethod
    def of(cls, image: np.ndarray, sigma: float = SIGMA) -> "Gradient":
        img = image if image.ndim == 3 else image[..., None]
        g = np.empty(img.shape + (2,), np.float32)
        for c in range(img.shape[2]):
            g[..., c, 0] = ndimage.gaussian_filter(img[..., c], sigma, order=(0, 1))
            g[..., c, 1] = ndimage.gaussian_filter(img[..., c], sigma, order=(1, 0))
        return cls(img=img, g=g, box=valid_box(img.mean(axis=2)), sigma=sigma)

    @property
    def shape(self) -> tuple[int, int]:
        return self.img.shape[:2]

    def inside(self, P: np.ndarray, margin: float | None = None) -> np.ndarray:
        """Which points (..., 2) lie at least ``margin`` (default 3 sigma) inside the picture area."""
        m = 3.0 * self.sigma if margin is None else margin
        u0, v0, u1, v1 = self.box
        return (P[..., 0] >= u0 + m) & (P[..., 0] <= u1 - m) & (P[..., 1] >= v0 + m) & (P[..., 1] <= v1 - m)


# ------------------------------------------------------------------------------------- edge point search
@dataclass
class EdgeSide:
    """One side of a detected quadrilateral.

    ``points`` (n, 2): sub-pixel edge points (image coordinates, as measured); ``line`` ``[nx, ny, c]``
    with ``nx u + ny v = c`` and the normal pointing out of the quadrilateral; ``rms``: RMS distance of the
    points to the line (px; includes the curvature a lens gives the side); ``visible_fraction``: accepted
    samples over the samples between the corners that lie inside the image; ``strength``: median gradient
    peak (grey levels per px); ``curve``: coefficients of the quadratic ``d(s)`` the search followed.
    """

    points: np.ndarray
    line: np.ndarray
    rms: float
    visible_fraction: float
    strength: float
    n_samples: int = 0


def _peaks(grad: Gradient, w: np.ndarray, base: np.ndarray, nrm: np.ndarray, d: np.ndarray):
    """Signed derivative profiles across a side and their sub-pixel peaks.

    ``w`` (C,): channel weights (the sign makes the wanted edge a positive peak of ``-w . dI/dn``);
    ``base`` (S, 2) profile centres, ``nrm`` (S, 2) outward unit normals, ``d`` (D,) offsets.
    Returns (offset (S,), peak value (S,), cos of gradient-normal angle (S,), in-image mask (S,)).
    """
    P = base[:, None, :] + d[None, :, None] * nrm[:, None, :]
    inside = grad.inside(P).all(axis=1)
    g = bilinear(grad.g, P[..., 0], P[..., 1])  # (S, D, C, 2)
    gw = -np.einsum("sdck,c->sdk", g, w)  # (S, D, 2): gradient of the weighted channel, sign flipped
    prof = np.einsum("sdk,sk->sd", gw, nrm)
    j = np.clip(np.argmax(prof[:, 1:-1], axis=1) + 1, 1, len(d) - 2)
    r = np.arange(len(base))
    y0, y1, y2 = prof[r, j - 1], prof[r, j], prof[r, j + 1]
    den = y0 - 2 * y1 + y2
    delta = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1.0), 0.0)
    delta = np.clip(delta, -0.5, 0.5)
    off = d[j] + delta * (d[1] - d[0])
    peak = y1 - 0.25 * (y0 - y2) * delta
    gv = gw[r, j]
    cosang = np.einsum("sk,sk->s", gv, nrm) / np.maximum(np.linalg.norm(gv, axis=1), 1e-9)
    return off, peak, cosang, inside


def _ransac_poly(s: np.ndarray, d: np.ndarray, deg: int, tol: float, rng: np.random.Generator,
                 iters: int = 200, max_sag: float | None = None) -> np.ndarray:
    """Inlier mask of a robust polynomial ``d(s)`` of degree ``deg`` (RANSAC, then least squares).

    With ``x = 2 (s - mid) / range`` in [-1, 1], a quadratic's ``|c2|`` is its sagitta (px) over the
    samples; models bent more than ``max_sag`` (default max(2, 4 % of the range)) are refused: a side is
    at most gently bowed by a lens, and a strongly curved model would join the side to clutter or to an
    occluder's outline.
    """
    n = len(s)
    if n < deg + 2:
        return np.zeros(n, bool)
    lo, hi = float(s.min()), float(s.max())
    rngs = max(hi - lo, 1.0)
    x = 2.0 * (s - 0.5 * (lo + hi)) / rngs
    cap = max(2.0, 0.04 * rngs) if max_sag is None else max_sag
    # all minimal samples at once: (iters, deg + 1) indices (a repeated index gives a singular sample, which
    # is dropped), batched Vandermonde solves, the models evaluated by Horner's rule
    idx = rng.integers(0, n, (iters, deg + 1))
    V = x[idx][..., None] ** np.arange(deg, -1, -1)  # (iters, deg+1, deg+1), highest power first
    det = np.linalg.det(V)
    good = np.abs(det) > 1e-12
    C = np.zeros((iters, deg + 1))
    C[good] = np.linalg.solve(V[good], d[idx][good][..., None])[..., 0]
    if deg >= 2:
        good &= np.abs(C[:, -3]) <= cap
    pred = np.broadcast_to(C[:, :1], (iters, n)).copy()
    for k in range(1, deg + 1):
        pred = pred * x[None, :] + C[:, k:k + 1]
    cnt = np.where(good, (np.abs(pred - d) < tol).sum(1), -1)
    best = np.abs(pred[int(np.argmax(cnt))] - d) < tol if np.any(good) else np.zeros(n, bool)
    for _ in range(2):
        if best.sum() < deg + 2:
            break
        c = np.polyfit(x[best], d[best], deg)
        if deg >= 2 and abs(c[-3]) > cap:
            break
        best = np.abs(np.polyval(c, x) - d) < tol
    return best


def curve_edge_points(grad: Gradient, base: np.ndarray, nrm: np.ndarray, w: np.ndarray, hw1: float | np.ndarray,
                      *, min_contrast: float = 8.0, deg: int = 2, rng: np.random.Generator | None = None
                      ) -> tuple[np.ndarray, np.ndarray, int]:
    """Sub-pixel edge points near a predicted curve (module doc, step 2).

    ``base`` (S, 2): predicted positions about 1 px apart; ``nrm`` (S, 2): unit normals pointing to the
    outside (the side of the edge with the smaller weighted value); ``w``: channel weights (see
    :func:`_peaks`); ``hw1``: half width of the pass-1 search (px, scalar or per sample). Pass 1 finds the
    strongest edge within +-hw1 of each position, a degree-``deg`` polynomial of the offset against arc
    length is fitted to the peaks by RANSAC (1.5 px), pass 2 searches +-2.5 px about that curve and keeps
    peaks within 1.5 px of it. Returns (points (n, 2), peak strengths (n,), number of positions whose
    profile lies inside the picture).
    """
    rng = np.random.default_rng(0) if rng is None else rng
    empty = (np.zeros((0, 2)), np.zeros(0))
    seg = np.linalg.norm(np.diff(base, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    hw = np.broadcast_to(np.asarray(hw1, float), (len(base),))
    hmax = float(hw.max())
    d1 = np.arange(-hmax, hmax + 1e-9, STEP_D)
    off, peak, cosang, inside = _peaks(grad, w, base, nrm, d1)
    n_in = int(inside.sum())
    cmin = np.cos(np.radians(MAX_ANGLE_DEG))
    ok = inside & (peak > min_contrast) & (cosang > cmin) & (np.abs(off) <= hw)
    if ok.sum() < 8:
        return (*empty, n_in)
    ok &= peak > 0.3 * np.median(peak[ok])
    inl = np.zeros_like(ok)
    inl[ok] = _ransac_poly(s[ok], off[ok], deg, 1.5, rng)
    if inl.sum() < 8:
        return (*empty, n_in)
    if deg > 1 and np.ptp(s[inl]) < 0.7 * np.ptp(s):
        deg = 1  # the edge was found on a part of the side only: never extrapolate a curvature
        inl[ok] = _ransac_poly(s[ok], off[ok], 1, 1.5, rng)
    sc = max(float(np.ptp(s[inl])), 1.0)
    mu = s[inl].mean()
    coef = np.polyfit((s[inl] - mu) / sc, off[inl], deg)
    pred = np.polyval(coef, (s - mu) / sc)
    slope = np.polyval(np.polyder(coef), (s - mu) / sc) / sc  # tilt the normal with the fitted curve
    tang = np.gradient(base, axis=0)
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-12)
    nr2 = nrm - slope[:, None] * tang
    nr2 /= np.linalg.norm(nr2, axis=1, keepdims=True)
    base2 = base + pred[:, None] * nrm
    d2 = np.arange(-HW2, HW2 + 1e-9, STEP_D)
    off2, peak2, cos2, inside2 = _peaks(grad, w, base2, nr2, d2)
    ok2 = inside2 & (peak2 > min_contrast) & (cos2 > cmin) & (np.abs(off2) < GATE)
    if ok2.sum() < 8:
        return (*empty, n_in)
    ok2 &= peak2 > 0.3 * np.median(peak2[ok2])
    pts = base2 + off2[:, None] * nr2
    return pts[ok2], peak2[ok2], int(inside2.sum())


def side_edge_points(grad: Gradient, a: np.ndarray, b: np.ndarray, outward: np.ndarray, w: np.ndarray,
                     *, min_contrast: float = 8.0, hw1: float | None = None, margin: float | None = None,
                     rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """Sub-pixel edge points of one side from corner ``a`` to ``b`` (:func:`curve_edge_points` about the
    chord, skipping ``margin`` px, default max(4, 2 % of the side), at both ends; pass-1 half width
    ``hw1``, default max(6, 3.5 % of the side), enough for the bow radial distortion gives a side)."""
    L = float(np.linalg.norm(b - a))
    tdir = (b - a) / max(L, 1e-9)
    m = max(4.0, 0.02 * L) if margin is None else margin
    if L - 2 * m < 8:
        return np.zeros((0, 2)), np.zeros(0), 0
    s = np.arange(m, L - m + 1e-9, STEP_S)
    base = a + s[:, None] * tdir
    nrm = np.broadcast_to(outward, base.shape).copy()
    hw1 = max(6.0, 0.035 * L) if hw1 is None else hw1
    return curve_edge_points(grad, base, nrm, w, hw1, min_contrast=min_contrast, rng=rng)


# ---------------------------------------------------------------------------------------------- results
@dataclass
class RectangleDetection:
    """A quadrilateral found in a photograph.

    ``corners`` (4, 2): P1..P4 (:func:`order_corners`), intersections of the fitted side lines (may lie
    outside the image); ``sides[i]``: :class:`EdgeSide` of the side P_i P_{i+1} (i = 0..3, P5 = P1);
    ``in_image`` (4,): which corners lie inside the image; ``score``: supported side length (px);
    ``polarity``: "bright" or "dark" (inside vs outside); ``image_size`` (W, H).
    """

    corners: np.ndarray
    sides: list[EdgeSide]
    in_image: np.ndarray
    score: float
    polarity: str
    image_size: tuple[int, int]
    info: dict = field(default_factory=dict)

    @property
    def lines(self) -> np.ndarray:
        """(4, 3) side lines ``[nx, ny, c]`` of P1P2, P2P3, P3P4, P4P1."""
        return np.array([s.line for s in self.sides])

    @property
    def edge_points(self) -> list[np.ndarray]:
        return [s.points for s in self.sides]

    @property
    def line_rms(self) -> np.ndarray:
        return np.array([s.rms for s in self.sides])

    @property
    def visible_fraction(self) -> np.ndarray:
        return np.array([s.visible_fraction for s in self.sides])


def _weights(grad: Gradient, c_in: np.ndarray, c_out: np.ndarray) -> np.ndarray:
    """Channel weights making the inside-to-outside edge a positive peak: unit(c_in - c_out)."""
    dc = np.asarray(c_in, float) - np.asarray(c_out, float)
    nn = float(np.linalg.norm(dc))
    if nn < 1e-6:
        return np.ones(grad.img.shape[2]) / np.sqrt(grad.img.shape[2])
    return dc / nn


def _strip_colour(grad: Gradient, a: np.ndarray, b: np.ndarray, nrm: np.ndarray, d0: float, d1: float) -> np.ndarray:
    """Median colour of a strip along side a-b at normal offsets d0..d1 (px)."""
    f = np.linspace(0.2, 0.8, 40)[:, None]
    base = a + f * (b - a)
    dd = np.linspace(d0, d1, 4)
    P = (base[:, None, :] + dd[None, :, None] * nrm).reshape(-1, 2)
    H, W = grad.shape
    ok = (P[:, 0] >= 0) & (P[:, 0] <= W - 1) & (P[:, 1] >= 0) & (P[:, 1] <= H - 1)
    if ok.sum() < 4:
        return np.full(grad.img.shape[2], np.nan)
    return np.median(bilinear(grad.img, P[ok, 0], P[ok, 1]), axis=0)


def refine_quad(grad: Gradient, corners: np.ndarray, *, polarity: str = "bright",
                c_in: np.ndarray | None = None, min_contrast: float = 8.0, iterations: int = 3,
                min_points: int = 20, min_visible: float = 0.25, name: str = "image") -> RectangleDetection:
    """Sub-pixel sides and corners of the quadrilateral near ``corners`` (4, 2) (module doc, steps 2-4).

    ``polarity``: "bright" (inside brighter than outside) or "dark"; for colour images the channel
    weights come from ``c_in`` (the quad's colour) and the median colour outside each side.
    """
    c = np.asarray(corners, float)
    if signed_area(c) > 0:
        c = c[::-1].copy()
    H, W = grad.shape
    sgn = 1.0 if polarity == "bright" else -1.0
    rng = np.random.default_rng(0)
    sides: list[EdgeSide] = []
    for it in range(iterations):
        sides = []
        lines = []
        for k in range(4):
            a, b = c[k], c[(k + 1) % 4]
            t = (b - a) / np.linalg.norm(b - a)
            out = np.array([-t[1], t[0]])  # outward for negative signed area (counter-clockwise on screen)
            if grad.img.shape[2] == 1:
                w = np.array([sgn])
            else:
                ci = c_in if c_in is not None else _strip_colour(grad, a, b, out, -6.0, -3.0)
                co = _strip_colour(grad, a, b, out, 3.0, 6.0)
                if np.any(~np.isfinite(ci)) or np.any(~np.isfinite(co)):
                    raise FeatureError(f"{name}: side {k + 1} lies outside the image")
                w = _weights(grad, ci, co)
            pts, pk, n_in = side_edge_points(grad, a, b, out, w, min_contrast=min_contrast, rng=rng)
            if len(pts) < max(min_points, min_visible * max(n_in, 1)):
                raise FeatureError(f"{name}: side {k + 1} has too few edge points ({len(pts)} of {n_in} "
                                   "samples in the image): occluded, outside the image, or no edge")
            ln, keep = fit_line_robust(pts)
            if ln[:2] @ out < 0:
                ln = -ln
            pts, pk = pts[keep], pk[keep]
            r = pts @ ln[:2] - ln[2]
            sides.append(EdgeSide(points=pts, line=ln, rms=float(np.sqrt(np.mean(r ** 2))),
                                  visible_fraction=len(pts) / max(n_in, 1), strength=float(np.median(pk)),
                                  n_samples=n_in))
            lines.append(ln)
        try:
            c = np.array([_intersect(lines[k - 1], lines[k]) for k in range(4)])
        except FeatureError:
            raise FeatureError(f"{name}: adjacent sides are parallel (not a quadrilateral)") from None
        # corners[k] joins side k-1 and side k: re-index so that side k runs from corner k to corner k+1
        if not np.all(np.isfinite(c)) or np.any(np.abs(c - [W / 2, H / 2]) > 10 * max(W, H)):
            raise FeatureError(f"{name}: the sides do not close to a quadrilateral")
        if signed_area(c) >= 0 or not _convex(c):
            raise FeatureError(f"{name}: the fitted sides do not form a convex quadrilateral")
    idx = order_corners(c)
    c = c[idx]
    # side k of the old order runs from old corner k to k+1; new side i runs from new corner i to i+1
    sides = [sides[int(idx[i])] for i in range(4)]
    inimg = (c[:, 0] >= -0.5) & (c[:, 0] <= W - 0.5) & (c[:, 1] >= -0.5) & (c[:, 1] <= H - 0.5)
    score = float(sum(len(s.points) for s in sides) * STEP_S)
    return RectangleDetection(corners=c, sides=sides, in_image=inimg, score=score, polarity=polarity,
                              image_size=(W, H))


def _convex(c: np.ndarray) -> bool:
    e = np.roll(c, -1, axis=0) - c
    cr = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    return bool(np.all(cr < 0) or np.all(cr > 0))


# ------------------------------------------------------------------------------------ coarse candidates
def _otsu(x: np.ndarray) -> float:
    h = np.bincount(np.clip(x, 0, 255).astype(np.int64).ravel(), minlength=256).astype(float)
    p = h / max(h.sum(), 1)
    w = np.cumsum(p)
    mu = np.cumsum(p * np.arange(256))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (mu[-1] * w - mu) ** 2 / (w * (1 - w))
    s[~np.isfinite(s)] = 0
    return float(np.argmax(s)) + 0.5


#: Width (px) of the dark things a closing removes before the local threshold of :func:`_masks` (hands, arms, text).
OCCLUDER_PX = 41


def _masks(img: np.ndarray, polarity: str, color: np.ndarray | None) -> list[np.ndarray]:
    """Binary masks of candidate regions (module doc, step 1)."""
    if color is not None:
        dist = np.linalg.norm(img - color, axis=-1)
        return [dist < t for t in (30.0, 50.0, 80.0)]
    gray = img.mean(axis=2) if img.ndim == 3 else img
    g = gray if polarity == "bright" else 255.0 - gray
    t0 = _otsu(g)
    hi = g[g > t0]
    t1 = _otsu(hi) if hi.size > 100 else t0
    local = ndimage.uniform_filter(g, size=max(g.shape) // 4 | 1)
    # the same local threshold on the image with the dark hands, arms and print (narrower than OCCLUDER_PX) removed by a
    # closing of the grey image (for a dark sheet, an opening of g = 255 - grey): they no longer lower the local mean
    # (the background beside them is not taken for the sheet) nor cut the sheet into pieces
    k = np.ones((OCCLUDER_PX, OCCLUDER_PX), np.uint8)
    closed = cv2.morphologyEx(g.astype(np.float32), cv2.MORPH_CLOSE if polarity == "bright" else cv2.MORPH_OPEN, k)
    local_c = ndimage.uniform_filter(closed, size=max(g.shape) // 4 | 1)
    masks = [g > t0, g > t1, g > 0.5 * (t0 + t1), g > local + 10.0, closed > local_c + 10.0, closed > _otsu(closed)]
    if img.ndim == 3:  # a coloured face may differ from its surroundings in one channel only
        for c in range(3):
            tc = _otsu(img[..., c])
            masks += [img[..., c] > tc, img[..., c] < tc]
    return masks


def _hull_quads(mask: np.ndarray, min_area: float, box: tuple[int, int, int, int], outline: bool = False
                ) -> list[np.ndarray]:
    """Coarse quads (4, 2) of the large components of ``mask`` (module doc, step 1): the mask as it is,
    closed by 5x5 (joins a sheet's pieces that JPEG blur separated) and opened by 3x3 (cuts thin bridges);
    from each component's convex hull, or with ``outline`` from its own outline (:func:`_quad_from_contour`)."""
    u0, v0, u1, v1 = box
    base = np.zeros(mask.shape, np.uint8)
    base[v0:v1 + 1, u0:u1 + 1] = mask[v0:v1 + 1, u0:u1 + 1]
    variants = [base, cv2.morphologyEx(base, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)),
                cv2.morphologyEx(base, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))]
    quads = []
    for m in variants:
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        for k in range(1, n):
            if stats[k, cv2.CC_STAT_AREA] < min_area:
                continue
            comp = (lab == k).astype(np.uint8)
            cnts, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            pts = np.concatenate(cnts).reshape(-1, 2)
            hull = cv2.convexHull(pts.astype(np.float32)).reshape(-1, 2).astype(float)
            if cv2.contourArea(hull.astype(np.float32)) < min_area:
                continue
            q = _quad_from_contour(pts.astype(float), box) if outline else _quad_from_hull(hull, box)
            if q is not None:
                quads.append(q)
    return quads


def _longest_sides(poly: np.ndarray, box: tuple[int, int, int, int]):
    """The edges ``(e0, e1)`` of a polygon (n, 2), their lengths, the edges not on the picture border and, of those,
    the four longest in cyclic order; None when fewer than four edges are off the border."""
    e0, e1 = poly, np.roll(poly, -1, axis=0)
    on_border = np.zeros(len(poly), bool)
    for ax, lim in ((0, box[0]), (0, box[2]), (1, box[1]), (1, box[3])):
        on_border |= (np.abs(e0[:, ax] - lim) < 3) & (np.abs(e1[:, ax] - lim) < 3)
    length = np.linalg.norm(e1 - e0, axis=1)
    real = np.flatnonzero(~on_border)
    if len(real) < 4:
        return None
    top = np.sort(real[np.argsort(length[real])[::-1][:4]])
    return e0, e1, length, real, top


def _corners_of_sides(e0: np.ndarray, e1: np.ndarray, top: np.ndarray,
                      box: tuple[int, int, int, int]) -> np.ndarray | None:
    """The lines through the four edges ``top`` intersected into corners; None when two are parallel, a corner
    lies more than three picture sizes from the picture's centre, or the quadrilateral is not convex."""
    W, H = box[2] - box[0] + 1, box[3] - box[1] + 1
    lines = []
    for i in top:
        t = (e1[i] - e0[i]) / max(np.linalg.norm(e1[i] - e0[i]), 1e-9)
        n = np.array([-t[1], t[0]])
        lines.append(np.array([n[0], n[1], n @ e0[i]]))
    try:
        c = np.array([_intersect(lines[k], lines[(k + 1) % 4]) for k in range(4)])
    except FeatureError:
        return None
    if np.any(np.abs(c - [box[0] + W / 2, box[1] + H / 2]) > 3 * max(W, H)) or not _convex(c):
        return None
    return c


def _quad_from_contour(contour: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray | None:
    """Four lines of a component's own outline (not its hull), or None: the four longest straight pieces of its
    Douglas-Peucker polygon (picture-border edges dropped), in cyclic order, intersected. Where clutter as bright
    as the sheet touches a side, the hull bulges over it but the outline keeps the side's visible pieces."""
    per = float(cv2.arcLength(contour.astype(np.float32).reshape(-1, 1, 2), True))
    poly = cv2.approxPolyDP(contour.astype(np.float32).reshape(-1, 1, 2), 0.01 * per, True).reshape(-1, 2).astype(float)
    sides = _longest_sides(poly, box) if len(poly) >= 4 else None
    if sides is None:
        return None
    e0, e1, length, _, top = sides
    if length[top].min() < 0.05 * per:
        return None
    return _corners_of_sides(e0, e1, top, box)


def _quad_from_hull(hull: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray | None:
    """Four lines of a convex hull (edges on the picture border dropped) intersected into corners, or None: the
    finest Douglas-Peucker polygon (tolerance 1-6 % of the perimeter) whose four longest edges leave at most 15 % of
    the perimeter to the others."""
    per = _perimeter(hull)
    for eps in (0.01, 0.015, 0.02, 0.03, 0.045, 0.06):
        poly = cv2.approxPolyDP(hull.astype(np.float32).reshape(-1, 1, 2), eps * per, True).reshape(-1, 2).astype(float)
        sides = _longest_sides(poly, box) if len(poly) >= 4 else None
        if sides is None:
            return None
        e0, e1, length, real, top = sides
        if length[np.setdiff1d(real, top)].sum() > 0.15 * per:
            continue
        return _corners_of_sides(e0, e1, top, box)
    return None


def _dedupe(quads: list[np.ndarray], tol: float = 6.0) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for q in quads:
        qo = q[order_corners(q)]
        if not any(np.max(np.linalg.norm(qo - o, axis=1)) < tol for o in out):
            out.append(qo)
    return out


#: A refined candidate's score over its coarse quadrilateral's perimeter is below this (at most 0.99 on OpenCV's 14
#: card photographs, bright and dark; the refined sides lie within the pass-1 window of the coarse ones).
SCORE_BOUND = 1.2


#: A coarse candidate this close (px, every corner) to a refined detection is not refined again.
DUP_SKIP_PX = 6.0


def _perimeter(c: np.ndarray) -> float:
    return float(np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1).sum())


def _contains(c: np.ndarray, p: np.ndarray) -> bool:
    e = np.roll(c, -1, axis=0) - c
    r = p - c
    cr = e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0]
    return bool(np.all(cr < 0) or np.all(cr > 0))


# ------------------------------------------------------------------------------------------- public API
def detect_photo_rectangles(image: np.ndarray, *, polarity: str = "bright", color: Sequence[float] | None = None,
                      seed: Sequence[float] | None = None, min_area_frac: float = 0.02,
                      min_contrast: float = 8.0, max_results: int = 5, name: str = "image") -> list[RectangleDetection]:
    """Quadrilaterals in a photograph, best (largest supported side length) first (module doc).

    ``image``: (H, W) grey or (H, W, 3) colour, any numeric type in 0..255. ``polarity``: the rectangle is
    "bright" (a white sheet) or "dark" compared with its surroundings (grey images; ignored with
    ``color``). ``color``: (r, g, b) 0..255 of a coloured face; ``seed``: a point (u, v) the rectangle must
    contain. Raises :class:`FeatureError` when nothing is found.
    """
    if polarity not in ("bright", "dark"):
        raise InputError(f"polarity: expected 'bright' or 'dark', got {polarity!r}")
    img = as_image(image, name)
    H, W = img.shape[:2]
    col = None if color is None else np.asarray(color, float).reshape(3)
    if col is not None and img.ndim != 3:
        raise InputError(f"color: {name} is a grey image (a colour needs an RGB photograph)")
    grad = Gradient.of(img)
    masks = _masks(img, polarity, col)
    found: list[RectangleDetection] = []
    why: list[str] = []
    n_cands = 0
    # the components' hulls first; their outlines only when no hull survives (clutter as bright as the sheet
    # touching a side makes the hull bulge over it; the outline keeps the side's visible pieces); then the same at
    # LOW_CONTRAST (a white sheet on a white wall or a light desk: its edges are a few grey levels per px)
    low = min(min_contrast, LOW_CONTRAST)
    passes = [(min_contrast, False), (min_contrast, True)] + ([(low, False), (low, True)] if low < min_contrast else [])
    quads: dict[bool, list[np.ndarray]] = {}
    for contrast, outline in passes:
        if found:
            break
        if outline not in quads:
            cands: list[np.ndarray] = []
            for m in masks:
                cands += _hull_quads(m, min_area_frac * H * W, grad.box, outline)
            cands = _dedupe(cands)
            if seed is not None:
                cands = [q for q in cands if _contains(q, np.asarray(seed, float))]
            quads[outline] = cands
            n_cands += len(cands)
        # largest first; a candidate whose score cannot reach a rival's (RIVAL_SCORE_RATIO of the best so far) is not
        # refined: a score (supported side length) is at most SCORE_BOUND x the coarse quadrilateral's perimeter
        best = 0.0  # nothing is found before a pass (the loop stops at the first pass that finds)
        for per, q in sorted(((_perimeter(q), q) for q in quads[outline]), key=lambda pq: -pq[0]):
            if SCORE_BOUND * per < RIVAL_SCORE_RATIO * best:
                continue
            qo = q[order_corners(q)]
            if any(np.max(np.linalg.norm(qo - d.corners, axis=1)) < DUP_SKIP_PX for d in found):
                continue  # it would converge to that detection (the duplicates are merged below)
            try:
                det = refine_quad(grad, q, polarity=polarity, c_in=col, min_contrast=contrast, name=name)
            except FeatureError as exc:
                why.append(str(exc))
                continue
            if seed is not None and not _contains(det.corners, np.asarray(seed, float)):
                continue
            found.append(det)
            best = max(best, det.score)
    if not n_cands:
        raise FeatureError(f"{name}: no quadrilateral region found")
    if not found:
        raise FeatureError(f"{name}: no candidate survived the edge refinement ({why[0] if why else 'none'})")
    # merge duplicates (different masks converge to the same edges), keep the best score
    found.sort(key=lambda d: -d.score)
    out: list[RectangleDetection] = []
    for d in found:
        if not any(np.max(np.linalg.norm(d.corners - o.corners, axis=1)) < 3.0 for o in out):
            out.append(d)
    return out[:max_results]


def detect_photo_rectangle(image: np.ndarray, **kw) -> RectangleDetection:
    """The best quadrilateral of :func:`detect_photo_rectangles`."""
    return detect_photo_rectangles(image, **kw)[0]


#: A second quadrilateral outside the best one with at least this fraction of its score makes the choice a guess.
RIVAL_SCORE_RATIO = 0.8


def rival_rectangles(dets: Sequence[RectangleDetection], ratio: float = RIVAL_SCORE_RATIO) -> list[RectangleDetection]:
    """The detections of :func:`detect_photo_rectangles` (best first) that rival the best one: a score at least
    ``ratio`` of its score, and not nested with it (neither centre inside the other quadrilateral): two equal
    sheets in one photograph, where taking the best is a guess."""
    if not dets:
        return []
    best = dets[0]
    return [d for d in dets[1:] if d.score >= ratio * best.score
            and not _contains(best.corners, d.corners.mean(0)) and not _contains(d.corners, best.corners.mean(0))]


def refit(det: RectangleDetection, transform: Callable[[np.ndarray], np.ndarray] | None = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lines, corners and per-side RMS after mapping every edge point by ``transform`` (e.g. undistortion).

    Returns (corners (4, 2) P1..P4 in the transformed coordinates, lines (4, 3), rms (4,) px). The sides'
    outlier masks are recomputed (3 MAD).
    """
    lines, rms = [], []
    for s in det.sides:
        p = s.points if transform is None else transform(s.points)
        ln, keep = fit_line_robust(p)
        if ln[:2] @ s.line[:2] < 0:
            ln = -ln
        r = p[keep] @ ln[:2] - ln[2]
        lines.append(ln)
        rms.append(float(np.sqrt(np.mean(r ** 2))))
    c = np.array([_intersect(lines[k - 1], lines[k]) for k in range(4)])
    return c, np.array(lines), np.array(rms)
