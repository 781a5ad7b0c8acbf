"""Drawn photographs with exactly known edges: a rectangle or a chessboard seen through a distorting lens.

The ground truth of the real-image chain's tests: a convex quadrilateral (a sheet) or a projected chessboard
drawn with exact area coverage of the edge pixels (``ss x ss`` samples per pixel near an edge; pixel centres at
integer ``(u, v)``, pixel ``(u, v)`` covering ``[u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]``), optionally through
OpenCV's lens model (every sample is mapped to the ideal image with ``cv2.undistortPoints``, an implementation
independent of :mod:`study.geometry.distortion`), a light ramp, clutter outside the sheet, an occluding disc,
Gaussian blur (optics), noise and JPEG. A sheet may carry printed text or a photograph with text (:func:`page`,
mapped onto the sheet by its homography) and be held by hands (:func:`draw_hand`: a palm, four fingers and the
arm from the image border, drawn over everything). Every random draw comes from ``seed``.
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


#: Printed content of a sheet (:func:`page`): none, lines of text, or a photograph above lines of text.
CONTENTS = (None, "text", "photo")


def page(content: str | None, paper: float, aspect: float = 1.414, width: int = 600, margin: float = 0.06,
         seed: int = 0) -> np.ndarray:
    """(h, width) float raster of a printed sheet seen flat: ``paper`` grey, and for ``content="text"`` lines of
    dark text (OpenCV's Hershey font, random words), for ``"photo"`` a smooth random photograph (grey 25-235,
    dark and bright areas) over the upper 55 % above text; ``margin`` (fraction of the width) stays blank. The
    sheet's height is ``aspect`` times its width (A4: 1.414)."""
    if content not in CONTENTS:
        raise InputError(f"content: expected one of {CONTENTS}, got {content!r}")
    rng = np.random.default_rng(seed)
    h = int(round(width * aspect))
    img = np.full((h, width), int(np.clip(round(paper), 0, 255)), np.uint8)  # cv2.putText draws on 8 bits
    if content is None:
        return img.astype(float)
    m = int(round(margin * width))
    top = m
    if content == "photo":
        bottom = int(0.55 * h)
        noise = ndimage.gaussian_filter(rng.normal(size=(bottom - m, width - 2 * m)), 18.0)
        noise = (noise - noise.min()) / max(np.ptp(noise), 1e-9)
        img[m:bottom, m:width - m] = np.rint(25.0 + 210.0 * noise).astype(np.uint8)
        top = bottom + m // 2
    letters = "abcdefghijklmnopqrstuvwxyz"
    line = int(0.045 * width)
    for y in range(top + line, h - m, int(1.6 * line)):
        x = m
        while True:
            word = "".join(rng.choice(list(letters), int(rng.integers(2, 10))))
            (tw, _), _ = cv2.getTextSize(word, cv2.FONT_HERSHEY_SIMPLEX, line / 30.0, 2)
            if x + tw > width - m:
                break
            cv2.putText(img, word, (x, y), cv2.FONT_HERSHEY_SIMPLEX, line / 30.0, 30, 2, cv2.LINE_AA)
            x += tw + int(0.6 * line)
    return img.astype(float)


def draw_hand(img: np.ndarray, u: float, v: float, size: float, angle_deg: float, level: float = 165.0) -> None:
    """Draw a hand in place on ``img`` (H, W) or (H, W, C) float: a palm (ellipse of half-length ``size`` px) at
    ``(u, v)``, four fingers and a thumb pointing away from ``angle_deg`` (the direction, in image degrees, the arm
    comes from), and the arm to beyond the image border; grey ``level`` with a soft shading."""
    H, W = img.shape[:2]
    mask = np.zeros((H, W), np.uint8)
    a = np.radians(angle_deg)
    d = np.array([np.cos(a), np.sin(a)])  # towards the arm
    n = np.array([-d[1], d[0]])
    c = np.array([u, v], float)
    cv2.ellipse(mask, (int(round(u)), int(round(v))), (int(size), int(0.8 * size)), float(angle_deg), 0, 360, 255, -1)
    arm_end = c + d * 4.0 * max(H, W)
    cv2.line(mask, tuple(int(x) for x in c), tuple(int(x) for x in arm_end), 255, int(1.2 * size))
    for k, off in enumerate((-0.6, -0.2, 0.2, 0.6)):
        base = c - 0.7 * size * d + off * size * n
        tip = base - (1.1 + 0.25 * (1 - abs(off))) * size * d
        cv2.line(mask, tuple(int(x) for x in base), tuple(int(x) for x in tip), 255, max(2, int(0.32 * size)))
    thumb = c + 0.8 * size * n
    cv2.line(mask, tuple(int(x) for x in c), tuple(int(x) for x in thumb - 0.5 * size * d + 0.5 * size * n), 255,
             max(2, int(0.35 * size)))
    m = mask > 0
    shade = level * (0.9 + 0.1 * np.cos(np.linspace(0, np.pi, W)))[None, :]
    if img.ndim == 3:
        img[m] = np.broadcast_to(shade[..., None], img.shape)[m]
    else:
        img[m] = np.broadcast_to(shade, img.shape)[m]


def draw_quad(size: tuple[int, int], corners: Sequence[Sequence[float]], *, inside: Sequence[float] | float = 235.0,
              outside: Sequence[float] | float = 90.0, ss: int = 8, illum: float = 0.0, clutter: int = 0,
              occluder: tuple[float, float, float, float] | None = None, blur: float = 0.8, noise: float = 1.5,
              jpeg: int | None = None, K: np.ndarray | None = None, dist: Sequence[float] | None = None,
              content: str | None = None, aspect: float = 1.414,
              hands: Sequence[tuple[float, float, float, float]] = (), seed: int = 0) -> np.ndarray:
    """(H, W) grey or (H, W, 3) RGB uint8 image of the convex quadrilateral ``corners`` (ideal pixels).

    ``inside``/``outside``: grey level or RGB; ``illum``: relative brightness change across the image (a linear
    ramp); ``clutter``: random discs outside the quadrilateral (drawn at pixel level, under it); ``occluder``:
    ``(u, v, radius, level)`` disc drawn on top (a hand); ``K`` (3x3), ``dist``: the lens (OpenCV's model and
    order; the corners are then ideal pixels and the image is distorted); ``content``: printed on the sheet
    (:func:`page` of a sheet ``aspect`` times as high as wide, mapped by the homography of corners P1 P2 P3 P4 =
    the page's top-left, bottom-left, bottom-right, top-right; grey images only); ``hands``: ``(u, v, size,
    angle_deg)`` per hand (:func:`draw_hand`), drawn on top. The quadrilateral's coverage is exact to ``1 / ss^2``
    in every pixel within 2.5 px of its sides (the printed content keeps a blank margin there).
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
    if content is None:
        img = img * (1.0 - cov[..., None]) + ins * cov[..., None]
    else:
        if C != 1:
            raise InputError("draw_quad: printed content needs a grey sheet (one inside and outside level)")
        pg = page(content, float(ins[0]), aspect, seed=seed + 1000)
        ph, pw = pg.shape
        Hm = cv2.getPerspectiveTransform(np.float32([[0, 0], [0, ph - 1], [pw - 1, ph - 1], [pw - 1, 0]]),
                                         np.float32(c))
        Q = cv2.perspectiveTransform(Pu.reshape(-1, 1, 2), np.linalg.inv(Hm)).reshape(H, W, 2).astype(np.float32)
        printed = cv2.remap(pg.astype(np.float32), Q[..., 0], Q[..., 1], cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=float(ins[0]))
        img = img * (1.0 - cov[..., None]) + printed[..., None] * cov[..., None]
    if occluder is not None:
        ou, ov, orad, olev = occluder
        img[(Pu[..., 0] - ou) ** 2 + (Pu[..., 1] - ov) ** 2 < orad * orad] = olev
    for hand in hands:
        draw_hand(img, *hand)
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


def held_sheets(n: int, *, content: str | None = "text", hands: int = 0, polarity: str = "bright",
                size: tuple[int, int] = (640, 480), seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` drawn photographs of an A4 sheet (``content`` printed on it, :func:`page`) held by ``hands`` hands over
    its sides, on a light wall: ``polarity="bright"``, the sheet (235) 30 grey levels brighter than the wall (205);
    ``"dark"``, the sheet (222) 28 levels darker than a white wall (250); a 15 % light ramp, blur 0.8 px, noise 1.5,
    JPEG 90. Poses: tilts up to 35 deg, 2.3-3.0 sheet widths away from a 530 px camera, the whole sheet in view.
    Returns ``[(image (H, W) uint8, true corners (4, 2) P1..P4 = top-left, bottom-left, bottom-right, top-right of
    the page)]``; every draw from ``seed``."""
    from scipy.spatial.transform import Rotation

    if polarity not in ("bright", "dark"):
        raise InputError(f"polarity: expected 'bright' or 'dark', got {polarity!r}")
    W, H = size
    K = np.array([[530.0, 0, W / 2], [0, 530.0, H / 2], [0, 0, 1]])
    X = np.array([[-0.5, -0.707, 0], [-0.5, 0.707, 0], [0.5, 0.707, 0], [0.5, -0.707, 0]])
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        R = Rotation.from_euler("xyz", rng.uniform([-35, -35, -15], [35, 35, 15]), degrees=True).as_matrix()
        t = np.array([rng.uniform(-0.25, 0.25), rng.uniform(-0.15, 0.15), rng.uniform(2.3, 3.0)])
        c = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, None)[0].reshape(-1, 2)
        if c[:, 0].min() < 15 or c[:, 0].max() > W - 15 or c[:, 1].min() < 15 or c[:, 1].max() > H - 15:
            continue
        hs = []
        for _ in range(hands):  # over a side, the arm pointing away from the sheet's centre
            s = int(rng.integers(4))
            p = c[s] + rng.uniform(0.3, 0.7) * (c[(s + 1) % 4] - c[s])
            away = p - c.mean(0)
            hs.append((float(p[0]), float(p[1]), float(rng.uniform(22, 32)),
                       float(np.degrees(np.arctan2(away[1], away[0])))))
        sheet, wall = (235.0, 205.0) if polarity == "bright" else (222.0, 250.0)
        img = draw_quad(size, c, inside=sheet, outside=wall, content=content, hands=hs, illum=0.15, blur=0.8,
                        noise=1.5, jpeg=90, seed=int(rng.integers(1 << 30)))
        out.append((img, c))
    return out
