"""Drawn photographs with exactly known edges: a rectangle or a chessboard seen through a distorting lens.

The ground truth of the real-image chain's tests: a convex quadrilateral (a sheet) or a projected chessboard
drawn with exact area coverage of the edge pixels (``ss x ss`` samples per pixel near an edge; pixel centres at
integer ``(u, v)``, pixel ``(u, v)`` covering ``[u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]``), optionally through
OpenCV's lens model (every sample is mapped to the ideal image with ``cv2.undistortPoints``, an implementation
independent of :mod:`study.geometry.distortion`), a light ramp, clutter outside the sheet, an occluding disc,
Gaussian blur (optics), noise and JPEG. Every random draw comes from ``seed``.
"""
from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np
from scipy import ndimage

from study.errors import InputError

_CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)


def _ideal(P: np.ndarray, K: np.ndarray | None, dist: np.ndarray | None) -> np.ndarray:
    """Ideal (undistorted) pixels of image points ``P`` (..., 2) for the lens ``(K, dist)`` (identity without)."""
    if dist is None or not np.any(dist):
        return P
    flat = np.ascontiguousarray(P.reshape(-1, 1, 2), dtype=np.float64)
    return cv2.undistortPoints(flat, K, np.asarray(dist, float), None, None, K, _CRIT).reshape(P.shape)


def _inside(P: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Which points (..., 2) lie inside the convex polygon ``c`` (n, 2) (either orientation)."""
    sgn = np.sign(np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1]))
    ok = np.ones(P.shape[:-1], bool)
    for i in range(len(c)):
        a, b = c[i], c[(i + 1) % len(c)]
        ok &= sgn * ((b[0] - a[0]) * (P[..., 1] - a[1]) - (b[1] - a[1]) * (P[..., 0] - a[0])) >= 0
    return ok


def _edge_distance(P: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance (..., ) of points to the nearest side line of the polygon ``c``."""
    d = np.full(P.shape[:-1], np.inf)
    for i in range(len(c)):
        a, b = c[i], c[(i + 1) % len(c)]
        t = (b - a) / np.linalg.norm(b - a)
        d = np.minimum(d, np.abs((P[..., 0] - a[0]) * t[1] - (P[..., 1] - a[1]) * t[0]))
    return d


def _finish(img: np.ndarray, rng: np.random.Generator, illum: float, blur: float, noise: float,
            jpeg: int | None) -> np.ndarray:
    H, W = img.shape[:2]
    if illum:
        ramp = 1.0 + illum * ((np.arange(W)[None, :] / W - 0.5) + 0.5 * (np.arange(H)[:, None] / H - 0.5))
        img = img * ramp[..., None]
    if blur:
        for ch in range(img.shape[2]):
            img[..., ch] = ndimage.gaussian_filter(img[..., ch], blur)
    img = np.clip(np.rint(img + rng.normal(0.0, noise, img.shape)), 0, 255).astype(np.uint8)
    if img.shape[2] == 1:
        img = img[..., 0]
    if jpeg:
        ok, buf = cv2.imencode(".jpg", img if img.ndim == 2 else img[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(jpeg)])
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
        img = img if img.ndim == 2 else img[..., ::-1].copy()
    return img


def draw_quad(size: tuple[int, int], corners: Sequence[Sequence[float]], *, inside: Sequence[float] | float = 235.0,
              outside: Sequence[float] | float = 90.0, ss: int = 8, illum: float = 0.0, clutter: int = 0,
              occluder: tuple[float, float, float, float] | None = None, blur: float = 0.8, noise: float = 1.5,
              jpeg: int | None = None, K: np.ndarray | None = None, dist: Sequence[float] | None = None,
              seed: int = 0) -> np.ndarray:
    """(H, W) grey or (H, W, 3) RGB uint8 image of the convex quadrilateral ``corners`` (ideal pixels).

    ``inside``/``outside``: grey level or RGB; ``illum``: relative brightness change across the image (a linear
    ramp); ``clutter``: random discs outside the quadrilateral (drawn at pixel level, under it); ``occluder``:
    ``(u, v, radius, level)`` disc drawn on top (a hand); ``K`` (3x3), ``dist``: the lens (OpenCV's model and
    order; the corners are then ideal pixels and the image is distorted). The quadrilateral's coverage is exact
    to ``1 / ss^2`` in every pixel within 2.5 px of its sides.
    """
    W, H = (int(x) for x in size)
    c = np.asarray(corners, dtype=float)
    if c.shape != (4, 2) or W < 16 or H < 16:
        raise InputError("draw_quad: expected 4 corners (4, 2) and an image of at least 16 x 16")
    rng = np.random.default_rng(seed)
    ins = np.atleast_1d(np.asarray(inside, float))
    out = np.atleast_1d(np.asarray(outside, float))
    C = max(len(ins), len(out))
    vv, uu = np.mgrid[0:H, 0:W].astype(float)
    Pu = _ideal(np.stack([uu, vv], -1), K, dist)
    img = np.broadcast_to(out, (H, W, C)).astype(float).copy()
    for _ in range(clutter):
        bu, bv, br = rng.uniform(0, W), rng.uniform(0, H), rng.uniform(4, 30)
        img[(Pu[..., 0] - bu) ** 2 + (Pu[..., 1] - bv) ** 2 < br * br] = rng.uniform(20, 250, C)
    cov = _inside(Pu, c).astype(float)
    band = np.argwhere(_edge_distance(Pu, c) < 2.5)  # (m, 2) rows (v, u) whose coverage is fractional
    off = (np.arange(ss) + 0.5) / ss - 0.5
    S = np.stack(np.broadcast_arrays(band[:, 1, None, None] + off[None, None, :],
                                     band[:, 0, None, None] + off[None, :, None]), -1)  # (m, ss, ss, 2)
    cov[band[:, 0], band[:, 1]] = _inside(_ideal(S, K, dist), c).mean(axis=(1, 2))
    img = img * (1.0 - cov[..., None]) + ins * cov[..., None]
    if occluder is not None:
        ou, ov, orad, olev = occluder
        img[(Pu[..., 0] - ou) ** 2 + (Pu[..., 1] - ov) ** 2 < orad * orad] = olev
    return _finish(img, rng, illum, blur, noise, jpeg)


def chessboard_truth(R: np.ndarray, t: np.ndarray, K: np.ndarray, dist: Sequence[float] | None,
                     pattern: tuple[int, int] = (9, 6), square: float = 1.0) -> np.ndarray:
    """Image positions (rows, cols, 2) of a chessboard's inner corners (``cv2.projectPoints``, with the lens).

    Board frame: inner corner ``(r, c)`` at ``(c, r, 0) * square``; the board's squares extend one square beyond
    the inner corners on every side (``pattern[0] + 1`` by ``pattern[1] + 1`` squares)."""
    cols, rows = pattern
    X = np.zeros((rows, cols, 3))
    X[..., 0], X[..., 1] = np.meshgrid(np.arange(cols) * square, np.arange(rows) * square)
    uv, _ = cv2.projectPoints(X.reshape(-1, 3), cv2.Rodrigues(np.asarray(R, float))[0], np.asarray(t, float),
                              np.asarray(K, float), np.zeros(5) if dist is None else np.asarray(dist, float))
    return uv.reshape(rows, cols, 2)


def draw_chessboard(size: tuple[int, int], R: np.ndarray, t: np.ndarray, K: np.ndarray,
                    dist: Sequence[float] | None = None, *, pattern: tuple[int, int] = (9, 6), square: float = 1.0,
                    margin: float = 0.6, ss: int = 4, background: float = 110.0, blur: float = 0.7,
                    noise: float = 1.5, jpeg: int | None = None, seed: int = 0) -> np.ndarray:
    """(H, W) uint8 image of a chessboard (black 30, white 225) on a white sheet with ``margin`` squares of white
    around the squares, posed ``x_c = R x_w + t`` before the camera ``K`` with the lens ``dist`` (board frame of
    :func:`chessboard_truth`); ``ss x ss`` samples in every pixel an edge crosses (its corners lie in different
    squares)."""
    W, H = (int(x) for x in size)
    cols, rows = pattern
    rng = np.random.default_rng(seed)
    R = np.asarray(R, float)
    Kinv = np.linalg.inv(K)
    o = -R.T @ np.asarray(t, float)  # camera centre in the board frame

    def label_value(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Region label (square index, -1 sheet margin, -2 background) and grey value of image points (..., 2):
        the ray of each point meets the board plane z_w = 0 at x_w = o + s R^T K^-1 p."""
        Pu = _ideal(P, K, dist)
        ray = np.concatenate([Pu, np.ones(Pu.shape[:-1] + (1,))], -1) @ Kinv.T @ R
        sc = -o[2] / ray[..., 2]
        gx = (o[0] + sc * ray[..., 0]) / square + 1.0  # squares counted from the board's outer corner
        gy = (o[1] + sc * ray[..., 1]) / square + 1.0
        sq = (gx >= 0) & (gx < cols + 1) & (gy >= 0) & (gy < rows + 1)
        sheet = (gx >= -margin) & (gx < cols + 1 + margin) & (gy >= -margin) & (gy < rows + 1 + margin) & (sc > 0)
        ix, iy = np.floor(np.where(sq, gx, 0)), np.floor(np.where(sq, gy, 0))
        lab = np.where(sq, ix + (cols + 3) * iy, np.where(sheet, -1, -2)).astype(np.int64)
        val = np.where(sq & ((ix + iy) % 2 == 0), 30.0, np.where(sheet, 225.0, background))
        return lab, val

    vv, uu = np.mgrid[0:H, 0:W].astype(float)
    lab_c, img = label_value(np.stack([uu, vv], -1))
    cv_, cu_ = np.mgrid[0:H + 1, 0:W + 1].astype(float) - 0.5
    lab_k, _ = label_value(np.stack([cu_, cv_], -1))  # labels at the pixel corners
    corners = np.stack([lab_k[:-1, :-1], lab_k[:-1, 1:], lab_k[1:, :-1], lab_k[1:, 1:]], -1)
    mixed = np.argwhere(np.any(corners != lab_c[..., None], axis=-1))  # pixels an edge crosses
    off = (np.arange(ss) + 0.5) / ss - 0.5
    S = np.stack(np.broadcast_arrays(mixed[:, 1, None, None] + off[None, None, :],
                                     mixed[:, 0, None, None] + off[None, :, None]), -1)
    img[mixed[:, 0], mixed[:, 1]] = label_value(S)[1].mean(axis=(1, 2))
    img = img[..., None]
    return _finish(img, rng, 0.0, blur, noise, jpeg)
