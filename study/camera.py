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

ArrayLike = np.ndarray | list | tuple


@dataclass(frozen=True)
class Intrinsics:
    """Intrinsic parameters of model (1): magnifications ``kx, ky`` (px) and principal point ``u0, v0``."""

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
        """Read ``{"kx", "ky", "u0", "v0"}``; raise :class:`InputError` naming ``name`` when malformed."""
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
        try:
            return cls(*vals)
        except InputError as exc:
            raise InputError(f"{name}: {exc}") from None


#: The paper's self-calibrated cameras (Sec. VI-A), used as ground truth for the simulated cameras.
C1 = Intrinsics(kx=2499.9, ky=2364.1, u0=367.4, v0=285.2)
C2 = Intrinsics(kx=2478.1, ky=2352.6, u0=374.1, v0=261.5)
#: Image size (W, H) implied by the principal points; the paper does not print it.
IMAGE_SIZE = (768, 576)


def _k_array(K: Intrinsics | ArrayLike) -> np.ndarray:
    if isinstance(K, Intrinsics):
        return K.array
    k = np.asarray(K, dtype=float)
    if k.shape[-1:] != (4,):
        raise InputError(f"intrinsics: expected [..., 4] = [kx, ky, u0, v0], got shape {k.shape}")
    return k


def project(points_c: ArrayLike, K: Intrinsics | ArrayLike) -> np.ndarray:
    """Image coordinates ``[u, v]`` of camera-frame points, model (1). Shape ``(..., 3) -> (..., 2)``.

    ``K`` is an :class:`Intrinsics` or an array ``(..., 4)`` of ``[kx, ky, u0, v0]`` that broadcasts
    against the points' leading dimensions. Points at or behind the camera (``z_c <= 0``) are bad input.
    """
    p = np.asarray(points_c, dtype=float)
    if p.shape[-1:] != (3,):
        raise InputError(f"points_c: expected shape (..., 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("points_c: contains a non-finite number")
    z = p[..., 2]
    if np.any(~(z > 0)):
        raise InputError("points_c: every point must lie in front of the camera (z_c > 0)")
    k = _k_array(K)
    u = k[..., 0] * p[..., 0] / z + k[..., 2]
    v = k[..., 1] * p[..., 1] / z + k[..., 3]
    return np.stack([u, v], axis=-1)


def back_project(uv: ArrayLike, K: Intrinsics | ArrayLike) -> np.ndarray:
    """Normalized rays ``[x_c/z_c, y_c/z_c, 1] = M_in^-1 [u, v, 1]``, eq. (30). ``(..., 2) -> (..., 3)``."""
    q = np.asarray(uv, dtype=float)
    if q.shape[-1:] != (2,):
        raise InputError(f"uv: expected shape (..., 2), got {q.shape}")
    k = _k_array(K)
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
    k = _k_array(K)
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
    x = np.cross(z, np.asarray(up, dtype=float))  # image right; then y = z x x points along -up (image down)
    nx = np.linalg.norm(x)
    if nx < 1e-9:
        raise InputError("look_at: up is parallel to the viewing direction")
    x = x / nx
    y = np.cross(z, x)
    R_cw = np.stack([x, y, z])  # rows: camera axes in the world frame
    return R_cw, -R_cw @ eye


def rotation_angle_deg(Ra: ArrayLike, Rb: ArrayLike) -> np.ndarray:
    """Geodesic angle (degrees) between rotations, ``arccos((trace(Ra^T Rb) - 1) / 2)``, batched."""
    Ra = np.asarray(Ra, dtype=float)
    Rb = np.asarray(Rb, dtype=float)
    c = (np.einsum("...ji,...ji->...", Ra, Rb) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def angle_between_deg(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Angle (degrees) between vectors along the last axis, batched; robust near 0 and 180 degrees."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    cr = np.linalg.norm(np.cross(a, b), axis=-1)
    dt = np.einsum("...i,...i->...", a, b)
    return np.degrees(np.arctan2(cr, dt))
