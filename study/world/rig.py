"""Fixed camera rigs (two or more cameras in a common world frame) and what they look at.

Two spec kinds build a :class:`Rig` (:mod:`study.world.specs`): ``rig`` (cameras placed by eye, target and up
vector, fixed rectangles and boxes, and seeded rectangle placements seen by every camera: Sec. IV-A, the
relative rotation ``1R2`` from a common rectangle) and ``pose_two_cameras`` (cameras C1, C2 written in camera
1's frame, with the parameters of the pose and sensitivity studies of Secs. IV and VI in ``studies``).
Cameras are :class:`study.geometry.camera.Camera`; ``x_c = R x_w + t`` (2).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from study.errors import InputError
from study.geometry.calibration import parallelism_index
from study.geometry.camera import Camera, project, project_world, rectangle_corners
from study.geometry.so3 import cross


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
    """Fixed cameras looking at fixed rectangles / boxes and at sampled rectangle placements.

    ``margin_px``: how far inside the image a point must be for :meth:`view` to count it as seen; ``target``:
    the point the rig's first camera looks at (``pose_two_cameras`` specs); ``studies``: the spec's tables of
    study parameters (``lines``, ``parallels`` of ``pose_two_cameras``), read by :mod:`study.experiments.pose`.
    """

    name: str
    seed: int
    image_size: tuple[int, int]
    cameras: tuple[Camera, ...]
    rectangles: tuple[RigRectangle, ...] = ()
    boxes: tuple[RigBox, ...] = ()
    placements: RigPlacements = field(default_factory=RigPlacements)
    margin_px: float = 5.0
    target: np.ndarray | None = None
    studies: dict = field(default_factory=dict)

    def relative_rotation(self, i: int = 0, j: int = 1) -> np.ndarray:
        """Ground-truth ``iRj = iRw (jRw)^-1`` (Sec. IV-A)."""
        return self.cameras[i].R @ self.cameras[j].R.T

    @property
    def R_12(self) -> np.ndarray:
        """Ground-truth ``1R2`` of the first two cameras."""
        return self.relative_rotation(0, 1)

    def inside(self, uv: np.ndarray) -> np.ndarray:
        """True where every point of ``uv`` (..., k, 2) is at least ``margin_px`` inside the image."""
        W, H = self.image_size
        m = self.margin_px
        return np.all((uv[..., 0] >= m) & (uv[..., 0] <= W - 1 - m) & (uv[..., 1] >= m) & (uv[..., 1] <= H - 1 - m),
                      axis=-1)

    def view(self, X: np.ndarray, cam: int) -> tuple[np.ndarray, np.ndarray]:
        """Image points of world points ``X (..., 3)`` in camera ``cam`` (1-based) and a mask "in front of the
        camera (z_c > 1 mm) and at least ``margin_px`` inside the image"."""
        c = self.cameras[cam - 1]
        Xc = X @ c.R.T + c.t
        front = Xc[..., 2] > 1.0
        Xc = np.where(front[..., None], Xc, np.array([0.0, 0.0, 1.0]))
        uv = project(Xc, c.intrinsics)
        ok = front & self.inside(uv[..., None, :])
        return uv, ok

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
            e1 = cross(toward, ref)
            e1 /= np.linalg.norm(e1)
            e2 = cross(toward, e1)
            nrm = np.cos(tilt) * toward + np.sin(tilt) * (np.cos(az) * e1 + np.sin(az) * e2)
            spin = rng.uniform(0, 2 * np.pi)
            x0 = cross(nrm, ref)
            x0 /= np.linalg.norm(x0)
            y0 = cross(nrm, x0)
            x = np.cos(spin) * x0 + np.sin(spin) * y0
            R_wr = np.stack([x, cross(nrm, x), nrm], axis=1)
            rect = RigRectangle(p.a, p.b, R_wr, ctr)
            good = True
            for j, c in enumerate(self.cameras):
                pc = rect.corners_w @ c.R.T + c.t
                if np.any(pc[:, 2] <= 0):
                    good = False
                    break
                uv = project_world(rect.corners_w, c.R, c.t, c.intrinsics)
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
