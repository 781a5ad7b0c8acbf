"""A simulated robot controller for the visual-control loop of Sec. V (the UP6 of Sec. VII, kinematics only).

The controller holds the true pose ``rH_e`` of the end-effector frame E in the robot frame W_r as a 4x4
homogeneous matrix (40). E's origin is the tool's end point (the tool centre point, TCP) and E's z axis
(``a``) is the tool's pointing direction, so "the position of the end effector" of Sec. V is the position of
the tool's end point, as a controller with a configured tool reports it.

A command ``rH_ec`` (47) is applied in W_r by left multiplication, ``rH_e <- rH_ec rH_e``: the rotation
``rR_ec`` acts about W_r's origin and the translation ``rT_e1 + rT_e2`` is added after it (this is the
convention under which the compensation (41) keeps the position fixed, see
:func:`study.control.offset_compensation`). A small seeded execution error (a random rotation of
``exec_noise_deg`` and translation of ``exec_noise_mm``, each Gaussian per axis) can be added to every move;
the measured pose read back (``measured``) is exact (joint encoders), or noisy with ``meas_noise_*``.
"""
from __future__ import annotations

import numpy as np
from study.errors import InputError
from study.geometry import so3


def pose_matrix(R: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Homogeneous ``[[R, T], [0, 1]]`` of (40)/(47)."""
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = T
    return H


def _check_pose(H: np.ndarray, name: str) -> np.ndarray:
    H = np.asarray(H, dtype=float)
    if H.shape != (4, 4) or not np.all(np.isfinite(H)):
        raise InputError(f"{name}: expected a finite 4x4 homogeneous matrix, got shape {H.shape}")
    try:
        so3.check_rotation(H[:3, :3], name)
    except InputError:
        raise InputError(f"{name}: the rotation block is not a proper rotation") from None
    return H


class SimulatedRobot:
    """Kinematic controller: ``measured() -> rH_em`` (40), ``apply(rH_ec)`` (47)."""

    def __init__(self, H0: np.ndarray, seed: int = 0, exec_noise_mm: float = 0.0, exec_noise_deg: float = 0.0,
                 meas_noise_mm: float = 0.0, meas_noise_deg: float = 0.0) -> None:
        for k, v in {"exec_noise_mm": exec_noise_mm, "exec_noise_deg": exec_noise_deg,
                     "meas_noise_mm": meas_noise_mm, "meas_noise_deg": meas_noise_deg}.items():
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"robot.{k}: expected a non-negative number, got {v!r}")
        self._H = _check_pose(H0, "robot start pose").copy()
        self._rng = np.random.default_rng(seed)
        self.exec_noise = (float(exec_noise_mm), float(exec_noise_deg))
        self.meas_noise = (float(meas_noise_mm), float(meas_noise_deg))
        self.moves = 0

    def _perturb(self, H: np.ndarray, mm: float, deg: float) -> np.ndarray:
        if mm == 0 and deg == 0:
            return H
        dR = so3.exp(np.radians(deg) * self._rng.normal(size=3))
        out = H.copy()
        out[:3, :3] = dR @ H[:3, :3]
        out[:3, 3] = H[:3, 3] + mm * self._rng.normal(size=3)
        return out

    @property
    def true_pose(self) -> np.ndarray:
        """Ground truth ``rH_e`` (for evaluation and rendering only; the controller never reads it)."""
        return self._H.copy()

    def measured(self) -> np.ndarray:
        """``rH_em`` (40) as read from the controller."""
        return self._perturb(self._H, *self.meas_noise)

    def apply(self, H_ec: np.ndarray) -> np.ndarray:
        """Execute one command ``rH_ec`` (47): ``rH_e <- rH_ec rH_e`` (plus execution noise); returns the new pose."""
        H_ec = _check_pose(H_ec, "command rH_ec")
        H = H_ec @ self._H
        H[:3, :3] = so3.project(H[:3, :3])  # re-orthonormalise against round-off drift
        self._H = self._perturb(H, *self.exec_noise)
        self.moves += 1
        return self._H.copy()
