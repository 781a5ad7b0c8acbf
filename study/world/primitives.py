"""Render primitives with exact ground truth: flat quadrilaterals (with the P1 marker), boxes and bars.

World coordinates are millimetres. A :class:`Quad`'s corners are P1..P4 in order; its P1 marker is a small
square patch of a distinct colour, inside the quad at the P1 corner (from 8 % to 23 % of each side from P1),
lifted 0.5 mm off the quad's front face (the side its normal ``(P2 - P1) x (P4 - P1)`` points to); seen from the
back, the marker is hidden. :func:`primitive_truth` gives each primitive's exact projections in a view
(model (1)-(3)), which the renderer records beside every image.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from study.errors import InputError
from study.geometry.camera import Intrinsics, project, world_to_camera
from study.geometry.so3 import check_rotation, cross

BACKGROUND = (0.18, 0.18, 0.20)
MARKER_INSET, MARKER_SIZE, MARKER_LIFT_MM = 0.08, 0.15, 0.5
#: P1 marker colours (the default bar colours, orange and purple, are kept out of this palette)
_PALETTE = ((0.1, 0.2, 0.95), (0.9, 0.1, 0.1), (0.1, 0.8, 0.1))


def _color(c: Any, name: str) -> tuple[float, float, float]:
    arr = np.asarray(c, dtype=float).reshape(-1)
    if arr.shape not in ((3,), (4,)) or not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
        raise InputError(f"{name}: expected (r, g, b) floats in [0, 1], got {c!r}")
    if np.issubdtype(np.asarray(c).dtype, np.integer) and np.any(arr > 0) and not np.all(np.isin(arr, (0, 1))):
        raise InputError(f"{name}: integer colour {c!r}; use floats in [0, 1]")
    return tuple(float(x) for x in arr[:3])


def _rotation(R: Any, name: str) -> np.ndarray:
    """A single 3x3 rotation matrix, checked (:func:`study.geometry.so3.check_rotation`)."""
    R = check_rotation(R, name)
    if R.shape != (3, 3):
        raise InputError(f"{name}: expected a finite 3x3 rotation matrix")
    return R


def _vec3(v: Any, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(f"{name}: expected 3 finite numbers")
    return v


def marker_color_for(color: Sequence[float]) -> tuple[float, float, float]:
    """The palette colour farthest from ``color`` (and from the background): the default P1 marker."""
    c = np.asarray(color, dtype=float)
    bg = np.asarray(BACKGROUND)
    score = [min(np.linalg.norm(np.asarray(p) - c), np.linalg.norm(np.asarray(p) - bg) * 1.5) for p in _PALETTE]
    return _PALETTE[int(np.argmax(score))]


@dataclass(frozen=True, eq=False)
class Quad:
    """A flat quadrilateral with corners P1..P4 (4, 3) in order, in world mm; see the module doc for the
    P1 marker (a patch of ``marker_color``, default: :func:`marker_color_for` ``color``)."""

    corners_w: np.ndarray
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    marker: bool = True
    marker_color: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        c = np.asarray(self.corners_w, dtype=float)
        if c.shape != (4, 3) or not np.all(np.isfinite(c)):
            raise InputError("Quad.corners_w: expected 4 finite 3-D corners P1..P4")
        n = cross(c[1] - c[0], c[3] - c[0])
        if np.linalg.norm(n) < 1e-9 * max(1.0, np.abs(c).max()) ** 2:
            raise InputError("Quad.corners_w: degenerate quad (P1, P2, P4 collinear)")
        object.__setattr__(self, "corners_w", c)
        object.__setattr__(self, "color", _color(self.color, "Quad.color"))
        mc = marker_color_for(self.color) if self.marker_color is None else _color(self.marker_color, "Quad.marker_color")
        object.__setattr__(self, "marker_color", mc)

    @property
    def normal(self) -> np.ndarray:
        n = cross(self.corners_w[1] - self.corners_w[0], self.corners_w[3] - self.corners_w[0])
        return n / np.linalg.norm(n)

    def marker_corners(self) -> np.ndarray:
        """The marker patch's 4 corners (world mm): ``P1 + s (P2 - P1) + t (P4 - P1)`` for ``s, t`` in
        ``[MARKER_INSET, MARKER_INSET + MARKER_SIZE]`` (fractions of each side), lifted off the front face."""
        P = self.corners_w
        e1, e2 = P[1] - P[0], P[3] - P[0]
        lo, hi = MARKER_INSET, MARKER_INSET + MARKER_SIZE
        pts = [P[0] + a * e1 + b * e2 for a, b in ((lo, lo), (hi, lo), (hi, hi), (lo, hi))]
        return np.array(pts) + MARKER_LIFT_MM * self.normal


@dataclass(frozen=True, eq=False)
class Box:
    """A cuboid: ``x_w = R x_box + center``, edges ``size`` (3,) along the box axes; corners in
    :func:`box_corners` order."""

    R: np.ndarray
    center: np.ndarray
    size: np.ndarray
    color: tuple[float, float, float] = (0.8, 0.8, 0.8)

    def __post_init__(self) -> None:
        object.__setattr__(self, "R", _rotation(self.R, "Box.R"))
        object.__setattr__(self, "center", _vec3(self.center, "Box.center"))
        s = _vec3(self.size, "Box.size")
        if np.any(s <= 0):
            raise InputError("Box.size: every edge length must be positive")
        object.__setattr__(self, "size", s)
        object.__setattr__(self, "color", _color(self.color, "Box.color"))

    @property
    def corners_w(self) -> np.ndarray:
        return box_corners(self.size) @ self.R.T + self.center


def box_corners(size: Sequence[float]) -> np.ndarray:
    """Box corners in its own frame: bottom face (z = -sz/2) counter-clockwise from (-,-), then the top."""
    sx, sy, sz = np.asarray(size, dtype=float) / 2
    sq = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]])
    return np.concatenate([np.c_[sq, np.full(4, -sz)], np.c_[sq, np.full(4, sz)]])


@dataclass(frozen=True, eq=False)
class Bar:
    """A thin cylinder of ``radius`` from the base ``p0`` to the tip ``p1`` (world mm); the tip is marked by
    a sphere of ``tip_color`` and radius 1.8 ``radius`` centred on ``p1`` (its image centre is the tip)."""

    p0: np.ndarray
    p1: np.ndarray
    radius: float = 4.0
    color: tuple[float, float, float] = (0.95, 0.6, 0.1)
    tip_color: tuple[float, float, float] = (0.6, 0.1, 0.8)

    def __post_init__(self) -> None:
        p0, p1 = _vec3(self.p0, "Bar.p0"), _vec3(self.p1, "Bar.p1")
        if np.linalg.norm(p1 - p0) <= 0:
            raise InputError("Bar: p0 and p1 coincide")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise InputError("Bar.radius: expected a positive number")
        object.__setattr__(self, "p0", p0)
        object.__setattr__(self, "p1", p1)
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "color", _color(self.color, "Bar.color"))
        object.__setattr__(self, "tip_color", _color(self.tip_color, "Bar.tip_color"))

    @property
    def tip_radius(self) -> float:
        return 1.8 * self.radius


Primitive = Quad | Box | Bar
def _project_or_none(points_w: np.ndarray, R: np.ndarray, t: np.ndarray, K: Intrinsics) -> list | None:
    pc = world_to_camera(points_w, R, t)
    if np.any(pc[..., 2] <= 0):
        return None
    return project(pc, K).tolist()


def primitive_truth(p: Primitive, K: Intrinsics, R: np.ndarray, t: np.ndarray, image_size: tuple[int, int]) -> dict:
    """Ground truth of one primitive in one view: world points and their projections (None if behind)."""
    W, H = image_size
    if isinstance(p, Quad):
        d = {"type": "quad", "color": list(p.color), "corners_w": p.corners_w.tolist(),
             "corners_uv": _project_or_none(p.corners_w, R, t, K)}
        pts = d["corners_uv"]
    elif isinstance(p, Box):
        d = {"type": "box", "color": list(p.color), "R": p.R.tolist(), "center": p.center.tolist(),
             "size": p.size.tolist(), "corners_w": p.corners_w.tolist(),
             "corners_uv": _project_or_none(p.corners_w, R, t, K)}
        pts = d["corners_uv"]
    else:
        ends = np.stack([p.p0, p.p1])
        uv = _project_or_none(ends, R, t, K)
        d = {"type": "bar", "color": list(p.color), "tip_color": list(p.tip_color), "radius": p.radius,
             "p0_w": p.p0.tolist(), "p1_w": p.p1.tolist(), "ends_uv": uv}
        pts = uv
    d["in_image"] = bool(pts is not None and all(0 <= u <= W - 1 and 0 <= v <= H - 1 for u, v in pts))
    return d
