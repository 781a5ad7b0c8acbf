"""Chessboards in photographs: corners, the rows and columns as two groups of parallels, the outer border.

* :func:`find_chessboard`: OpenCV's classic ``cv2.findChessboardCorners`` with ``cv2.cornerSubPix`` (searched
  first cheaply on the halved photograph, then with OpenCV's sample's flags, reduced to :data:`DETECT_MAX_SIDE`
  for a large photograph, then at full resolution; the corners always refined at full resolution), then ``cv2.findChessboardCornersSB`` (default flags, then ``EXHAUSTIVE | ACCURACY``) if the
  classic detector finds nothing; corners as a grid ``(rows, cols, 2)`` in a canonical index order:
  ``grid[0, 0]`` is the end of the diagonal with the smaller ``u + v`` (OpenCV's order is otherwise kept,
  so OpenCV's board frame for the same index order is the frame of the rotations compared with it).
  Board frame: X along a row (increasing column index), Y along a column (increasing row index),
  Z = X x Y; object point of ``grid[r, c]`` = ``(c, r, 0)`` squares.
* :func:`grid_lines`: the rows (parallel to X, ordered by Y) and the columns (parallel to Y, ordered by X),
  as point sets for :func:`study.geometry.vanishing.vanishing_point`.
* :func:`outer_border`: the pattern's outer border (the outer edges of the border squares, about one square
  beyond the outer corner rows/columns), located from the gradient with
  :func:`study.world.photo.curve_edge_points` along the curve predicted from the corners; only the dark
  border squares give edge points. Returned as a :class:`study.world.photo.RectangleDetection`: more straight
  edges for the plumb-line estimate of the distortion.

Printed boards are often clipped by the printer's margin: on OpenCV's own photographs the outer squares of
two sides are about 0.6 square wide, so the border is searched 0.25-1.25 squares beyond the outer corners.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.interpolate import CubicSpline

from study.errors import DegenerateGeometryError, FeatureError, InputError
from study.geometry.vanishing import fit_line_robust, intersect_lines
from study.world import photo as pf


@dataclass
class Chessboard:
    """``grid`` (rows, cols, 2) corners in the canonical order (module doc); ``detector``: the OpenCV detector
    that found them; ``pattern`` (cols, rows) of inner corners."""

    grid: np.ndarray
    detector: str
    pattern: tuple[int, int]

    @property
    def object_points(self) -> np.ndarray:
        """(rows * cols, 3) board coordinates (squares) of ``grid.reshape(-1, 2)``."""
        r, c = self.grid.shape[:2]
        obj = np.zeros((r * c, 3))
        obj[:, :2] = np.mgrid[0:c, 0:r].T.reshape(-1, 2)
        return obj

    @property
    def image_points(self) -> np.ndarray:
        return self.grid.reshape(-1, 2)


#: Largest image side searched at full resolution by the classic detector; larger photographs are searched
#: reduced to this size first and the corners refined at full resolution (cornerSubPix).
DETECT_MAX_SIDE = 1000
#: The first, cheap search: the photograph halved (its larger side at most :data:`DETECT_MAX_SIDE`, at least
#: :data:`FAST_MIN_SIDE`), ``CALIB_CB_NORMALIZE_IMAGE`` only (no adaptive threshold): about 0.6 of the standard
#: search's time where it succeeds (12 of OpenCV's 14 sample boards), the corners refined at full resolution
#: within 0.003 px of the standard search's (measured on the 14); where it fails, the standard search follows.
FAST_MIN_SIDE = 320
_FAST_FLAGS = cv2.CALIB_CB_NORMALIZE_IMAGE
#: cornerSubPix: half window of OpenCV's calibration sample (11), capped at 0.45 of the smallest corner spacing.
SUBPIX_HALF_WINDOW = 11
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
_CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE


def _subpix(g: np.ndarray, c: np.ndarray, pattern: tuple[int, int]) -> np.ndarray:
    """cornerSubPix at full resolution with a window that cannot reach the next corner."""
    grid = c.reshape(pattern[1], pattern[0], 2)
    step = min(float(np.min(np.linalg.norm(np.diff(grid, axis=0), axis=-1))),
               float(np.min(np.linalg.norm(np.diff(grid, axis=1), axis=-1))))
    w = int(max(2, min(SUBPIX_HALF_WINDOW, 0.45 * step)))
    return cv2.cornerSubPix(g, c.astype(np.float32).reshape(-1, 1, 2), (w, w), (-1, -1), SUBPIX_CRITERIA)


def _classic_reduced(g: np.ndarray, side: int, pattern: tuple[int, int], flags: int) -> np.ndarray | None:
    """The classic detector on ``g`` resized (area average) to a larger side of ``side`` px; its corners in full
    resolution pixels (pixel centres at integers) before cornerSubPix, or None."""
    H, W = g.shape
    s = side / max(H, W)
    small = cv2.resize(g, (max(16, round(W * s)), max(16, round(H * s))), interpolation=cv2.INTER_AREA)
    ok, c = cv2.findChessboardCorners(small, pattern, flags=flags)
    if not ok:
        return None
    f = np.array([W / small.shape[1], H / small.shape[0]], dtype=np.float32)
    return c.reshape(-1, 2) * f + 0.5 * (f - 1)  # pixel centres


def _detect(g: np.ndarray, pattern: tuple[int, int]) -> tuple[np.ndarray | None, str]:
    """Corners (m, 1, 2) and the detector that found them: the classic ``findChessboardCorners`` with
    ``cornerSubPix`` at full resolution, searched first cheaply on the halved photograph (:data:`FAST_MIN_SIDE`),
    then with OpenCV's calibration sample's flags (reduced to :data:`DETECT_MAX_SIDE` for a large photograph, then
    at full resolution); else ``findChessboardCornersSB`` (default flags, then exhaustive and accurate)."""
    side = max(g.shape)
    fast = min(DETECT_MAX_SIDE, side // 2)
    if fast >= FAST_MIN_SIDE:
        c = _classic_reduced(g, fast, pattern, _FAST_FLAGS)
        if c is not None:
            return _subpix(g, c, pattern), "findChessboardCorners (reduced) + cornerSubPix"
    if side > DETECT_MAX_SIDE:
        c = _classic_reduced(g, DETECT_MAX_SIDE, pattern, _CLASSIC_FLAGS)
        if c is not None:
            return _subpix(g, c, pattern), "findChessboardCorners (reduced) + cornerSubPix"
    ok, c = cv2.findChessboardCorners(g, pattern, flags=_CLASSIC_FLAGS)
    if ok:
        return _subpix(g, c, pattern), "findChessboardCorners + cornerSubPix"
    for flags, what in ((0, "findChessboardCornersSB"),
                        (cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY, "findChessboardCornersSB (exhaustive)")):
        ok, c = cv2.findChessboardCornersSB(g, pattern, flags=flags)
        if ok:
            return c, what
    return None, ""


def find_chessboard(gray: np.ndarray, pattern: tuple[int, int] = (9, 6), name: str = "image") -> Chessboard:
    """Inner corners of a ``pattern = (cols, rows)`` chessboard (module doc): OpenCV's classic detector with
    ``cornerSubPix`` first (fast; it finds boards the sector-based detector misses, e.g. OpenCV's left05), then
    ``findChessboardCornersSB``.

    ``gray``: (H, W) grey or (H, W, 3) RGB image, 0..255. Raises :class:`FeatureError` when no board of that
    pattern is found, :class:`InputError` for a malformed image or pattern.
    """
    if (len(pattern) != 2 or not all(isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in pattern)
            or min(pattern) < 3):
        raise InputError(f"pattern: expected (cols, rows) of inner corners, each >= 3, got {pattern!r}")
    pattern = (int(pattern[0]), int(pattern[1]))
    g = np.asarray(gray)
    if g.ndim == 3 and g.shape[2] in (3, 4):
        g = cv2.cvtColor(np.clip(g[..., :3], 0, 255).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    if g.ndim != 2 or min(g.shape) < 16:
        raise InputError(f"{name}: expected an (H, W) grey or (H, W, 3) colour image, got shape {list(g.shape)}")
    if g.dtype != np.uint8:
        g = np.clip(g, 0, 255).astype(np.uint8)
    c, detector = _detect(g, pattern)
    if c is None:
        raise FeatureError(f"{name}: neither findChessboardCorners nor findChessboardCornersSB found a "
                           f"{pattern[0]}x{pattern[1]} chessboard")
    grid = c.reshape(pattern[1], pattern[0], 2).astype(float)
    if grid[0, 0].sum() > grid[-1, -1].sum():
        grid = grid[::-1, ::-1].copy()
    return Chessboard(grid=grid, detector=detector, pattern=pattern)


def grid_lines(grid: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(rows, columns): rows ``grid[r]`` (parallel to X, ordered by Y), columns ``grid[:, c]`` (parallel
    to Y, ordered by X); each a list of (n, 2) point arrays in index order."""
    g = np.asarray(grid, float)
    return [g[r] for r in range(g.shape[0])], [g[:, c] for c in range(g.shape[1])]


def _extrapolate(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """Point one step beyond p0 on the curve through p2, p1, p0 (quadratic extrapolation)."""
    return 3 * p0 - 3 * p1 + p2


def outer_border(image: np.ndarray, board: Chessboard, *, min_contrast: float = 8.0,
                 name: str = "image") -> pf.RectangleDetection:
    """The pattern's outer border as a rectangle with sub-pixel edges (module doc).

    For each side the curve one square beyond the outermost corners is predicted by quadratic extrapolation
    of the corner grid (across the border) and a cubic spline (along it); the edge is searched from the
    gradient 0.25-1.25 squares beyond the outer corners (full border squares and squares clipped by the
    printer's margin), dark inside (the border squares) and bright outside (the margin). Corners are the
    intersections of the four fitted lines. Raises :class:`FeatureError` when a side has too few edge points.
    """
    img = pf.as_image(image, name)
    grad = pf.Gradient.of(img)
    g = board.grid
    # corners of the border: extrapolate twice (across rows and across columns)
    beyond = _extrapolate
    top = beyond(g[0], g[1], g[2])          # (cols, 2) one square above row 0
    bot = beyond(g[-1], g[-2], g[-3])
    lef = beyond(g[:, 0], g[:, 1], g[:, 2])  # (rows, 2)
    rig = beyond(g[:, -1], g[:, -2], g[:, -3])
    c_tl = beyond(top[0], top[1], top[2])
    c_tr = beyond(top[-1], top[-2], top[-3])
    c_bl = beyond(bot[0], bot[1], bot[2])
    c_br = beyond(bot[-1], bot[-2], bot[-3])

    def dense(pts):
        """Spline through the border points, ~1 px apart, and the local square size (px) at each sample."""
        idx = np.arange(len(pts))
        cs = CubicSpline(idx, pts)
        L = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        t = np.linspace(0, len(pts) - 1, max(int(L), 2))
        return cs(t), np.linalg.norm(cs(t, 1), axis=1)

    curves = {"top": dense(np.vstack([c_tl, top, c_tr])), "right": dense(np.vstack([c_tr, rig, c_br])),
              "bottom": dense(np.vstack([c_br, bot[::-1], c_bl])), "left": dense(np.vstack([c_bl, lef[::-1], c_tl]))}
    quad = np.array([c_tl, c_tr, c_br, c_bl])
    orient = 1.0 if pf.signed_area(quad) > 0 else -1.0  # +1: tl, tr, br, bl runs clockwise on screen
    sides, lines = [], []
    for key in ("top", "right", "bottom", "left"):
        cur, sq = curves[key]
        tang = np.gradient(cur, axis=0)
        tang /= np.linalg.norm(tang, axis=1, keepdims=True)
        out = orient * np.stack([tang[:, 1], -tang[:, 0]], -1)  # outward for a clockwise polygon
        # predicted border 0.75 squares beyond the outer corners, searched +-0.5 square: the outer edge
        # of full border squares (1 square) and of squares clipped by the printer's margin (~0.6)
        base = cur - 0.25 * sq[:, None] * out
        k0 = max(2, int(0.25 * np.median(sq)))  # skip 1/4 square at each end (the corner squares' sides)
        pts, pk, n_in = pf.curve_edge_points(grad, base[k0:-k0], out[k0:-k0], np.array([-1.0]),
                                             0.5 * sq[k0:-k0], min_contrast=min_contrast)
        if len(pts) < 10:
            raise FeatureError(f"{name}: the pattern's {key} border has too few edge points ({len(pts)})")
        ln, keep = fit_line_robust(pts)
        if ln[:2] @ out[len(out) // 2] < 0:
            ln = -ln
        pts, pk = pts[keep], pk[keep]
        r = pts @ ln[:2] - ln[2]
        sides.append(pf.EdgeSide(points=pts, line=ln, rms=float(np.sqrt(np.mean(r ** 2))),
                                 visible_fraction=len(pts) / max(n_in, 1), strength=float(np.median(pk)),
                                 n_samples=n_in))
        lines.append(ln)
    # corners: tl = left ^ top, tr = top ^ right, br = right ^ bottom, bl = bottom ^ left
    try:
        cs = np.array([intersect_lines(lines[3], lines[0]), intersect_lines(lines[0], lines[1]),
                       intersect_lines(lines[1], lines[2]), intersect_lines(lines[2], lines[3])])
    except DegenerateGeometryError:
        raise FeatureError(f"{name}: two adjacent sides of the pattern's border are parallel") from None
    # sides[k] joins cs[k] and cs[k+1]; reorder to the P1..P4 convention
    if pf.signed_area(cs) > 0:
        cs = cs[::-1].copy()
        sides = [sides[2], sides[1], sides[0], sides[3]]
    idx = pf.order_corners(cs)
    cs = cs[idx]
    sides = [sides[int(i)] for i in idx]
    H, W = grad.shape
    inimg = (cs[:, 0] >= -0.5) & (cs[:, 0] <= W - 0.5) & (cs[:, 1] >= -0.5) & (cs[:, 1] <= H - 0.5)
    return pf.RectangleDetection(corners=cs, sides=sides, in_image=inimg,
                                 score=float(sum(len(s.points) for s in sides)), polarity="dark",
                                 image_size=(W, H))
