"""Declarative, seeded scene specs (``scenes/*.toml``) turned into scenes with exact ground truth.

Every random draw comes from ``numpy.random.default_rng(seed)`` with the seed written in the spec, so a
spec names one scene exactly. Poses follow eq. (2): ``x_c = R x_w + t``; rectangles lie in the world plane
z = 0 with corners P1..P4 of Fig. 1 (:func:`study.camera.rectangle_corners`).

Kinds of spec (the ``kind`` key):

``calibration_sequence``
    one rectangle seen from ``views.count`` sampled camera poses (Sec. III); see
    :func:`sample_rectangle_views` for the pose distribution and the parallelism check (18).
``rig``
    two (or more) fixed cameras (the paper's C1 and C2 by default) and rectangles / boxes placed in front
    of them: fixed ones from the spec and ``placements.count`` sampled rectangle poses seen by every camera
    (Sec. IV-A: the relative rotation ``1R2`` from a common rectangle); see :class:`Rig`.

``experiment1`` / ``experiment2``
    the set-ups of Sec. VII (``scenes/experiment1.toml``, ``experiment2.toml``: cameras C1, C2 in the
    robot frame, the object rectangle, the tool, the start pose, the control gains, seeds); their schema
    belongs to the visual-control engineer: :func:`load_spec` hands them to
    :func:`study.experiments.load_experiment`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from study.camera import C1, C2, IMAGE_SIZE, Intrinsics, project_world, rectangle_corners
from study.errors import InputError
from study.io import read_toml

NAMED_CAMERAS = {"C1": C1, "C2": C2}


def camera_from_spec(value: Any, name: str = "camera") -> Intrinsics:
    """``"C1"``/``"C2"`` (the paper's cameras) or a table ``{kx, ky, u0, v0}``."""
    if isinstance(value, str):
        if value not in NAMED_CAMERAS:
            raise InputError(f"{name}: unknown camera {value!r} (known: {', '.join(NAMED_CAMERAS)})")
        return NAMED_CAMERAS[value]
    return Intrinsics.from_mapping(value, name)


def spec_range(d: dict, key: str, default: tuple[float, float], name: str,
               allow_scalar: bool = True) -> tuple[float, float]:
    """``d[key]`` (or ``default``) as a finite ``(low, high)`` with ``low <= high``; a single number means
    ``(x, x)`` when ``allow_scalar``. Raises :class:`InputError` naming ``name.key``."""
    v = d.get(key, default)
    if allow_scalar and isinstance(v, (int, float)) and not isinstance(v, bool):
        v = (v, v)
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise InputError(f"{name}.{key}: expected [low, high]") from None
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
        raise InputError(f"{name}.{key}: expected finite [low, high] with low <= high, got {v!r}")
    return lo, hi


@dataclass(frozen=True)
class ViewSampling:
    """How camera poses around a rectangle are drawn (see :func:`sample_rectangle_views`)."""

    count: int = 12
    distance_mm: tuple[float, float] = (2500.0, 4000.0)
    tilt_deg: tuple[float, float] = (25.0, 55.0)
    azimuth_margin_deg: float = 15.0
    roll_deg: tuple[float, float] = (-20.0, 20.0)
    aim_jitter_px: float = 60.0
    margin_px: float = 20.0
    fp_max: float = 1.0 - 1e-6  # reject views whose imaged parallel sides have F_p (18) >= fp_max


def parallelism_index(corners: np.ndarray) -> np.ndarray:
    """F_p of (18) for the two groups of parallel sides of quadrilaterals P1..P4 ``(..., 4, 2)``.

    Returns ``(..., 2)``: [F_p(P1P2, P4P3), F_p(P1P4, P2P3)] = |cos| of the angle between the images of
    the parallel sides; 1.0 means parallel in the image (no vanishing point, (15) ill conditioned).
    """
    c = np.asarray(corners, dtype=float)
    out = []
    for (i1, i2), (j1, j2) in (((0, 1), (3, 2)), ((0, 3), (1, 2))):
        d1 = c[..., i1, :] - c[..., i2, :]
        d2 = c[..., j1, :] - c[..., j2, :]
        den = np.linalg.norm(d1, axis=-1) * np.linalg.norm(d2, axis=-1)
        out.append(np.where(den > 0, np.abs(np.sum(d1 * d2, axis=-1)) / np.where(den > 0, den, 1.0), 1.0))
    return np.minimum(np.stack(out, axis=-1), 1.0)


@dataclass(frozen=True)
class CalibrationSequence:
    """A rectangle of half-sides ``a, b`` (mm) seen by ``camera`` from sampled poses."""

    name: str
    seed: int
    camera: Intrinsics
    image_size: tuple[int, int]
    a: float
    b: float
    views: ViewSampling = field(default_factory=ViewSampling)

    @property
    def corners_w(self) -> np.ndarray:
        return rectangle_corners(self.a, self.b)

    def sample(self, n_views: int | None = None, rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Poses ``(R (n,3,3), t (n,3))`` drawn from the spec's seed (or from ``rng``)."""
        rng = np.random.default_rng(self.seed) if rng is None else rng
        return sample_rectangle_views(rng, self.views.count if n_views is None else n_views, self.camera,
                                      self.image_size, self.a, self.b, self.views)

    def project(self, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Exact corner projections ``(n, 4, 2)`` of the rectangle in each view."""
        return project_world(self.corners_w, R, t, self.camera)


def rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues rotation matrices ``(..., 3, 3)`` for unit ``axis (..., 3)`` and ``angle (...)`` (rad)."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    kx, ky, kz = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(kx)
    Kx = np.stack([np.stack([zero, -kz, ky], -1), np.stack([kz, zero, -kx], -1), np.stack([-ky, kx, zero], -1)], -2)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * Kx + (1 - c) * (Kx @ Kx)


def sample_rectangle_views(rng: np.random.Generator, n: int, K: Intrinsics, image_size: tuple[int, int],
                           a: float, b: float, s: ViewSampling) -> tuple[np.ndarray, np.ndarray]:
    """Draw ``n`` camera poses looking at the rectangle P1..P4 (half-sides a, b, plane z = 0).

    Each camera sits at distance ``d ~ U(distance_mm)`` from the rectangle's centre, on the +z side, its
    optical axis tilted from the rectangle's normal by ``tilt ~ U(tilt_deg)`` toward an azimuth kept at least
    ``azimuth_margin_deg`` away from the rectangle's axes (an azimuth on an axis makes n_z or o_z vanish:
    a group of sides stays parallel in the image, Sec. III "Discussions"). The image is rolled by
    ``roll ~ U(roll_deg)`` about the optical axis, the aim point jittered by ``aim_jitter_px`` in the image,
    and a view is kept only if all four corners are at least ``margin_px`` inside the image and both groups
    of parallel sides pass the parallelism check (18), ``F_p < fp_max``.
    """
    if n < 0:
        raise InputError(f"n_views: expected a non-negative count, got {n}")
    W, H = image_size
    Rs, ts = [], []
    got = 0
    for _ in range(200):
        m = max(4 * (n - got), 16)
        d = rng.uniform(*s.distance_mm, m)
        tilt = np.radians(rng.uniform(*s.tilt_deg, m))
        quad = rng.integers(0, 4, m)
        az = np.radians(rng.uniform(s.azimuth_margin_deg, 90.0 - s.azimuth_margin_deg, m) + 90.0 * quad)
        roll = np.radians(rng.uniform(*s.roll_deg, m))
        jit = rng.normal(0.0, s.aim_jitter_px, (m, 2))
        # optical axis (camera z, in world) points from the camera toward the rectangle
        dirn = np.stack([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)], -1)
        eye = d[:, None] * dirn
        z = -dirn
        ref = np.broadcast_to([0.0, 0.0, 1.0], z.shape).copy()
        flat = np.abs(np.sin(tilt)) < 1e-3
        ref[flat] = [0.0, 1.0, 0.0]
        x = np.cross(z, ref)  # horizontal image axis, level when roll = 0
        x /= np.linalg.norm(x, axis=-1, keepdims=True)
        y = np.cross(z, x)
        Rcw = np.stack([x, y, z], axis=-2)  # rows = camera axes in world
        Rroll = rotation_about(np.broadcast_to([0.0, 0.0, 1.0], (m, 3)), roll)
        Rcw = Rroll @ Rcw
        # jitter the aim: rotate the camera by small angles so the centre lands off the principal point
        yaw = np.arctan(jit[:, 0] / K.kx)
        pitch = np.arctan(jit[:, 1] / K.ky)
        Rj = rotation_about(np.broadcast_to([0.0, 1.0, 0.0], (m, 3)), -yaw) @ rotation_about(
            np.broadcast_to([1.0, 0.0, 0.0], (m, 3)), pitch)
        Rcw = Rj @ Rcw
        t = -np.einsum("nij,nj->ni", Rcw, eye)
        pc = np.einsum("nij,kj->nki", Rcw, rectangle_corners(a, b)) + t[:, None, :]
        ok = np.all(pc[..., 2] > 0, axis=1)
        uv = np.zeros((m, 4, 2))
        uv[ok] = project_world(rectangle_corners(a, b), Rcw[ok], t[ok], K)
        ok &= np.all((uv[..., 0] >= s.margin_px) & (uv[..., 0] <= W - 1 - s.margin_px)
                     & (uv[..., 1] >= s.margin_px) & (uv[..., 1] <= H - 1 - s.margin_px), axis=1)
        ok &= np.all(parallelism_index(uv) < s.fp_max, axis=-1)
        take = np.flatnonzero(ok)[: n - got]
        Rs.append(Rcw[take])
        ts.append(t[take])
        got += take.size
        if got >= n:
            break
    if got < n:
        raise InputError(f"view sampling: could not place {n} views with all corners inside the image; "
                         "widen distance_mm or shrink the rectangle")
    return np.concatenate(Rs)[:n], np.concatenate(ts)[:n]


def _calibration_sequence(d: dict, name: str) -> CalibrationSequence:
    rect = d.get("rectangle", {})
    v = d.get("views", {})
    try:
        seed = int(d["seed"])
        a, b = float(rect["a"]), float(rect["b"])
    except KeyError as exc:
        raise InputError(f"{name}: missing {exc.args[0]!r}") from None
    if not (a > 0 and b > 0):
        raise InputError(f"{name}.rectangle: a and b must be positive")
    dflt = ViewSampling()
    views = ViewSampling(
        count=int(v.get("count", dflt.count)),
        distance_mm=spec_range(v, "distance_mm", dflt.distance_mm, f"{name}.views"),
        tilt_deg=spec_range(v, "tilt_deg", dflt.tilt_deg, f"{name}.views"),
        azimuth_margin_deg=float(v.get("azimuth_margin_deg", dflt.azimuth_margin_deg)),
        roll_deg=spec_range(v, "roll_deg", dflt.roll_deg, f"{name}.views"),
        aim_jitter_px=float(v.get("aim_jitter_px", dflt.aim_jitter_px)),
        margin_px=float(v.get("margin_px", dflt.margin_px)),
        fp_max=float(v.get("fp_max", dflt.fp_max)),
    )
    size = tuple(int(x) for x in d.get("image_size", IMAGE_SIZE))
    return CalibrationSequence(name=d.get("name", name), seed=seed, camera=camera_from_spec(d.get("camera", "C1"), f"{name}.camera"),
                               image_size=size, a=a, b=b, views=views)


# ---------------------------------------------------------------------------------------------------- rig
@dataclass(frozen=True)
class RigCamera:
    """A fixed camera of a rig: intrinsics and extrinsics ``x_c = R x_w + t`` (world mm)."""

    name: str
    K: Intrinsics
    R: np.ndarray
    t: np.ndarray


@dataclass(frozen=True)
class RigRectangle:
    """A rectangle of half-sides ``a, b``: corners ``R_wr P_i + center`` (P_i of Fig. 1)."""

    a: float
    b: float
    R_wr: np.ndarray
    center: np.ndarray
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @property
    def corners_w(self) -> np.ndarray:
        return rectangle_corners(self.a, self.b) @ self.R_wr.T + self.center


@dataclass(frozen=True)
class RigBox:
    """A cuboid ``x_w = R x_box + center`` with edge lengths ``size`` (Sec. IV-B2, rigid-object pose)."""

    R: np.ndarray
    center: np.ndarray
    size: np.ndarray
    color: tuple[float, float, float] = (0.3, 0.5, 0.9)


@dataclass(frozen=True)
class RigPlacements:
    """How rectangles are placed in front of every camera (see :meth:`Rig.sample_placements`)."""

    count: int = 0
    a: float = 150.0
    b: float = 100.0
    center_mm: tuple[float, float, float] = (0.0, 0.0, 2000.0)
    center_jitter_mm: tuple[float, float, float] = (100.0, 80.0, 200.0)
    tilt_deg: tuple[float, float] = (20.0, 50.0)
    margin_px: float = 20.0


@dataclass(frozen=True)
class Rig:
    """Fixed cameras looking at fixed rectangles / boxes and at sampled rectangle placements."""

    name: str
    seed: int
    image_size: tuple[int, int]
    cameras: tuple[RigCamera, ...]
    rectangles: tuple[RigRectangle, ...] = ()
    boxes: tuple[RigBox, ...] = ()
    placements: RigPlacements = field(default_factory=RigPlacements)

    def relative_rotation(self, i: int = 0, j: int = 1) -> np.ndarray:
        """Ground-truth ``iRj = iRw (jRw)^-1`` (Sec. IV-A)."""
        return self.cameras[i].R @ self.cameras[j].R.T

    def view_of(self, rect: RigRectangle, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Extrinsics of camera ``j`` relative to the rectangle's own frame: ``x_c = R P + t``."""
        c = self.cameras[j]
        return c.R @ rect.R_wr, c.R @ rect.center + c.t

    def sample_placements(self, n: int | None = None, rng: np.random.Generator | None = None) -> list[RigRectangle]:
        """``n`` rectangles (default ``placements.count``) with every corner at least ``margin_px`` inside
        every camera's image and both parallel groups passing (18) in every camera.

        Centre ``center_mm`` + uniform jitter; normal tilted by ``tilt ~ U(tilt_deg)`` at a uniform azimuth
        away from the mean direction toward the cameras; in-plane rotation uniform in [0, 360) deg.
        Draws from ``numpy.random.default_rng(seed)`` unless ``rng`` is given.
        """
        p = self.placements
        n = p.count if n is None else n
        rng = np.random.default_rng(self.seed) if rng is None else rng
        W, H = self.image_size
        centers_c = np.array([-(c.R.T @ c.t) for c in self.cameras])
        out: list[RigRectangle] = []
        for _ in range(200 * max(n, 1)):
            if len(out) >= n:
                break
            ctr = np.asarray(p.center_mm) + rng.uniform(-1, 1, 3) * np.asarray(p.center_jitter_mm)
            toward = (centers_c - ctr).mean(axis=0)
            toward /= np.linalg.norm(toward)
            tilt = np.radians(rng.uniform(*p.tilt_deg))
            az = rng.uniform(0, 2 * np.pi)
            ref = np.array([0.0, 0.0, 1.0]) if abs(toward[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
            e1 = np.cross(toward, ref)
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(toward, e1)
            nrm = np.cos(tilt) * toward + np.sin(tilt) * (np.cos(az) * e1 + np.sin(az) * e2)
            spin = rng.uniform(0, 2 * np.pi)
            x0 = np.cross(nrm, ref)
            x0 /= np.linalg.norm(x0)
            y0 = np.cross(nrm, x0)
            x = np.cos(spin) * x0 + np.sin(spin) * y0
            R_wr = np.stack([x, np.cross(nrm, x), nrm], axis=1)
            rect = RigRectangle(p.a, p.b, R_wr, ctr)
            good = True
            for j, c in enumerate(self.cameras):
                pc = rect.corners_w @ c.R.T + c.t
                if np.any(pc[:, 2] <= 0):
                    good = False
                    break
                uv = project_world(rect.corners_w, c.R, c.t, c.K)
                if (uv.min(axis=0) < p.margin_px).any() or uv[:, 0].max() > W - 1 - p.margin_px \
                        or uv[:, 1].max() > H - 1 - p.margin_px or np.any(parallelism_index(uv) >= 1 - 1e-6):
                    good = False
                    break
                # the rectangle's front (+z) must face the camera
                if (c.R @ nrm) @ (pc.mean(axis=0)) >= 0:
                    good = False
                    break
            if good:
                out.append(rect)
        if len(out) < n:
            raise InputError(f"rig {self.name}: could not place {n} rectangles inside every image; "
                             "shrink the rectangle or the jitter")
        return out


def _vec(d: dict, key: str, name: str, n: int = 3, default: Any = None) -> np.ndarray:
    v = d.get(key, default)
    if v is None:
        raise InputError(f"{name}: missing {key!r}")
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}.{key}: expected {n} numbers") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}.{key}: expected {n} finite numbers, got {v!r}")
    return arr


def _euler_R(d: dict, name: str) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", _vec(d, "euler_xyz_deg", name, 3, (0.0, 0.0, 0.0)), degrees=True).as_matrix()


def _rig(d: dict, name: str) -> Rig:
    from study.camera import look_at

    try:
        seed = int(d["seed"])
    except KeyError:
        raise InputError(f"{name}: missing 'seed'") from None
    cams_d = d.get("cameras")
    if not isinstance(cams_d, dict) or len(cams_d) < 2:
        raise InputError(f"{name}.cameras: expected at least two camera tables")
    cams = []
    for cname, c in cams_d.items():
        nm = f"{name}.cameras.{cname}"
        K = camera_from_spec(c.get("intrinsics", cname), f"{nm}.intrinsics")
        R, t = look_at(_vec(c, "eye_mm", nm), _vec(c, "target_mm", nm), _vec(c, "up", nm, 3, (0.0, 0.0, 1.0)))
        cams.append(RigCamera(cname, K, R, t))
    rects = []
    for i, r in enumerate(d.get("rectangles", [])):
        nm = f"{name}.rectangles[{i}]"
        a, b = float(r.get("a", 0)), float(r.get("b", 0))
        if not (a > 0 and b > 0):
            raise InputError(f"{nm}: a and b must be positive")
        rects.append(RigRectangle(a, b, _euler_R(r, nm), _vec(r, "center_mm", nm),
                                  tuple(_vec(r, "color", nm, 3, (1.0, 1.0, 1.0)))))
    boxes = []
    for i, bx in enumerate(d.get("boxes", [])):
        nm = f"{name}.boxes[{i}]"
        size = _vec(bx, "size_mm", nm)
        if np.any(size <= 0):
            raise InputError(f"{nm}.size_mm: every edge must be positive")
        boxes.append(RigBox(_euler_R(bx, nm), _vec(bx, "center_mm", nm), size,
                            tuple(_vec(bx, "color", nm, 3, (0.3, 0.5, 0.9)))))
    pl = d.get("placements", {})
    dp = RigPlacements()
    placements = RigPlacements(
        count=int(pl.get("count", dp.count)), a=float(pl.get("a", dp.a)), b=float(pl.get("b", dp.b)),
        center_mm=tuple(_vec(pl, "center_mm", f"{name}.placements", 3, dp.center_mm)),
        center_jitter_mm=tuple(_vec(pl, "center_jitter_mm", f"{name}.placements", 3, dp.center_jitter_mm)),
        tilt_deg=spec_range(pl, "tilt_deg", dp.tilt_deg, f"{name}.placements"),
        margin_px=float(pl.get("margin_px", dp.margin_px)))
    if not (placements.a > 0 and placements.b > 0) or placements.count < 0:
        raise InputError(f"{name}.placements: a, b must be positive and count non-negative")
    size = tuple(int(x) for x in d.get("image_size", IMAGE_SIZE))
    return Rig(d.get("name", name), seed, size, tuple(cams), tuple(rects), tuple(boxes), placements)


LOADERS = {"calibration_sequence": _calibration_sequence, "rig": _rig}
EXPERIMENT_KINDS = ("experiment1", "experiment2")


def load_spec(path: str | Path) -> Any:
    """Load ``scenes/NAME.toml`` into the spec object its ``kind`` names."""
    d = read_toml(path, "scene spec")
    kind = d.get("kind")
    if kind in EXPERIMENT_KINDS:  # Sec. VII set-ups: parsed by the visual-control module
        from study.experiments import load_experiment

        return load_experiment(path)
    if kind not in LOADERS:
        raise InputError(f"{path}: unknown or missing kind {kind!r} "
                         f"(known: {', '.join([*LOADERS, *EXPERIMENT_KINDS])})")
    return LOADERS[kind](d, Path(path).stem)
