"""Seeded camera poses around a rectangle: the calibration sequences of Sec. III.

Every random draw comes from ``numpy.random.default_rng(seed)`` with the seed written in the scene spec
(``scenes/calibration_*.toml``, parsed by :mod:`study.world.specs`), so a spec names one set of views exactly.
Poses follow eq. (2), ``x_c = R x_w + t``; the rectangle lies in the world plane z = 0 with corners P1..P4 of
Fig. 1 (:func:`study.geometry.camera.rectangle_corners`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from study.errors import InputError
from study.geometry.calibration import parallelism_index
from study.geometry.camera import Intrinsics, project_world, rectangle_corners
from study.geometry.so3 import cross, rot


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


@dataclass(frozen=True)
class CalibrationSequence:
    """A rectangle of half-sides ``a, b`` (mm) seen from sampled poses by a camera of intrinsics ``camera``."""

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
        x = cross(z, ref)  # horizontal image axis, level when roll = 0
        x /= np.linalg.norm(x, axis=-1, keepdims=True)
        y = cross(z, x)
        Rcw = np.stack([x, y, z], axis=-2)  # rows = camera axes in world
        Rroll = rot(np.broadcast_to([0.0, 0.0, 1.0], (m, 3)), roll)
        Rcw = Rroll @ Rcw
        # jitter the aim: rotate the camera by small angles so the centre lands off the principal point
        yaw = np.arctan(jit[:, 0] / K.kx)
        pitch = np.arctan(jit[:, 1] / K.ky)
        Rj = rot(np.broadcast_to([0.0, 1.0, 0.0], (m, 3)), -yaw) @ rot(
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


@dataclass(frozen=True)
class SyntheticViews:
    """Seeded views of a rectangle (:func:`synthetic_views`): ``corners`` (n, 4, 2) with the noise,
    ``exact`` (n, 4, 2) without it, the poses ``R`` (n, 3, 3) and ``t`` (n, 3) (``x_c = R x_w + t``, mm), the
    ``camera``, ``image_size``, half-sides ``a``, ``b`` (mm), ``seed`` and ``noise_px``."""

    corners: np.ndarray
    exact: np.ndarray
    R: np.ndarray
    t: np.ndarray
    camera: Intrinsics
    image_size: tuple[int, int]
    a: float
    b: float
    seed: int
    noise_px: float

    def as_input(self) -> dict:
        """The views as ``study calibrate`` reads them: ``{"image_size", "views": [{"corners"}]}``."""
        return {"image_size": list(self.image_size), "views": [{"corners": c.tolist()} for c in self.corners]}


def synthetic_views(camera: Intrinsics | dict, n: int = 12, seed: int = 0, noise_px: float = 0.0, *,
                    image_size: tuple[int, int] = (768, 576), half_sides: tuple[float, float] = (300.0, 200.0),
                    sampling: ViewSampling | None = None) -> SyntheticViews:
    """Seeded synthetic views of a rectangle for a camera: poses, exact corners and corners with pixel noise.

    The poses are drawn as for the calibration studies (:func:`sample_rectangle_views`: tilted 25-55 deg off the
    rectangle's normal, away from its axes, in every roll (a level horizon leaves v0 nearly unobservable), every corner inside the image); the distance is
    scaled to the camera so that the rectangle spans about 45-70 % of the image width. The corner noise is
    Gaussian, ``noise_px`` per coordinate, drawn after the poses from the same ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    camera : Intrinsics or mapping {kx, ky, u0, v0}
        The camera of model (1).
    n : int
        Number of views.
    seed : int
        Seed of every random draw (poses, then noise).
    noise_px : float
        Standard deviation of the corner noise per coordinate (px).
    image_size : (W, H)
        Image size (px); every corner lies inside it.
    half_sides : (a, b)
        Half-sides of the rectangle (mm): corners P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0] (Fig. 1).
    sampling : ViewSampling, optional
        How the poses are drawn (default: as above, the distance scaled to the camera).

    Returns
    -------
    SyntheticViews
        ``corners`` (n, 4, 2), ``exact``, ``R``, ``t`` and the settings; ``as_input()`` is ``study calibrate``'s input.

    Examples
    --------
    >>> from study import Intrinsics, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=5, seed=1, noise_px=0.2)
    >>> v.corners.shape, v.R.shape
    ((5, 4, 2), (5, 3, 3))
    >>> bool(abs(v.corners - v.exact).max() < 2.0)
    True
    """
    K = camera if isinstance(camera, Intrinsics) else Intrinsics.from_mapping(camera)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n: expected a positive number of views, got {n!r}")
    if not (np.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number of pixels, got {noise_px!r}")
    a, b = (float(x) for x in half_sides)
    if not (a > 0 and b > 0 and np.isfinite(a) and np.isfinite(b)):
        raise InputError(f"half_sides: expected two positive numbers (mm), got {half_sides!r}")
    W, H = (int(x) for x in image_size)
    if sampling is None:
        span = 2.0 * max(a, b) * K.kx / W  # distance (mm) at which the rectangle spans the image width
        sampling = ViewSampling(count=n, distance_mm=(span / 0.7, span / 0.45), roll_deg=(-180.0, 180.0))
    rng = np.random.default_rng(seed)
    R, t = sample_rectangle_views(rng, n, K, (W, H), a, b, sampling)
    exact = project_world(rectangle_corners(a, b), R, t, K)
    corners = exact + rng.normal(0.0, noise_px, exact.shape) if noise_px > 0 else exact.copy()
    return SyntheticViews(corners, exact, R, t, K, (W, H), a, b, int(seed), float(noise_px))
