"""Rotations: the one SO(3) module of the package (axis-angle, rotation vectors, projection, angles).

Conventions: a rotation ``R`` (..., 3, 3) maps vectors as ``x' = R x``; ``aRb`` maps vectors written in frame b
into frame a. Axis-angle ``Rot(f, theta)`` (eq. (38)) rotates by ``theta`` radians about the unit axis ``f``
(right-handed); the rotation vector is ``w = theta f``. Every function broadcasts over leading dimensions.

References
----------
Rodrigues' formula ``R = I + sin(theta) [f]x + (1 - cos(theta)) [f]x^2``; the left Jacobian of SO(3)
``J_l(w) = I + (1 - cos theta)/theta^2 [w]x + (theta - sin theta)/theta^3 [w]x^2`` (Barfoot, *State Estimation
for Robotics*, 2017, Sec. 7.1.3).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from study.errors import DegenerateGeometryError, InputError

ArrayLike = np.ndarray | list | tuple


def skew(w: ArrayLike) -> np.ndarray:
    """``[w]x`` (..., 3, 3) of vectors ``w`` (..., 3): ``[w]x v = w x v``."""
    w = np.asarray(w, dtype=float)
    S = np.zeros(w.shape + (3,))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    return S


def cross(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """``a x b`` of 3-vectors (..., 3) as float64, broadcast: the arithmetic of :func:`numpy.cross` (the same bits
    for float64 input) without its axis handling, which costs more than the product for single vectors (the
    control loops call it per step). Other real input is converted to float64 first (integers do not wrap)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape[-1:] != (3,) or b.shape[-1:] != (3,):
        raise InputError(f"cross product: expected vectors (..., 3), got shapes {list(a.shape)} and {list(b.shape)}")
    if a.ndim == 1 and b.ndim == 1:  # Python floats are IEEE doubles: the same bits, a fifth of the time
        (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a0.shape, b0.shape) + (3,))
    np.multiply(a1, b2, out=out[..., 0])
    out[..., 0] -= a2 * b1
    np.multiply(a2, b0, out=out[..., 1])
    out[..., 1] -= a0 * b2
    np.multiply(a0, b1, out=out[..., 2])
    out[..., 2] -= a1 * b0
    return out


def exp(w: ArrayLike) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors ``w = theta f`` (..., 3) by Rodrigues' formula;
    ``exp(0) = I`` (the rotation part of :func:`exp_and_left_jacobian`)."""
    w = np.asarray(w, dtype=float)
    if w.shape[-1:] != (3,) or not np.all(np.isfinite(w)):
        raise InputError(f"rotation vector: expected finite vectors (..., 3), got shape {list(w.shape)}")
    th2 = np.sum(w * w, -1)[..., None, None]  # the arithmetic of exp_and_left_jacobian, without J_l
    small = th2 < 1e-12
    ths = np.where(small, 1.0, np.sqrt(th2))
    A = np.where(small, 1.0 - th2 / 6.0, np.sin(ths) / ths)
    B = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(ths)) / ths ** 2)
    W = skew(w)
    return np.eye(3) + A * W + B * (W @ W)


def rot(f: ArrayLike, theta: ArrayLike) -> np.ndarray:
    """``Rot(f, theta)`` of eq. (38): rotation by ``theta`` (rad) about the axis ``f`` (normalised here), batched:
    ``exp(theta f / |f|)``."""
    f = np.asarray(f, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if f.shape[-1:] != (3,) or not np.all(np.isfinite(f)):
        raise InputError(f"rotation axis f: expected finite vectors (..., 3), got shape {list(f.shape)}")
    n = np.linalg.norm(f, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise DegenerateGeometryError("rotation axis f: zero-length vector has no direction")
    if not np.all(np.isfinite(theta)):
        raise InputError("rotation angle theta: contains a non-finite number")
    return exp(f / n * theta[..., None])


def exp_and_left_jacobian(w: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``exp([w]x)`` and the left Jacobian ``J_l(w)`` of SO(3), batched over ``w`` (..., 3).

    ``d exp([w + dw]x) = [J_l(w) dw]x exp([w]x)`` to first order; series expansions below ``|w| = 1e-6``.
    """
    w = np.asarray(w, dtype=float)
    th2 = np.sum(w * w, -1)[..., None, None]
    th = np.sqrt(th2)
    small = th2 < 1e-12
    ths = np.where(small, 1.0, th)
    A = np.where(small, 1.0 - th2 / 6.0, np.sin(ths) / ths)
    B = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(ths)) / ths ** 2)
    C = np.where(small, 1.0 / 6.0 - th2 / 120.0, (ths - np.sin(ths)) / ths ** 3)
    W = skew(w)
    W2 = W @ W
    eye = np.eye(3)
    return eye + A * W + B * W2, eye + B * W + C * W2


def check_rotation(R: ArrayLike, name: str = "R", tol: float = 1e-6) -> np.ndarray:
    """``R`` as a float array (..., 3, 3) after checking it is a proper rotation (R^T R = I within ``tol``, det +1)."""
    try:
        R = np.asarray(R, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a 3x3 rotation matrix") from None
    if R.shape[-2:] != (3, 3) or not np.isfinite(R).all():
        raise InputError(f"{name}: expected finite rotation matrices (..., 3, 3), got shape {list(R.shape)}")
    err = np.abs(np.einsum("...ji,...jk->...ik", R, R) - np.eye(3)).max(axis=(-2, -1))
    if (err > tol).any() or (np.linalg.det(R) < 0).any():
        raise InputError(f"{name}: not a rotation matrix (orthonormal with det +1)")
    return R


def axis_angle(R: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(f, theta)`` with ``R = Rot(f, theta)``, eq. (38): unit axis (..., 3), angle in [0, pi] (...).

    For ``theta = 0`` the axis is undefined and ``[0, 0, 1]`` is returned (any axis gives the identity).
    """
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3) or not np.all(np.isfinite(R)):
        raise InputError(f"R: expected finite rotation matrices (..., 3, 3), got shape {R.shape}")
    lead = R.shape[:-2]
    rv = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(lead + (3,))
    theta = np.linalg.norm(rv, axis=-1)
    safe = np.where(theta > 1e-15, theta, 1.0)[..., None]
    f = np.where(theta[..., None] > 1e-15, rv / safe, np.array([0.0, 0.0, 1.0]))
    return f, theta


def project(M: ArrayLike) -> np.ndarray:
    """Nearest rotation (Frobenius norm) to ``M`` (..., 3, 3): ``U diag(1, 1, det(U V^T)) V^T``."""
    M = np.asarray(M, dtype=float)
    U, _, Vt = np.linalg.svd(M)
    d = np.sign(np.linalg.det(U @ Vt))
    d = np.where(d == 0, 1.0, d)
    U = U.copy()
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def angle_deg(Ra: ArrayLike, Rb: ArrayLike) -> np.ndarray:
    """Geodesic angle (degrees) between rotations, ``arccos((trace(Ra^T Rb) - 1) / 2)``, batched."""
    Ra = np.asarray(Ra, dtype=float)
    Rb = np.asarray(Rb, dtype=float)
    c = (np.einsum("...ji,...ji->...", Ra, Rb) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def magnitude_deg(R: ArrayLike) -> np.ndarray:
    """Rotation angle (degrees) of ``R`` itself, accurate near 0 (scipy's quaternion route; :func:`angle_deg`
    uses ``arccos`` of the trace, whose resolution near 0 is ``sqrt(2 eps)`` rad = 1.2e-6 deg)."""
    R = np.asarray(R, dtype=float)
    lead = R.shape[:-2]
    return np.degrees(Rotation.from_matrix(R.reshape(-1, 3, 3)).magnitude()).reshape(lead)


def angle_between_deg(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Angle (degrees) between vectors along the last axis, batched; robust near 0 and 180 degrees."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    cr = np.linalg.norm(cross(a, b), axis=-1)
    dt = np.einsum("...i,...i->...", a, b)
    return np.degrees(np.arctan2(cr, dt))


def euler_xyz_deg(R: ArrayLike) -> np.ndarray:
    """Roll, pitch, yaw (degrees) of ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (fixed axes), (..., 3)."""
    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_euler("xyz", degrees=True)


def from_euler_xyz_deg(angles: ArrayLike) -> np.ndarray:
    """Inverse of :func:`euler_xyz_deg`: ``Rz(yaw) Ry(pitch) Rx(roll)`` from ``[roll, pitch, yaw]`` degrees."""
    return Rotation.from_euler("xyz", np.asarray(angles, dtype=float), degrees=True).as_matrix()


def quaternion_xyzw(R: ArrayLike) -> np.ndarray:
    """Unit quaternion ``[qx, qy, qz, qw]`` (scalar last, scipy's convention) of ``R``."""
    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()


def from_quaternion_xyzw(q: ArrayLike) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``[qx, qy, qz, qw]`` (inverse of :func:`quaternion_xyzw`)."""
    return Rotation.from_quat(np.asarray(q, dtype=float)).as_matrix()
