"""From photographs to intrinsics with the paper's method (Sec. III), with lens distortion (beyond the paper).

A *view* (:class:`LineView`) holds two groups of image curves that are straight and parallel in space, the
groups perpendicular: the rows and columns of a chessboard, or the two pairs of opposite sides of a
rectangle (a white sheet). Each curve is the list of pixels measured on it (corners, edge points).

:func:`self_calibrate` (the chain of ``study calibrate-images``):

1. *Distortion* (``distortion="k1"`` or ``"k1k2"``): the plumb-line estimate of OpenCV's radial
   coefficients and the distortion centre from every curve of every view
   (:func:`study.geometry.distortion.estimate_plumbline`); a curve found not straight is dropped (a chessboard
   row) or rejects its view (a sheet's side: a bent sheet, a false edge). Or known coefficients
   (:class:`Distortion`), or none.
2. Undistortion of every measured point.
3. Per view, the least-squares vanishing point of each group and the rectangle of the outermost lines
   constrained through them (:func:`study.geometry.vanishing.quad_from_groups`); the closed forms (15)-(21) of
   :func:`study.geometry.calibration.calibrate` on these rectangles.
4. *Robust screen* (:func:`study.geometry.vanishing.screen_views`): a view whose vanishing directions are not
   perpendicular with the intrinsics of the other views is rejected with the reason.
5. *Refinement* (:func:`study.geometry.refine.refine`) of the rectangles' corners, labelled consistently
   (:func:`consistent_labels`), after an aspect screen (the refinement assumes one rectangle: a view whose
   ``b / a`` with the closed-form camera is not the others' is rejected), then a per-view residual test: a view whose reprojection RMS exceeds
   ``max(RESIDUAL_FLOOR_PX, RESIDUAL_SIGMAS * 1.4826 * median)`` is rejected and the refinement repeated.
   If the refinement fails (no maximum near the start, no convergence) or moves kx, ky by more than
   ``MAX_REFINE_CHANGE`` the closed form is kept and the reason stated.
6. The distortion is expressed as OpenCV coefficients ``[k1, k2, p1, p2, k3]`` about the final camera
   (:func:`study.geometry.distortion.fit_coefficients`; ``p1, p2`` absorb the offset of the straightness
   centre from the principal point), for ``camera.yml``.

:func:`calibrate_images` runs the detectors (:mod:`study.world.photo`, :mod:`study.world.chessboard`) on a list
of images first; an image where nothing is found is a rejected view with the detector's reason.

Where the joint refinement of the intrinsics *with* the distortion lands (a ``distortion=`` option of
:func:`study.geometry.refine.refine`), it belongs in :func:`refine_views`: today the plumb-line map is fixed
and the refinement runs on the undistorted rectangles.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from study.errors import DegenerateGeometryError, FeatureError, InputError, StudyError
from study.geometry.board import TERMS, BoardCalibration, DistortionChoice, refine_board, select_distortion
from study.geometry.calibration import CalibrationResult, calibrate, check_model
from study.geometry.calibration import screen_views as screen_corners
from study.geometry.camera import Intrinsics, project_world, rectangle_corners
from study.geometry.distortion import (PlumbLineResult, as_coefficients, distort, estimate_plumbline, fit_coefficients,
                                       undistort)
from study.geometry.pose import rotation_from_parallels
from study.geometry.refine import RefinementResult, ViewEdges, refine
from study.geometry.uncertainty import t_quantile
from study.geometry.vanishing import Screen, VanishingPoint, quad_from_groups, screen_views, vanishing_point
from study.world.chessboard import Chessboard, find_chessboard, outer_border
from study.world.photo import RectangleDetection, detect_photo_rectangle, read_photo

#: Largest accepted factor between the refined and the closed-form kx, ky (else the closed form is kept).
MAX_REFINE_CHANGE = 1.5
#: Per-view residual test after the refinement: RMS above max(floor, sigmas x 1.4826 x median) rejects a view.
RESIDUAL_FLOOR_PX = 1.0
RESIDUAL_SIGMAS = 5.0
#: Aspect screen before the refinement: |b/a - median| above max(rel x median, sigmas x 1.4826 x MAD) rejects a
#: view (on OpenCV's photographs the views' b/a spread by 0.4 % with the closed-form camera).
ASPECT_REL = 0.03
ASPECT_SIGMAS = 6.0
DISTORTION_MODELS = ("none", "k1", "k1k2")
#: Distortion options of a chessboard (the joint fit on every corner, :mod:`study.geometry.board`): "auto"
#: chooses among :data:`study.geometry.board.TERMS` by the information criterion.
BOARD_DISTORTION_MODELS = ("auto",) + tuple(TERMS)
#: Candidates within this BIC of the chosen model are plausible: when their intrinsics differ from the chosen
#: ones by more than the 95 % interval, a warning says so (the answer depends on the lens model).
BIC_PLAUSIBLE = 10.0


# ---------------------------------------------------------------------------------------------- views
@dataclass
class LineView:
    """One photograph's two perpendicular groups of parallels (module doc).

    ``lines_x``: point sets (n_i, 2) on curves parallel to world X, ordered by increasing Y; ``lines_y``:
    parallel to Y, ordered by increasing X; pixels as measured (distorted). ``bad_lines``: indices into
    :attr:`all_lines` of curves found not straight (they do not enter the vanishing points nor the
    plumb-line, but are still fitted through their group's vanishing point); ``plumb_lines``: more curves of
    the same photograph that are straight in space (e.g. a chessboard's printed border): plumb-line only.
    For :func:`view_rotation` the points of each curve must run in the +X (+Y) direction.
    """

    name: str
    lines_x: list[np.ndarray]
    lines_y: list[np.ndarray]
    bad_lines: set = field(default_factory=set)
    plumb_lines: list = field(default_factory=list)

    @property
    def all_lines(self) -> list[np.ndarray]:
        return list(self.lines_x) + list(self.lines_y)

    @property
    def use_x(self) -> np.ndarray:
        return np.array([i not in self.bad_lines for i in range(len(self.lines_x))])

    @property
    def use_y(self) -> np.ndarray:
        nx = len(self.lines_x)
        return np.array([nx + i not in self.bad_lines for i in range(len(self.lines_y))])

    def copy(self) -> "LineView":
        return LineView(self.name, list(self.lines_x), list(self.lines_y), set(self.bad_lines), list(self.plumb_lines))


def rectangle_view(name: str, edge_points: Sequence[np.ndarray]) -> LineView:
    """A view from the edge points of the sides P1P2, P2P3, P3P4, P4P1 of a detected rectangle: X lines
    ``[P1P2, P4P3]``, Y lines ``[P2P3, P1P4]``, so that :func:`quad_from_groups` returns the detector's order."""
    e = [np.asarray(p, dtype=float) for p in edge_points]
    if len(e) != 4:
        raise InputError(f"{name}: expected the edge points of 4 sides, got {len(e)}")
    return LineView(name=name, lines_x=[e[0], e[2]], lines_y=[e[1], e[3]])


def chessboard_view(name: str, grid: np.ndarray, plumb_lines: Sequence[np.ndarray] = ()) -> LineView:
    """A view from chessboard corners ``grid`` (rows, cols, 2): rows are X lines, columns Y lines."""
    g = np.asarray(grid, dtype=float)
    if g.ndim != 3 or g.shape[2] != 2 or min(g.shape[:2]) < 2:
        raise InputError(f"{name}: expected a corner grid (rows, cols, 2), got shape {list(g.shape)}")
    return LineView(name=name, lines_x=[g[r] for r in range(g.shape[0])], lines_y=[g[:, c] for c in range(g.shape[1])],
                    plumb_lines=[np.asarray(p, dtype=float) for p in plumb_lines])


# ----------------------------------------------------------------------------------------- distortion
@dataclass
class Distortion:
    """A lens distortion map: OpenCV coefficients ``coeffs`` ``[k1, k2, p1, p2, k3]`` about the camera ``K``
    (``[kx, ky, u0, v0]``; for the plumb-line estimate ``[f, f, cx, cy]`` with its centre). ``source``:
    ``"none"``, ``"plumb-line"`` or ``"given"``."""

    K: np.ndarray
    coeffs: np.ndarray
    source: str = "given"

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        """Undistorted pixels of measured ones (:func:`study.geometry.distortion.undistort`)."""
        if not np.any(self.coeffs):
            return np.asarray(uv, dtype=float)
        return undistort(uv, self.K, self.coeffs)

    def distort(self, uv: np.ndarray) -> np.ndarray:
        """Measured pixels of undistorted ones."""
        if not np.any(self.coeffs):
            return np.asarray(uv, dtype=float)
        return distort(uv, self.K, self.coeffs)

    @classmethod
    def none(cls, image_size: tuple[int, int]) -> "Distortion":
        W, H = image_size
        return cls(K=np.array([float(max(W, H))] * 2 + [(W - 1) / 2, (H - 1) / 2]), coeffs=np.zeros(5), source="none")

    @classmethod
    def known(cls, K: object, coeffs: object) -> "Distortion":
        """Known OpenCV coefficients about the camera ``K`` they were calibrated with."""
        k = np.asarray(K, dtype=float).ravel()
        if k.shape != (4,) or not np.all(np.isfinite(k)) or not (k[0] > 0 and k[1] > 0):
            raise InputError(f"K: expected [kx, ky, u0, v0] with kx, ky > 0, got {k.tolist()}")
        return cls(K=k, coeffs=as_coefficients(coeffs), source="given")


# ------------------------------------------------------------------------------------- per-view geometry
@dataclass
class ViewGeometry:
    """A view after undistortion: rectangle corners P1..P4 (4, 2) of the outermost constrained lines, the
    two groups' vanishing points (lines constrained through them, undistorted pixels)."""

    name: str
    corners: np.ndarray
    vx: VanishingPoint
    vy: VanishingPoint


def view_geometry(view: LineView, dist: Distortion) -> ViewGeometry:
    """Undistort every point of ``view``, then its vanishing points and rectangle (:func:`quad_from_groups`)."""
    lx = [dist.undistort(p) for p in view.lines_x]
    ly = [dist.undistort(p) for p in view.lines_y]
    c, vx, vy = quad_from_groups(lx, ly, view.use_x, view.use_y)
    return ViewGeometry(name=view.name, corners=c, vx=vx, vy=vy)


def metric_aspect(corners: np.ndarray, K: Sequence[float]) -> np.ndarray:
    """``b / a`` of each view's rectangle P1..P4 (n, 4, 2) seen by camera K (from ``H ~ K [r1 a, r2 b, t]``)."""
    H = screen_corners(np.asarray(corners, dtype=float)).terms.homography  # exists also without vanishing points
    kx, ky, u0, v0 = K
    G = np.array([[1 / kx, 0, -u0 / kx], [0, 1 / ky, -v0 / ky], [0, 0, 1.0]]) @ H
    return np.linalg.norm(G[..., :, 1], axis=-1) / np.linalg.norm(G[..., :, 0], axis=-1)


def consistent_labels(corners: np.ndarray, K: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Relabel unmarked rectangles so that P1P2 is the longer metric side in every view (``b / a <= 1``), as
    the refinement's one shared aspect ratio requires; a cyclic shift keeps the signed area (the order of
    Fig. 1). Returns (corners (n, 4, 2), shifted (n,) bool)."""
    c = np.asarray(corners, dtype=float).copy()
    shift = metric_aspect(c, K) > 1.0
    c[shift] = c[shift][:, [1, 2, 3, 0]]
    return c, shift


def view_rotation(view: LineView, dist: Distortion, K: Sequence[float]) -> np.ndarray:
    """``R_cw = [n o a]`` of one view from all its lines, Sec. IV-A (27)-(29), after undistortion.

    Each line enters as the projections of its first and last points on its line constrained through the
    group's vanishing point, so the direction runs from the first to the last point (+X along the X lines,
    +Y along the Y lines)."""
    lx = [dist.undistort(p) for p in view.lines_x]
    ly = [dist.undistort(p) for p in view.lines_y]
    vx, vy = vanishing_point(lx, view.use_x, "lines_x"), vanishing_point(ly, view.use_y, "lines_y")

    def ends(pts: list[np.ndarray], lines: np.ndarray) -> np.ndarray:
        out = []
        for p, ln in zip(pts, lines):
            a, b = p[0], p[-1]
            out.append([a - (a @ ln[:2] - ln[2]) * ln[:2], b - (b @ ln[:2] - ln[2]) * ln[:2]])
        return np.array(out)

    return rotation_from_parallels(ends(lx, vx.lines), ends(ly, vy.lines), np.asarray(K, dtype=float))


# -------------------------------------------------------------------------------------- self-calibration
@dataclass
class RealCalibration:
    """Result of :func:`self_calibrate`.

    ``closed_form``: the closed form on the views that passed the orthogonality screen; ``refined``: the refinement (None when it was not
    run or failed: ``refine_note`` says why); ``K``: the final ``[kx, ky, u0, v0]``; ``distortion``: the map
    used (plumb-line, given or none) and ``coefficients``: OpenCV's ``[k1, k2, p1, p2, k3]`` about ``K``
    (``coefficient_fit_px``: the largest deviation of that form from the map at the measured points);
    ``geometry``: per view (None for a view that could not be built); ``used``: kept view indices;
    ``rejected``: ``(index, reason)``; ``dropped_lines``: ``(view, line index, reason)``; ``per_view_rms_px``:
    the refinement's corner reprojection RMS of each kept view; ``screen_residual_deg``: the leave-one-out
    orthogonality residual of every view; ``closed_form_rejected``: views the closed form could not use (a
    group of sides parallel in the image), which the refinement still uses.
    """

    names: list[str]
    image_size: tuple[int, int]
    model: int
    closed_form: CalibrationResult
    refined: RefinementResult | None
    refine_note: str
    K: np.ndarray
    distortion: Distortion
    coefficients: np.ndarray
    coefficient_fit_px: float
    geometry: list[ViewGeometry | None]
    used: list[int]
    rejected: list[tuple[int, str]]
    dropped_lines: list[tuple[int, int, str]]
    per_view_rms_px: dict[int, float]
    screen_residual_deg: np.ndarray
    plumb: PlumbLineResult | None = None
    closed_form_rejected: list[tuple[int, str]] = field(default_factory=list)
    board: BoardCalibration | None = None
    distortion_choice: DistortionChoice | None = None
    square_size: float | None = None
    warnings: list[str] = field(default_factory=list)
    refined_views: list[int] = field(default_factory=list)
    rms_on_edges: bool = False
    jackknife_stderr: dict[str, float] | None = None

    @property
    def intrinsics(self) -> Intrinsics:
        return Intrinsics(*(float(x) for x in self.K))

    @property
    def converged(self) -> bool:
        """Did a maximum-likelihood step (the chessboard's joint fit or the rectangles' refinement) run?"""
        return self.board is not None or self.refined is not None

    @property
    def stderr(self) -> dict[str, float | None] | None:
        """Standard errors of kx, ky, u0, v0 (None for a fixed one) and, for a chessboard, of every estimated
        distortion term; None without a maximum-likelihood step."""
        if self.board is not None:
            return dict(self.board.stderr)
        if self.refined is None:
            return None
        se = {k: self.refined.stderr[k] for k in ("kx", "ky", "u0", "v0")}
        if self.jackknife_stderr is not None:
            se = {k: max(v, self.jackknife_stderr[k]) for k, v in se.items()}
        return se

    @property
    def ci95(self) -> dict[str, tuple[float, float] | None] | None:
        """95 % intervals of the parameters of :attr:`stderr`."""
        if self.board is not None:
            return dict(self.board.ci95)
        if self.refined is None:
            return None
        if self.jackknife_stderr is not None:  # Student's t on the views' n - 1 degrees of freedom
            q = t_quantile(0.975, max(len(self.used) - 1, 1))
            se = self.stderr
            return {k: (float(v - q * se[k]), float(v + q * se[k])) for k, v in zip(("kx", "ky", "u0", "v0"), self.K)}
        return {k: tuple(float(x) for x in self.refined.ci95[k]) if k in self.refined.ci95 else None
                for k in ("kx", "ky", "u0", "v0")}

    @property
    def rms_px(self) -> float | None:
        """Reprojection RMS on the detected points (:attr:`rms_kind` says which points)."""
        if self.board is not None:
            return self.board.rms_px
        if self.refined is not None and self.rms_on_edges:
            v = np.array(list(self.per_view_rms_px.values()))
            return float(np.sqrt(np.mean(v ** 2)))  # views weighted alike
        return None if self.refined is None else float(self.refined.rms_reprojection_px)

    @property
    def rms_kind(self) -> str:
        if self.board is not None:
            return ("RMS of the 2-D distance between every detected chessboard corner and its reprojection "
                    "(OpenCV's calibrateCamera figure)")
        if self.rms_on_edges:
            return ("RMS distance of the detected edge points to the reprojected (distorted) sides of the rectangle "
                    "(per view; overall: the views' RMS)")
        return "RMS of the 2-D distance between the rectangle's 4 corners (its fitted sides' intersections) and their reprojection"

    def poses(self) -> list[dict]:
        """Per used view: ``index``, ``image``, ``R`` (3x3, ``x_c = R x_w + t``), ``t`` and ``rms_px``.

        Chessboard: the board frame of :class:`study.world.chessboard.Chessboard` (X along a row, Y along a
        column, origin at ``grid[0, 0]``), ``t`` in squares, or in the unit of :attr:`square_size` when it is
        given. Rectangle: the frame of Fig. 1 (origin at the centre), ``t`` in units of the half-side ``a``
        (the sheet's size is unknown: the pose up to scale; the aspect ``b / a`` with it)."""
        out = []
        if self.board is not None:
            s = 1.0 if self.square_size is None else float(self.square_size)
            for j, i in enumerate(self.used):
                out.append({"index": int(i), "image": self.names[i], "R": self.board.R[j].tolist(),
                            "t": (s * self.board.t[j]).tolist(), "rms_px": float(self.board.per_view_rms_px[j])})
        elif self.refined is not None:
            pos = {i: j for j, i in enumerate(self.refined_views)}
            for i in self.used:
                j = pos[i]
                out.append({"index": int(i), "image": self.names[i], "R": self.refined.R[j].tolist(),
                            "t": self.refined.t[j].tolist(), "rms_px": float(self.per_view_rms_px.get(i, float("nan")))})
        return out

    @property
    def rectangle_aspect(self) -> float | None:
        """The rectangle's ``b / a`` from the refinement (rectangle target), else None."""
        return None if self.refined is None or self.board is not None else float(self.refined.aspect)

    @property
    def t_unit(self) -> str:
        if self.board is not None:
            return "squares" if self.square_size is None else "square-size units"
        return "half-side a of the rectangle (up to scale)"


def _straightness(views: list[LineView], plumb: PlumbLineResult, owner: list[tuple[int, int]],
                  rejected: list[tuple[int, str]], dropped: list[tuple[int, int, str]]) -> None:
    """A curve the plumb-line fit found not straight is dropped from its view when its group keeps >= 3 lines
    (a chessboard row) or is an extra curve; otherwise the view is rejected (a sheet's side)."""
    for li, why in plumb.rejected_lines:
        i, j = owner[li]
        v = views[i]
        if j >= len(v.all_lines):
            dropped.append((i, j, why))
            continue
        left = int(v.use_x.sum()) if j < len(v.lines_x) else int(v.use_y.sum())
        if left - 1 >= 3:
            v.bad_lines.add(j)
            dropped.append((i, j, why))
        elif i not in {r[0] for r in rejected}:
            rejected.append((i, f"a side is not straight: {why} (bent sheet or false edge)"))


def _plumb_lines(views: list[LineView], skip: set[int]) -> tuple[list[np.ndarray], list[tuple[int, int]]]:
    lines, owner = [], []
    for i, v in enumerate(views):
        if i in skip:
            continue
        for j, p in enumerate(v.all_lines + list(v.plumb_lines)):
            if j not in v.bad_lines and len(p) >= 3:
                lines.append(p)
                owner.append((i, j))
    return lines, owner


def _aspect_screen(corners: np.ndarray, used: list[int], K: np.ndarray, rejected: list[tuple[int, str]]) -> list[int]:
    """Views whose rectangle's metric aspect ``b / a`` (with the closed-form camera) is not the others': the
    refinement assumes one rectangle in every view (another sheet, a board taken for the card, a covered
    corner). Rejected when ``|b/a - median| > max(ASPECT_REL * median, ASPECT_SIGMAS * 1.4826 * MAD)``;
    appends them to ``rejected``, returns the others."""
    if len(used) < 3:
        return used
    a = metric_aspect(corners[used], K)
    med = float(np.median(a))
    thr = max(ASPECT_REL * med, ASPECT_SIGMAS * 1.4826 * float(np.median(np.abs(a - med))))
    bad = [i for i, x in zip(used, a) if abs(x - med) > thr]
    for i, x in zip(used, a):
        if i in bad:
            rejected.append((i, f"its rectangle's aspect b/a = {x:.3f}, the views' median {med:.3f} (+- {thr:.3f}): "
                                "not the same rectangle (another sheet or face, or a covered corner)"))
    return [i for i in used if i not in bad]


def per_view_rms(corners: np.ndarray, ref: RefinementResult) -> np.ndarray:
    """RMS (px) of each view's corner reprojection residuals at the refined camera and poses."""
    X = rectangle_corners(1.0, ref.aspect)
    uv = project_world(X, ref.R, ref.t, ref.intrinsics)
    return np.sqrt(np.mean(np.sum((uv - corners[ref.views_used]) ** 2, -1), -1))


def refine_views(corners: np.ndarray, initial: CalibrationResult | np.ndarray, model: int,
                 joint: "_Joint | None" = None, keep: Sequence[int] = ()) -> RefinementResult:
    """The maximum-likelihood refinement of the rectangles, Sec. III's closed form as the start: on the
    undistorted corners with the distortion fixed, or with ``joint`` the lens terms estimated jointly with the
    intrinsics and poses from the measured corners and every edge point (their distances to the imaged,
    distorted sides; :func:`study.geometry.refine.refine` with ``edge_points``), the plumb-line map as the
    start of the measured corners. ``keep``: the views' indices (for ``joint``)."""
    if joint is None:
        return refine(corners, initial, model=model, max_change=MAX_REFINE_CHANGE)
    obs = np.array([joint.dist.distort(c) for c in corners])
    return refine(obs, initial, model=model, distortion=joint.terms, edge_points=[joint.edges[i] for i in keep],
                  max_change=MAX_REFINE_CHANGE, reject_outliers=False)


@dataclass
class _Joint:
    """The rectangle's joint fit: the start map ``dist``, the terms estimated and per view its sides' edge points
    in the corners' labelling (:class:`study.geometry.refine.ViewEdges`)."""

    dist: Distortion
    terms: str
    edges: dict


def edge_rms(ref: RefinementResult, edges: Sequence[ViewEdges]) -> np.ndarray:
    """Per refined view, the RMS distance (px) of its edge points to the imaged (distorted) sides of the refined
    rectangle: the reprojection error of what was measured (``edges`` in the order of ``ref.views_used``)."""
    X = rectangle_corners(1.0, ref.aspect)
    k = ref.intrinsics.array
    s = np.linspace(-0.1, 1.1, 481)
    out = []
    for j, e in enumerate(edges):
        r2, cnt = 0.0, 0
        for side, pts in enumerate(e.sides):
            if pts is None or len(pts) == 0:
                continue
            a, b = X[side], X[(side + 1) % 4]
            W = a[None] + s[:, None] * (b - a)[None]
            uv = project_world(W, ref.R[j], ref.t[j], ref.intrinsics)
            if np.any(ref.distortion):
                uv = distort(uv, k, ref.distortion)
            d2 = np.sum((pts[:, None, :] - uv[None]) ** 2, -1)
            n = np.clip(np.argmin(d2, axis=1), 1, len(s) - 2)
            t = uv[n + 1] - uv[n - 1]
            t /= np.linalg.norm(t, axis=1, keepdims=True)
            q = pts - uv[n]
            r2 += float(np.sum((q[:, 0] * t[:, 1] - q[:, 1] * t[:, 0]) ** 2))
            cnt += len(pts)
        out.append(np.sqrt(r2 / max(cnt, 1)))
    return np.array(out)


def _consistency_warnings(rejected: list[tuple[int, str]]) -> list[str]:
    """A sentence when views were left out because their rectangle is not the others' (aspect) or does not fit
    them (residual): the detector may have taken another outline (a printed board's squares) for the sheet."""
    asp = [i for i, r in rejected if "not the same rectangle" in r]
    res = [i for i, r in rejected if "disagrees with the rest" in r]
    if not asp and not res:
        return []
    parts = ([f"{len(asp)} with another aspect b/a"] if asp else []) + ([f"{len(res)} with a poor fit"] if res else [])
    return [f"the views do not all show the same rectangle ({', '.join(parts)}; see rejected_views): check the "
            "overlays that the sheet's outline, not a printed pattern on it, was found"]


#: Said with every rectangle calibration's principal point (issue 17): its intervals are known to be too narrow.
RECTANGLE_PP_NOTE = ("u0, v0 of a rectangle target: their intervals cover the edge points' noise and the views' "
                     "disagreement, not the errors every view shares (a sheet whose outline is not an exact "
                     "rectangle, the lens model); on real photographs they were found too narrow (v0 outside its "
                     "95 % interval of OpenCV's chessboard calibration of the same camera: results/tables/"
                     "real_calibration.csv, card): read them as lower bounds, or calibrate with a chessboard")
#: Jackknife standard errors above this multiple of the first-order ones are reported with a warning.
JACKKNIFE_RATIO = 2.0


def _jackknife(corners: np.ndarray, cal: CalibrationResult, model: int, joint: _Joint, used: list[int],
               ref: RefinementResult) -> tuple[dict[str, float] | None, list[str]]:
    """Jackknife standard errors of kx, ky, u0, v0 over the views (each view left out once, the joint fit
    repeated): what the views' disagreement says, beside the first-order error bars of the edge noise. A sheet's
    systematic errors (not flat, rounded corners, an edge found on the print) vary from view to view, so they
    show here and not in the first-order bars; when the jackknife exceeds them :data:`JACKKNIFE_RATIO` times a
    warning says so (the reported error bars are the larger of the two)."""
    n = len(used)
    if n < 5:
        return None, []
    th = []
    for k in range(n):
        keep = used[:k] + used[k + 1:]
        try:
            th.append(refine_views(corners[keep], cal, model, joint, keep).intrinsics.array)
        except StudyError:
            return None, ["the jackknife over views failed (a view left out makes the fit fail): the error bars are "
                          "first-order only and do not show the views' disagreement"]
    th = np.array(th)
    se = np.sqrt((n - 1) / n * np.sum((th - th.mean(0)) ** 2, 0))
    names = ("kx", "ky", "u0", "v0")
    jk = dict(zip(names, (float(x) for x in se)))
    ratio = max(jk[k] / max(ref.stderr[k], 1e-12) for k in names if ref.stderr.get(k))
    warns = []
    if ratio > JACKKNIFE_RATIO:
        warns.append(f"the views disagree more than the edge points' noise explains (jackknife over views up to "
                     f"{ratio:.1f} x the first-order error bars: kx +- {1.96 * jk['kx']:.1f}, u0 +- {1.96 * jk['u0']:.1f}, "
                     f"v0 +- {1.96 * jk['v0']:.1f} px): systematic errors of the sheet (not flat, rounded corners, "
                     "edges of the print) dominate; the error bars given are the jackknife's and may still be too small")
    return jk, warns


def _refine_with_residual_test(corners: np.ndarray, cal: CalibrationResult, model: int, used: list[int],
                               rejected: list[tuple[int, str]], pp, joint: _Joint | None = None
                               ) -> tuple[RefinementResult | None, str, dict[int, float]]:
    """Refinement of the kept views with the per-view residual test (module doc, step 5); appends the views the
    test rejects to ``rejected``. Returns (refinement or None, why it is None, {view: RMS px}): the corners'
    RMS, or with ``joint`` the edge points' (:func:`edge_rms`)."""
    keep = list(used)
    need = {1: 2, 3: 4, 4: 5}[model]
    what = "edge-point" if joint is not None else "corner"
    for rnd in range(4):
        try:
            ref = refine_views(corners[keep], cal, model, joint, keep)
        except StudyError as exc:
            return None, f"refinement failed ({exc}); the closed form is reported", {}
        idx = [keep[j] for j in ref.views_used]
        per = edge_rms(ref, [joint.edges[i] for i in idx]) if joint is not None else per_view_rms(corners[keep], ref)
        rms = dict(zip(idx, per.tolist()))
        thr = max(RESIDUAL_FLOOR_PX, RESIDUAL_SIGMAS * 1.4826 * float(np.median(list(rms.values()))))
        bad = [i for i, r in rms.items() if r > thr]
        if not bad or rnd == 3 or len(keep) - len(bad) < need:
            return ref, "", rms
        for i in bad:
            rejected.append((i, f"{what} reprojection RMS {rms[i]:.2f} px after the refinement > {thr:.2f} px "
                                f"({RESIDUAL_SIGMAS:g} x the views' robust spread): the view disagrees with the rest"))
        keep = [i for i in keep if i not in bad]
        try:
            cal = calibrate(corners[keep], model, principal_point=pp)
        except StudyError as exc:
            return None, f"the closed form failed after the residual test ({exc}); the first closed form is reported", {}
    raise AssertionError("unreachable")


def self_calibrate(views: Sequence[LineView], image_size: tuple[int, int], *, model: int = 4,
                   distortion: str | Distortion = "k1k2", principal_point: Sequence[float] | None = None,
                   refine: bool = True, screen: bool = True, excluded: Sequence[tuple[int, str]] = (),
                   boards: Sequence[np.ndarray | None] | None = None, square_size: float | None = None
                   ) -> RealCalibration:
    """Intrinsics (and radial distortion) from views of two perpendicular groups of parallels (module doc).

    Parameters
    ----------
    views : sequence of LineView
        One per photograph, pixels as measured.
    image_size : (W, H)
        The photographs' size (the plumb-line's start centre; model 1's default principal point).
    model : {1, 3, 4}
        The closed form of Sec. III (and the refinement's parameters).
    distortion : {"none", "k1", "k1k2"}, one of BOARD_DISTORTION_MODELS with ``boards``, or Distortion
        Estimate no distortion, k1, or k1 and k2 (plumb-line, module doc), or use a known map. With
        ``boards`` the terms are estimated jointly with the intrinsics and poses on every corner (the
        plumb-line estimate as the start); ``"auto"`` chooses the model by the information criterion.
    principal_point : (2,), optional
        Model 1's known principal point (default: the image centre).
    refine : bool
        Run the maximum-likelihood refinement with the per-view residual test.
    screen : bool
        Run the leave-one-out screen of the closed form.
    excluded : sequence of (index, reason)
        Views left out from the start (e.g. no feature found), reported with the rejected ones.
    boards : sequence of (rows, cols, 2) arrays or None, optional
        Per view the detected chessboard corners (the points of ``views``' lines): the refinement is then the
        joint maximum-likelihood fit on every corner with the board's square grid known
        (:func:`study.geometry.board.refine_board`), the closed form of the paper its start.
    square_size : float, optional
        The board's square size: the poses' ``t`` in its unit (default: squares).

    Returns
    -------
    RealCalibration

    Raises
    ------
    InputError
        Malformed options.
    DegenerateGeometryError
        Too few views left for the model, or geometry the closed form cannot use.
    """
    model = check_model(model)
    if not views:
        raise InputError("views: none given")
    W, H = image_size
    allowed = BOARD_DISTORTION_MODELS if boards is not None else DISTORTION_MODELS
    if isinstance(distortion, str) and distortion not in allowed:
        raise InputError(f"distortion: expected one of {', '.join(allowed)}, got {distortion!r}")
    if boards is not None and len(boards) != len(views):
        raise InputError(f"boards: expected one per view ({len(views)}), got {len(boards)}")
    if square_size is not None and not (np.isfinite(square_size) and square_size > 0):
        raise InputError(f"square_size: expected a positive number, got {square_size!r}")
    pp = None
    if model == 1:
        pp = ((W - 1) / 2.0, (H - 1) / 2.0) if principal_point is None else tuple(float(x) for x in principal_point)
    views = [v.copy() for v in views]
    rejected: list[tuple[int, str]] = [(int(i), str(r)) for i, r in excluded]
    dropped: list[tuple[int, int, str]] = []
    plumb = None
    if refine and boards is not None:
        return _board_self_calibrate(views, boards, (W, H), model, distortion, pp, rejected, dropped, square_size)
    if isinstance(distortion, Distortion):
        dist = distortion
    elif distortion == "none":
        dist = Distortion.none(image_size)
    else:
        lines, owner = _plumb_lines(views, {r[0] for r in rejected})
        if len(lines) < 2:
            raise DegenerateGeometryError("views: fewer than two straight curves for the plumb-line estimate")
        plumb = estimate_plumbline(lines, ((W - 1) / 2, (H - 1) / 2), float(max(W, H)),
                                   n_coeffs=1 if distortion == "k1" else 2, fit_centre=True)
        _straightness(views, plumb, owner, rejected, dropped)
        dist = Distortion(K=plumb.camera, coeffs=plumb.coefficients, source="plumb-line")
    geometry: list[ViewGeometry | None] = []
    for i, v in enumerate(views):
        if i in {r[0] for r in rejected}:
            geometry.append(None)
            continue
        try:
            geometry.append(view_geometry(v, dist))
        except StudyError as exc:
            geometry.append(None)
            rejected.append((i, f"no vanishing points ({exc})"))
    corners = np.array([g.corners if g is not None else np.zeros((4, 2)) for g in geometry])
    vx = np.array([g.vx.v if g is not None else [0.0, 0.0, 1.0] for g in geometry])
    vy = np.array([g.vy.v if g is not None else [0.0, 0.0, 1.0] for g in geometry])
    if screen:
        scr = screen_views(corners, vx, vy, model, principal_point=pp, excluded=rejected)
    else:
        scr = Screen(used=[i for i in range(len(views)) if i not in {r[0] for r in rejected}], rejected=list(rejected),
                     residual_deg=np.full(len(views), np.nan))
    rejected = list(scr.rejected)
    used = list(scr.used)
    need = {1: 1, 3: 3, 4: 4}[model]
    if len(used) < need:
        why = "; ".join(f"{views[i].name}: {r}" for i, r in rejected[:3])
        raise DegenerateGeometryError(f"only {len(used)} of {len(views)} views usable, model {model} needs at least "
                                      f"{need}" + (f" ({why}{' ...' if len(rejected) > 3 else ''})" if why else ""))
    cal = calibrate(corners[used], model, principal_point=pp)
    cf_rejected = [(used[j], r) for j, r in cal.rejected_views]
    cf_used = [used[j] for j in cal.views_used]
    screened = list(used)
    corners_c = corners.copy()
    corners_c[screened], shifted = consistent_labels(corners[screened], cal.array)
    ref, note, rms = None, "not run (refine=False)", {}
    joint = None
    if refine and dist.source == "plumb-line" and all(len(views[i].lines_x) == 2 and len(views[i].lines_y) == 2
                                                      and not views[i].bad_lines for i in screened):
        # rectangles: the lens terms with the intrinsics and poses, on every edge point (module doc, step 5)
        edges = {}
        for i, sh in zip(screened, shifted):
            v = views[i]
            e = [v.lines_x[0], v.lines_y[0], v.lines_x[1], v.lines_y[1]]  # P1P2, P2P3, P3P4, P4P1
            edges[i] = ViewEdges(sides=e[1:] + e[:1] if sh else e)
        joint = _Joint(dist=dist, terms=distortion, edges=edges)
    if refine:
        screened = _aspect_screen(corners_c, screened, cal.array, rejected)
        # every screened view, also those the closed form could not use (a group of sides parallel in the
        # image): the likelihood needs no vanishing point
        ref, note, rms = _refine_with_residual_test(corners_c, cal, model, screened, rejected, pp, joint)
    if ref is not None:
        used = [i for i in screened if i in rms]
        gone = {r[0] for r in rejected}
        rejected += [(i, dict(cf_rejected).get(i, "no valid homography (degenerate quadrilateral)"))
                     for i in screened if i not in rms and i not in gone]
        K = ref.intrinsics.array
    else:
        used = [i for i in cf_used if i in screened]
        if len(used) < len(cf_used):  # the aspect screen left views out: the closed form without them
            try:
                cal = calibrate(corners[used], model, principal_point=pp)
                used = [used[j] for j in cal.views_used]
            except StudyError:
                used = cf_used
        rejected += cf_rejected
        K = cal.array
    jk, jk_warn = None, []
    if dist.source == "none":
        coeffs, fit_px = np.zeros(5), 0.0
    elif joint is not None and ref is not None:
        coeffs, fit_px = ref.distortion.copy(), 0.0
        dist = Distortion(K=np.asarray(K, dtype=float).copy(), coeffs=coeffs.copy(), source="joint")
        jk, jk_warn = _jackknife(corners_c, cal, model, joint, used, ref)
        if model != 1:
            jk_warn = jk_warn + [RECTANGLE_PP_NOTE]
    else:
        pts = np.concatenate([p for i in used for p in views[i].all_lines])
        terms = "k1p1p2" if isinstance(distortion, str) and distortion == "k1" else "k1k2p1p2"
        coeffs, fit_px = fit_coefficients(pts[::max(1, len(pts) // 4000)], dist.K, dist.coeffs, K, terms)
    return RealCalibration(names=[v.name for v in views], image_size=(int(W), int(H)), model=model, closed_form=cal,
                           refined=ref, refine_note=note, K=np.asarray(K, dtype=float), distortion=dist,
                           coefficients=coeffs, coefficient_fit_px=fit_px, geometry=geometry, used=used,
                           rejected=sorted(rejected), dropped_lines=dropped, per_view_rms_px=rms,
                           screen_residual_deg=scr.residual_deg, plumb=plumb, closed_form_rejected=cf_rejected,
                           refined_views=list(rms), rms_on_edges=joint is not None and ref is not None,
                           jackknife_stderr=jk, warnings=_consistency_warnings(rejected) + jk_warn)


def _board_start(views: list[LineView], used: list[int], dist: Distortion, K: np.ndarray) -> np.ndarray:
    """The distortion map ``dist`` as OpenCV coefficients about ``K`` (the joint fit's start)."""
    if dist.source == "none" or not np.any(dist.coeffs):
        return np.zeros(5)
    pts = np.concatenate([p for i in used for p in views[i].all_lines])
    return fit_coefficients(pts[::max(1, len(pts) // 4000)], dist.K, dist.coeffs, K, "k1k2p1p2")[0]


def _board_warnings(choice: DistortionChoice | None, fit: BoardCalibration) -> list[str]:
    """Weakly determined parameters and a lens model the answer depends on (beyond its 95 % interval)."""
    warns = []
    k = fit.intrinsics.array
    for name, v in zip(("kx", "ky"), k[:2]):
        se = fit.stderr.get(name)
        if se is not None and 1.96 * se > 0.05 * v:
            warns.append(f"{name} is weakly determined: +- {100 * 1.96 * se / v:.1f} % (95 %); the views need more "
                         "tilt and variety")
    for name in ("u0", "v0"):
        se = fit.stderr.get(name)
        if se is not None and 1.96 * se > 0.05 * max(k[2], k[3]):
            warns.append(f"{name} is weakly determined: +- {1.96 * se:.1f} px (95 %)")
    if choice is not None:
        near = [c for c, f in choice.fits.items() if isinstance(f, BoardCalibration) and c != fit.terms
                and f.bic - fit.bic < BIC_PLAUSIBLE]
        for c in near:
            o = choice.fits[c].intrinsics.array
            bad = [f"{nm} {o[j]:.1f} against {k[j]:.1f}" for j, nm in enumerate(("kx", "ky", "u0", "v0"))
                   if fit.stderr.get(nm) and abs(o[j] - k[j]) > 1.96 * fit.stderr[nm]]
            if bad:
                warns.append(f"the intrinsics depend on the lens model beyond their 95 % intervals: distortion model "
                             f"{c} (almost as likely, BIC {choice.fits[c].bic - fit.bic:+.1f}) gives " + ", ".join(bad)
                             + "; the error bars do not include this model uncertainty")
    return warns


def _outer_line(view: LineView, j: int) -> bool:
    """Is line ``j`` of :attr:`LineView.all_lines` the first or last of its group?"""
    nx, ny = len(view.lines_x), len(view.lines_y)
    return j in (0, nx - 1, nx, nx + ny - 1)


def _board_self_calibrate(views, boards, image_size, model, distortion, pp, rejected, dropped, square_size
                          ) -> RealCalibration:
    """:func:`self_calibrate` with ``boards``: the plumb-line ``k1`` (centre at the image centre: only the
    start), the closed form (12)-(21) on each board's four outer corners after undistortion, then the joint fit
    (:func:`_board_calibration`). Every view with a board enters the closed form; the joint fit's residual test
    rejects the views that disagree."""
    W, H = image_size
    skip = {r[0] for r in rejected}
    plumb = None
    if isinstance(distortion, Distortion):
        dist = distortion
    elif distortion == "none":
        dist = Distortion.none(image_size)
    else:
        lines, owner = _plumb_lines(views, skip)
        if len(lines) < 2:
            raise DegenerateGeometryError("views: fewer than two straight curves for the plumb-line estimate")
        # the start needs no more than each board's outer rows and columns (the most curved, the longest)
        outer = [j for j, (i, li) in enumerate(owner) if _outer_line(views[i], li)]
        if len(outer) >= 2:
            lines, owner = [lines[j] for j in outer], [owner[j] for j in outer]
        plumb = estimate_plumbline(lines, ((W - 1) / 2, (H - 1) / 2), float(max(W, H)), n_coeffs=1, fit_centre=False,
                                   reject=False)
        _straightness(views, plumb, owner, rejected, dropped)
        dist = Distortion(K=plumb.camera, coeffs=plumb.coefficients, source="plumb-line")
    skip = {r[0] for r in rejected}
    ok = [i for i in range(len(views)) if i not in skip and boards[i] is not None]
    need = {1: 1, 3: 3, 4: 4}[model]
    if len(ok) < need:
        why = "; ".join(f"{views[i].name}: {r}" for i, r in rejected[:3])
        raise DegenerateGeometryError(f"only {len(ok)} of {len(views)} views usable, model {model} needs at least "
                                      f"{need}" + (f" ({why}{' ...' if len(rejected) > 3 else ''})" if why else ""))
    # P1..P4 of the outermost row and column lines (the order quad_from_groups gives a chessboard view)
    corners = np.zeros((len(views), 4, 2))
    g = np.array([np.asarray(boards[i], dtype=float) for i in ok])
    corners[ok] = dist.undistort(np.stack([g[:, 0, -1], g[:, 0, 0], g[:, -1, 0], g[:, -1, -1]], 1))  # all at once
    cal = calibrate(corners[ok], model, principal_point=pp)
    cf_used = [ok[j] for j in cal.views_used]
    cf_rejected = [(ok[j], r) for j, r in cal.rejected_views]
    scr = Screen(used=list(ok), rejected=list(rejected), residual_deg=np.full(len(views), np.nan))
    return _board_calibration(views, boards, image_size, model, cal, cf_used, ok, rejected, dropped, dist, distortion,
                              plumb, scr, [None] * len(views), cf_rejected, square_size, pp)


def _board_calibration(views, boards, image_size, model, cal, cf_used, screened, rejected, dropped, dist, distortion,
                       plumb, scr, geometry, cf_rejected, square_size, pp) -> RealCalibration:
    """The chessboard's joint maximum-likelihood fit (:func:`self_calibrate` with ``boards``), with the per-view
    residual test of the module doc (step 5); the closed form is kept, with the reason, if the fit fails."""
    W, H = image_size
    rejected = list(rejected)
    keep = [i for i in screened if boards[i] is not None]
    K0 = cal.array.copy()
    if model == 1:
        K0[2:] = pp
    d0 = _board_start(views, keep, dist, K0)
    grid_shape = np.shape(boards[keep[0]])[:2]
    X = np.mgrid[0:grid_shape[1], 0:grid_shape[0]].T.reshape(-1, 2).astype(float)
    need = {1: 2, 3: 3, 4: 4}[model]
    choice, fit, note = None, None, ""
    for rnd in range(4):
        x = np.array([np.asarray(boards[i], dtype=float).reshape(-1, 2) for i in keep])
        try:
            if isinstance(distortion, Distortion):
                fit = refine_board(x, X, K0, model, terms="none", distortion=d0)
            elif distortion == "auto":
                choice = select_distortion(x, X, K0, model, distortion=d0)
                fit = choice.chosen
            else:
                fit = refine_board(x, X, K0, model, terms=distortion, distortion=d0)
        except StudyError as exc:
            fit, note = None, f"the joint fit failed ({exc}); the closed form is reported"
            break
        rms = fit.per_view_rms_px
        thr = max(RESIDUAL_FLOOR_PX, RESIDUAL_SIGMAS * 1.4826 * float(np.median(rms)))
        bad = [keep[j] for j in np.flatnonzero(rms > thr)]
        if not bad or rnd == 3 or len(keep) - len(bad) < need:
            break
        for j in np.flatnonzero(rms > thr):
            rejected.append((keep[j], f"corner reprojection RMS {rms[j]:.2f} px after the joint fit > {thr:.2f} px "
                                      f"({RESIDUAL_SIGMAS:g} x the views' robust spread): the view disagrees with the rest"))
        keep = [i for i in keep if i not in bad]
        K0 = fit.intrinsics.array
        d0 = fit.distortion
    if fit is None:
        used = [i for i in cf_used if i in screened]
        rejected += [r for r in cf_rejected if r[0] not in {q[0] for q in rejected}]
        coeffs = _board_start(views, used, dist, cal.array) if dist.source != "none" else np.zeros(5)
        return RealCalibration(names=[v.name for v in views], image_size=(int(W), int(H)), model=model, closed_form=cal,
                               refined=None, refine_note=note, K=cal.array.copy(), distortion=dist, coefficients=coeffs,
                               coefficient_fit_px=0.0, geometry=geometry, used=used, rejected=sorted(rejected),
                               dropped_lines=dropped, per_view_rms_px={}, screen_residual_deg=scr.residual_deg,
                               plumb=plumb, closed_form_rejected=cf_rejected, square_size=square_size)
    return RealCalibration(names=[v.name for v in views], image_size=(int(W), int(H)), model=model, closed_form=cal,
                           refined=None, refine_note="", K=fit.intrinsics.array.copy(),
                           distortion=Distortion(K=fit.intrinsics.array.copy(), coeffs=fit.distortion.copy(),
                                                 source=dist.source),
                           coefficients=fit.distortion.copy(), coefficient_fit_px=0.0, geometry=geometry, used=keep,
                           rejected=sorted(rejected), dropped_lines=dropped,
                           per_view_rms_px={i: float(r) for i, r in zip(keep, fit.per_view_rms_px)},
                           screen_residual_deg=scr.residual_deg, plumb=plumb, closed_form_rejected=cf_rejected,
                           board=fit, distortion_choice=choice, square_size=square_size,
                           warnings=_board_warnings(choice, fit))


# ------------------------------------------------------------------------------------------ from images
@dataclass
class ImageFeatures:
    """What the detectors found in one photograph: ``rectangle`` (the sheet, :class:`RectangleDetection`) or
    ``board`` (:class:`Chessboard`) and its printed ``border``; ``error``: why nothing was found."""

    name: str
    rectangle: RectangleDetection | None = None
    board: Chessboard | None = None
    border: RectangleDetection | None = None
    error: str = ""

    def view(self) -> LineView | None:
        """The view of the found feature (None when nothing was found)."""
        if self.rectangle is not None:
            return rectangle_view(self.name, self.rectangle.edge_points)
        if self.board is not None:
            extra = self.border.edge_points if self.border is not None else []
            return chessboard_view(self.name, self.board.grid, extra)
        return None


def detect_features(image: np.ndarray, name: str, target: str = "rectangle", *, pattern: tuple[int, int] = (9, 6),
                    polarity: str = "bright", color: Sequence[float] | None = None, border: bool = True) -> ImageFeatures:
    """Run the detector of ``target`` on one image; a detector failure is returned as ``error``, not raised."""
    if target not in ("rectangle", "chessboard"):
        raise InputError(f"target: expected 'rectangle' or 'chessboard', got {target!r}")
    try:
        if target == "rectangle":
            return ImageFeatures(name, rectangle=detect_photo_rectangle(image, polarity=polarity, color=color, name=name))
        board = find_chessboard(image, pattern, name=name)
    except FeatureError as exc:  # the detectors name the image; the result says which image it is already
        msg = str(exc)
        return ImageFeatures(name, error=msg[len(name) + 2:] if msg.startswith(name + ": ") else msg)
    brd = None
    if border:
        try:
            brd = outer_border(image, board, name=name)
        except FeatureError:
            brd = None  # the border only adds straight edges for the plumb-line
    return ImageFeatures(name, board=board, border=brd)


def features_to_views(features: Sequence[ImageFeatures]) -> tuple[list[LineView], list[tuple[int, str]]]:
    """One view per image (an empty placeholder where nothing was found) and ``(index, reason)`` of those
    placeholders, for :func:`self_calibrate`'s ``excluded``: view indices stay image indices."""
    views, excluded = [], []
    for i, f in enumerate(features):
        v = f.view()
        if v is None:
            excluded.append((i, f.error or "nothing found"))
            v = LineView(f.name, [], [])
        views.append(v)
    return views, excluded


@dataclass
class ImageCalibration:
    """:func:`calibrate_images`: the features of every image and the calibration."""

    features: list[ImageFeatures]
    calibration: RealCalibration


def calibrate_images(images: Sequence[np.ndarray | str | os.PathLike], names: Sequence[str] | None = None,
                     target: str = "rectangle", *,
                     pattern: tuple[int, int] = (9, 6), model: int = 4, distortion: str | Distortion | None = None,
                     principal_point: Sequence[float] | None = None, refine: bool = True, polarity: str = "bright",
                     color: Sequence[float] | None = None, square_size: float | None = None, border: bool = False,
                     progress: Callable[[str], None] | None = None) -> ImageCalibration:
    """Intrinsics and distortion from photographs of a rectangle or a chessboard (module doc): ``study
    calibrate-images``.

    An image where the detector finds nothing is a rejected view with the detector's reason; too few views left
    raise :class:`DegenerateGeometryError` naming the images and the reasons.

    Parameters
    ----------
    images : sequence of arrays or paths
        Photographs of one camera, all of one size: (H, W) grey or (H, W, 3) RGB arrays, or image files.
    names : sequence of str, optional
        Names of the images in the result and in messages (default: the files' names, or ``image_0``, ...).
    target : {"rectangle", "chessboard"}
        A sheet's (board's, box face's) four straight edges, or a chessboard's rows and columns.
    pattern : (cols, rows)
        The chessboard's inner corners.
    model : {1, 3, 4}
        The intrinsics model of :func:`study.geometry.calibration.calibrate`.
    distortion : {"auto", "none", "k1", "k1k2"} or Distortion, optional
        The lens model: default ``"auto"`` for a chessboard (the model chosen by the information criterion in the
        joint fit on every corner), ``"k1k2"`` for a rectangle (estimated with the intrinsics from the edges'
        straightness), or a known one (:meth:`Distortion.known`, e.g. from
        :func:`study.world.camera_file.read_camera_yml`).
    principal_point : (u0, v0), optional
        Model 1's known principal point (default: the image centre).
    refine : bool
        Run the maximum-likelihood refinement (the standard errors come from it).
    polarity : {"bright", "dark"}
        Rectangle target: brighter or darker than its surroundings.
    color : (r, g, b) in 0..255, optional
        Rectangle target: its colour.
    square_size : float, optional
        The chessboard's square, the unit of the poses' t (default: squares).
    border : bool
        Also locate the board's printed border (more straight edges for the plumb-line start; the joint fit does
        not need it).
    progress : callable, optional
        Called with one line per image.

    Returns
    -------
    ImageCalibration
        ``features`` per image and ``calibration`` (:class:`RealCalibration`: ``K``, ``coefficients`` (OpenCV's
        k1, k2, p1, p2, k3), ``refined`` with its ``stderr``, ``used``, ``rejected``, ``names``).

    References
    ----------
    Xu, Li, Shen, Tan (2006), Sec. III on real photographs; the plumb-line distortion, the screen of the views and
    the refinement are this package's additions.

    Examples
    --------
    >>> import glob, os, mvtbdata
    >>> from study import calibrate_images
    >>> photos = sorted(glob.glob(os.path.join(os.path.dirname(mvtbdata.__file__), "images", "calibration",
    ...                                        "left0[1-6].jpg")))
    >>> cal = calibrate_images(photos, target="chessboard", model=1).calibration
    >>> [cal.names[i] for i in cal.used][:2], bool(500 < cal.K[0] < 600)
    (['left01.jpg', 'left02.jpg'], True)
    """
    if names is None:
        names = [os.path.basename(os.fspath(im)) if isinstance(im, (str, os.PathLike)) else f"image_{k}"
                 for k, im in enumerate(images)]
    images = [read_photo(os.fspath(im)) if isinstance(im, (str, os.PathLike)) else im for im in images]
    if len(images) != len(names) or not images:
        raise InputError("images: expected one name per image and at least one image")
    sizes = {(int(np.shape(im)[1]), int(np.shape(im)[0])) for im in images}
    if len(sizes) != 1:
        raise InputError(f"images: all photographs must have the same size, got {sorted(sizes)}")
    size = sizes.pop()
    feats = []
    for k, (im, nm) in enumerate(zip(images, names)):
        f = detect_features(im, nm, target, pattern=pattern, polarity=polarity, color=color, border=border)
        feats.append(f)
        if progress is not None:
            what = ("no feature: " + f.error) if f.error else (
                f"rectangle, {sum(len(s.points) for s in f.rectangle.sides)} edge points" if f.rectangle is not None
                else f"chessboard {pattern[0]}x{pattern[1]}" + (", border" if f.border is not None else ""))
            progress(f"[{k + 1}/{len(images)}] {nm}: {what}")
    views, excluded = features_to_views(feats)
    if progress is not None:
        progress(f"calibrating from {len(images) - len(excluded)} views")
    if distortion is None:
        distortion = "auto" if target == "chessboard" else "k1k2"
    boards = [f.board.grid if f.board is not None else None for f in feats] if target == "chessboard" else None
    try:
        cal = self_calibrate(views, size, model=model, distortion=distortion, principal_point=principal_point,
                             refine=refine, excluded=excluded, boards=boards, square_size=square_size)
    except StudyError as exc:  # a refused run: what the detectors saw goes with the reason (overlays)
        exc.features = feats
        raise
    return ImageCalibration(features=feats, calibration=cal)
