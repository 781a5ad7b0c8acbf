"""Camera model of Sec. II: the four-parameter pinhole model (1) and the extrinsics (2).

A point ``x_w`` in the world (object) frame maps to the camera frame by ``x_c = R x_w + t`` (2), whose
columns ``R = [n o a]`` are the world axes written in the camera frame, and to the image by (1)::

    u = kx * x_c / z_c + u0,    v = ky * y_c / z_c + v0.

Pixel centres are at integer coordinates (the paper's and OpenCV's convention). All functions broadcast
over leading dimensions, so one call projects many points in many views.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from study.errors import InputError
from study.geometry.so3 import cross

ArrayLike = np.ndarray | list | tuple

#: The focal lengths ``kx, ky`` an input may give, in pixels: from 1 px (a field of view near 180 deg over a few
#: hundred pixels) to 1e7 px (a 10 m lens on 1 um pixels). Outside it (a subnormal 5e-324, a 1e-20 or a 1e30) the
#: numbers are not a camera and the estimators' linear algebra would not converge.
FOCAL_RANGE_PX = (1.0, 1e7)


def check_focal_lengths(kx: float, ky: float, name: str = "camera") -> None:
    """Refuse (:class:`InputError`, one line naming ``name``) focal lengths that are not finite numbers within
    :data:`FOCAL_RANGE_PX`: the check of every camera read from a file (JSON, scene spec, ``camera.yml``)."""
    lo, hi = FOCAL_RANGE_PX
    for k, v in (("kx", kx), ("ky", ky)):
        v = float(v)
        if not (np.isfinite(v) and lo <= v <= hi):
            raise InputError(f"{name}: {k} = {v:.6g} is not a plausible focal length (expected a finite, positive "
                             f"number of pixels between {lo:g} and {hi:g})")


@dataclass(frozen=True)
class Intrinsics:
    """Intrinsic parameters of model (1): magnifications ``kx, ky`` (px) and principal point ``u0, v0``.

    Examples
    --------
    >>> from study import Intrinsics
    >>> K = Intrinsics(kx=2499.9, ky=2364.1, u0=367.4, v0=285.2)   # the paper's camera C1 (Sec. VI-A)
    >>> K.matrix.tolist()
    [[2499.9, 0.0, 367.4], [0.0, 2364.1, 285.2], [0.0, 0.0, 1.0]]
    """

    kx: float
    ky: float
    u0: float
    v0: float

    def __post_init__(self) -> None:
        vals = np.array([self.kx, self.ky, self.u0, self.v0], dtype=float)
        if not np.all(np.isfinite(vals)):
            raise InputError(f"intrinsics {self.as_dict()}: every value must be a finite number")
        if self.kx <= 0 or self.ky <= 0:
            raise InputError(f"intrinsics {self.as_dict()}: kx and ky must be positive")

    @property
    def matrix(self) -> np.ndarray:
        """``M_in`` of (1)."""
        return np.array([[self.kx, 0.0, self.u0], [0.0, self.ky, self.v0], [0.0, 0.0, 1.0]])

    @property
    def array(self) -> np.ndarray:
        """``[kx, ky, u0, v0]``."""
        return np.array([self.kx, self.ky, self.u0, self.v0], dtype=float)

    def as_dict(self) -> dict[str, float]:
        return {"kx": float(self.kx), "ky": float(self.ky), "u0": float(self.u0), "v0": float(self.v0)}

    @classmethod
    def from_mapping(cls, d: object, name: str = "camera") -> "Intrinsics":
        """Read ``{"kx", "ky", "u0", "v0"}``; raise :class:`InputError` naming ``name`` when malformed or when a
        focal length lies outside :data:`FOCAL_RANGE_PX`."""
        if not isinstance(d, Mapping):
            raise InputError(f"{name}: expected an object with kx, ky, u0, v0")
        missing = [k for k in ("kx", "ky", "u0", "v0") if k not in d]
        if missing:
            raise InputError(f"{name}: missing {', '.join(missing)}")
        vals = []
        for k in ("kx", "ky", "u0", "v0"):
            v = d[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(f"{name}.{k}: expected a number, got {v!r}")
            vals.append(float(v))
        check_focal_lengths(vals[0], vals[1], name)
        try:
            return cls(*vals)
        except InputError as exc:
            raise InputError(f"{name}: {exc}") from None


#: The paper's self-calibrated cameras (Sec. VI-A), used as ground truth for the simulated cameras.
C1 = Intrinsics(kx=2499.9, ky=2364.1, u0=367.4, v0=285.2)
C2 = Intrinsics(kx=2478.1, ky=2352.6, u0=374.1, v0=261.5)
#: Image size (W, H) implied by the principal points; the paper does not print it.
IMAGE_SIZE = (768, 576)


def as_k(K: object, name: str = "K") -> np.ndarray:
    """Intrinsics as a float array ``(..., 4)`` = ``[kx, ky, u0, v0]``: the one intrinsics check of the package.

    Accepts an :class:`Intrinsics`, a :class:`Camera`, anything with an ``intrinsics`` attribute holding one (e.g.
    a calibration result), or an array ``(..., 4)``. Raises :class:`InputError` naming ``name`` when the shape is
    wrong, a value is not finite, or ``kx``/``ky`` are not positive.
    """
    if isinstance(K, Intrinsics):
        return K.array
    if isinstance(K, Camera):
        return K.intrinsics.array
    inner = getattr(K, "intrinsics", None)
    if isinstance(inner, Intrinsics):
        return inner.array
    try:
        k = np.asarray(K, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected Intrinsics or [kx, ky, u0, v0], got {K!r}") from None
    if k.shape[-1:] != (4,):
        raise InputError(f"{name}: expected [..., 4] = [kx, ky, u0, v0], got shape {list(k.shape)}")
    if not np.isfinite(k).all():
        raise InputError(f"{name}: contains a non-finite number")
    if (k[..., :2] <= 0).any():
        raise InputError(f"{name}: kx and ky must be positive")
    return k


def project(points_c: ArrayLike, K: Intrinsics | ArrayLike) -> np.ndarray:
    """Image coordinates ``[u, v]`` of camera-frame points, model (1). Shape ``(..., 3) -> (..., 2)``.

    ``K`` is an :class:`Intrinsics` or an array ``(..., 4)`` of ``[kx, ky, u0, v0]`` that broadcasts
    against the points' leading dimensions. Points at or behind the camera (``z_c <= 0``) are bad input.
    """
    p = np.asarray(points_c, dtype=float)
    if p.shape[-1:] != (3,):
        raise InputError(f"points_c: expected shape (..., 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise InputError("points_c: contains a non-finite number")
    z = p[..., 2]
    if (~(z > 0)).any():
        raise InputError("points_c: every point must lie in front of the camera (z_c > 0)")
    k = as_k(K)
    u = k[..., 0] * p[..., 0] / z + k[..., 2]
    v = k[..., 1] * p[..., 1] / z + k[..., 3]
    return np.stack([u, v], axis=-1)


def back_project(uv: ArrayLike, K: Intrinsics | ArrayLike) -> np.ndarray:
    """Normalized rays ``[x_c/z_c, y_c/z_c, 1] = M_in^-1 [u, v, 1]``, eq. (30). ``(..., 2) -> (..., 3)``."""
    q = np.asarray(uv, dtype=float)
    if q.shape[-1:] != (2,):
        raise InputError(f"uv: expected shape (..., 2), got {q.shape}")
    k = as_k(K)
    x = (q[..., 0] - k[..., 2]) / k[..., 0]
    y = (q[..., 1] - k[..., 3]) / k[..., 1]
    return np.stack([x, y, np.ones_like(x)], axis=-1)


def world_to_camera(points_w: ArrayLike, R: ArrayLike, t: ArrayLike) -> np.ndarray:
    """``x_c = R x_w + t``, eq. (2). ``R`` (..., 3, 3), ``t`` (..., 3), points (..., N, 3)."""
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    p = np.asarray(points_w, dtype=float)
    return np.einsum("...ij,...nj->...ni", R, p) + t[..., None, :]


def project_world(points_w: ArrayLike, R: ArrayLike, t: ArrayLike, K: Intrinsics | ArrayLike) -> np.ndarray:
    """Image coordinates of world points seen by a camera with extrinsics ``(R, t)``, eqs. (1)-(3)."""
    k = as_k(K)
    return project(world_to_camera(points_w, R, t), k[..., None, :])


def rectangle_corners(a: float, b: float) -> np.ndarray:
    """Corners P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0] of Fig. 1 (half-sides a, b)."""
    return np.array([[a, b, 0.0], [-a, b, 0.0], [-a, -b, 0.0], [a, -b, 0.0]])


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """Extrinsics ``(R, t)`` (x_c = R x_w + t) of a camera at ``eye`` looking at ``target``.

    The camera's z axis points from ``eye`` to ``target``; its y axis (image down) is as close as possible
    to ``-up``. Raises :class:`InputError` when ``up`` is parallel to the viewing direction.
    """
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    nz = np.linalg.norm(z)
    if not nz > 0:
        raise InputError("look_at: eye and target coincide")
    z = z / nz
    x = cross(z, np.asarray(up, dtype=float))  # image right; then y = z x x points along -up (image down)
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise InputError("look_at: up is parallel to the viewing direction")
    x = x / nx
    y = cross(z, x)
    R_cw = np.stack([x, y, z])  # rows: camera axes in the world frame
    return R_cw, -R_cw @ eye


@dataclass(frozen=True, eq=False)
class Camera:
    """A named camera: the intrinsics of model (1), the extrinsics ``x_c = R x_w + t`` of (2) and the image size.

    The one camera type of the package (scene specs, renderer, observers, figures all use it). ``K`` is the
    OpenCV-compatible 3x3 matrix ``[[kx, 0, u0], [0, ky, v0], [0, 0, 1]]`` (pixel centres at integers), ``R``
    (3, 3) the world axes written in the camera frame (columns), ``t`` (3,) the world origin in the camera
    frame, ``image_size`` ``(W, H)`` in pixels.

    Examples
    --------
    >>> import numpy as np
    >>> from study import Camera, Intrinsics
    >>> cam = Camera("C1", Intrinsics(2499.9, 2364.1, 367.4, 285.2), np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 4000.0])
    >>> cam.project([[0.0, 0.0, 0.0], [400.0, 0.0, 0.0]]).tolist()   # the world origin and a point 0.4 m along X
    [[367.4, 285.2], [617.39, 285.2]]
    """

    name: str
    intrinsics: Intrinsics
    R: np.ndarray
    t: np.ndarray
    image_size: tuple[int, int] = IMAGE_SIZE

    def __post_init__(self) -> None:
        if not isinstance(self.intrinsics, Intrinsics):
            raise InputError(f"camera {self.name}: intrinsics must be an Intrinsics, got {type(self.intrinsics).__name__}")
        R = np.asarray(self.R, dtype=float)
        t = np.asarray(self.t, dtype=float)
        if R.shape != (3, 3) or t.shape != (3,) or not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
            raise InputError(f"camera {self.name}: expected a finite 3x3 R and a 3-vector t")
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "image_size", (int(self.image_size[0]), int(self.image_size[1])))

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix ``M_in`` of (1), as OpenCV's ``cameraMatrix``."""
        return self.intrinsics.matrix

    @property
    def center(self) -> np.ndarray:
        """Optical centre in world coordinates, ``-R^T t``."""
        return -self.R.T @ self.t

    def moved(self, R: ArrayLike, t: ArrayLike) -> "Camera":
        """The same camera with other extrinsics."""
        return Camera(self.name, self.intrinsics, np.asarray(R, float), np.asarray(t, float), self.image_size)

    def project(self, points_w: ArrayLike) -> np.ndarray:
        """Image points ``(..., 2)`` of world points ``(..., 3)``, eqs. (1)-(3)."""
        p = np.asarray(points_w, float)
        if p.ndim == 1:
            return project_world(p[None], self.R, self.t, self.intrinsics)[0]
        return project_world(p, self.R, self.t, self.intrinsics)

    def image_points_in_world(self, uv: ArrayLike, depth: float) -> np.ndarray:
        """World points at distance ``depth`` (along z_c) behind image points ``uv`` (a drawn image plane)."""
        uv = np.asarray(uv, float)
        k = self.intrinsics
        xc = np.stack([(uv[..., 0] - k.u0) / k.kx, (uv[..., 1] - k.v0) / k.ky, np.ones(uv.shape[:-1])], -1) * depth
        return (xc - self.t) @ self.R  # R^T (x_c - t), row-vector form

    def frustum(self, depth: float) -> np.ndarray:
        """The image corners (0,0), (W-1,0), (W-1,H-1), (0,H-1) at ``depth``, in world coordinates."""
        W, H = self.image_size
        return self.image_points_in_world(np.array([[0, 0], [W - 1, 0], [W - 1, H - 1], [0, H - 1]], float), depth)
