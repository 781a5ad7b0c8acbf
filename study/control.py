"""The pose-based visual-control law of Sec. V (eqs. (36)-(47), (71)-(72)) and the position-based baseline.

Pure numpy functions of measured quantities: no rendering, no files, no state. Frames as in the paper:
W_r the robot frame, C_1 camera 1 (its axes parallel to W_r's, so ``1R_r`` is known by construction),
E the end effector (origin = the tool's end point, z axis ``a`` = the tool's pointing direction), W_o the
object. ``aRb`` maps vectors written in b into a. Lengths in mm, angles in radians unless named ``_deg``.
Rotations (``Rot(f, theta)`` of (38)) come from :mod:`study.geometry.so3`, the cross-ratio distance (43)-(44)
from :mod:`study.geometry.cross_ratio`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from study.errors import DegenerateGeometryError, InputError
from study.geometry.camera import back_project
from study.geometry.so3 import axis_angle, cross, rot

#: ``1R_r`` when C1's axes are parallel to W_r's (Sec. V-A): robot x is image right (x_c = x_r), robot z is
#: image up (y_c = -z_r), so C1 looks along robot +y (z_c = y_r). Columns: W_r's axes written in C1.
R_1R_ALIGNED = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

#: Desired end-effector orientation relative to the object for Experiment 1 (``oR_ed``): the tool's z axis
#: along the opposite of the object's normal ("approaches ... along the opposite direction of the surface
#: normal"), its x axis along the object's x axis (P2 -> P1), so its y axis is the object's -y.
R_OE_DESIRED = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class ControlSettings:
    """Parameters of the control law (the ``[control]`` table of ``scenes/experiment{1,2}.toml``).

    The paper's (Sec. VII-A): ``k_theta`` of (39), ``k_s_mm`` of (42) (a constant step length, READING-NOTES),
    ``constant_steps``, the PID gains ``Kp, Ki, Kd`` of (46) (diagonals) and the 25 mm ``step_limit_mm``. Ours,
    where the text is silent (documented in :mod:`study.experiments.visual_control`): the low-pass filter
    ``low_pass_alpha``/``filter_moved``, the "zero image motion" threshold ``r_zero_px``, the reach rule
    ``reach_px``, ``dir_min_px``, the stop tolerances ``theta_tol_deg``/``position_tol_mm`` and ``max_steps``.
    """

    k_theta: float = 0.4
    k_s_mm: float = 25.0
    constant_steps: int = 3
    Kp: tuple[float, float, float] = (0.3, 0.5, 0.5)
    Ki: tuple[float, float, float] = (0.0, 0.0, 0.0)
    Kd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    step_limit_mm: float = 25.0
    low_pass_alpha: float = 0.5
    filter_moved: bool = True
    r_zero_px: float = 0.5
    reach_px: float = 1.0
    dir_min_px: float = 0.0
    theta_tol_deg: float = 0.5
    position_tol_mm: float = 1.0
    max_steps: int = 80


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if not np.isfinite(v).all():
        raise InputError(f"{name}: contains a non-finite number")
    if (n < 1e-12).any():
        raise DegenerateGeometryError(f"{name}: zero-length vector has no direction")
    return v / n


def _rot(R: np.ndarray, name: str) -> np.ndarray:
    R = np.asarray(R, dtype=float)
    if R.shape[-2:] != (3, 3) or not np.isfinite(R).all():
        raise InputError(f"{name}: expected finite rotation matrices (..., 3, 3), got shape {R.shape}")
    return R


# --------------------------------------------------------------------------------------------- rotations
def pose_error(R_1r: np.ndarray, R_1ed: np.ndarray, R_rem: np.ndarray) -> np.ndarray:
    """Pose error ``rR_ea = (1R_r)^-1 1R_ed (rR_em)^-1`` of eq. (37), from (36) ``(1R_r)^-1 1R_ed = rR_ea rR_em``.

    ``R_1r`` is W_r's pose in C_1, ``R_1ed`` the desired end-effector pose in C_1, ``R_rem`` the measured
    end-effector pose in W_r. Batched over leading dimensions.
    """
    R_1r, R_1ed, R_rem = _rot(R_1r, "1R_r"), _rot(R_1ed, "1R_ed"), _rot(R_rem, "rR_em")
    return np.swapaxes(R_1r, -1, -2) @ R_1ed @ np.swapaxes(R_rem, -1, -2)


def step_rotation(R_rea: np.ndarray, k_theta: float, f_theta: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """One control step's pose adjustment ``rR_ec = Rot(rf, k_theta rtheta)``, eq. (39), ``0 < k_theta <= 1``;
    ``f_theta``: ``axis_angle(R_rea)`` when the caller has it already (the loops log ``rtheta``)."""
    if not (0.0 < k_theta <= 1.0):
        raise InputError(f"k_theta: expected 0 < k_theta <= 1, got {k_theta!r}")
    f, theta = axis_angle(R_rea) if f_theta is None else f_theta
    return rot(f, k_theta * theta)


def desired_pose(R_1o: np.ndarray, R_oed: np.ndarray = R_OE_DESIRED) -> np.ndarray:
    """Desired end-effector pose in C_1 "determined from 1R_o" (Sec. V-B): ``1R_ed = 1R_o oR_ed``."""
    return _rot(R_1o, "1R_o") @ _rot(R_oed, "oR_ed")


def rotation_from_edges(dirs_x: np.ndarray, dirs_y: np.ndarray) -> np.ndarray:
    """Object pose ``1R_o = [n o a]`` from measured side-line directions (Sec. IV-B2 and V-B).

    ``dirs_x (k, 3)`` are unit directions of the sides parallel to the object's x axis (P2 -> P1, P3 -> P4),
    ``dirs_y (k, 3)`` those parallel to its y axis (P4 -> P1, P3 -> P2). The means give ``n`` and ``o``, the
    normal is their vector product ``a = n x o`` (the text's "vector product of the two neighbor sidelines"),
    and the nearest rotation to ``[n o a]`` (polar decomposition) absorbs the measured non-orthogonality.
    """
    n = _unit(np.mean(_unit(dirs_x, "dirs_x").reshape(-1, 3), axis=0), "mean x direction")
    o = _unit(np.mean(_unit(dirs_y, "dirs_y").reshape(-1, 3), axis=0), "mean y direction")
    if abs(float(n @ o)) > np.cos(np.radians(30.0)):
        raise DegenerateGeometryError("object sides: the two side directions are nearly parallel")
    a = _unit(cross(n, o), "object normal")
    M = np.stack([n, o, a], axis=1)
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt


def direction_alignment(a_em: np.ndarray, a_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis and angle turning the tool direction ``a_em`` onto the desired direction ``a_r``, eq. (71).

    ``f = a_em x a_r / |a_em x a_r|``, ``theta = arccos(a_em . a_r)`` (computed with atan2, exact near 0).
    Parallel directions give ``theta = 0`` (axis ``[0, 0, 1]``); antiparallel ones have no defined axis and
    raise :class:`DegenerateGeometryError`.
    """
    a_em, a_r = _unit(a_em, "a_em"), _unit(a_r, "a_r")
    c = cross(a_em, a_r)
    s = np.linalg.norm(c, axis=-1)
    theta = np.arctan2(s, np.einsum("...i,...i->...", a_em, a_r))
    if np.any((s < 1e-9) & (theta > 1.0)):
        raise DegenerateGeometryError("tool direction: opposite to the desired direction, no rotation axis")
    f = np.where(s[..., None] > 1e-15, c / np.where(s > 1e-15, s, 1.0)[..., None], np.array([0.0, 0.0, 1.0]))
    return f, theta


def alignment_pose_error(R_1r: np.ndarray, a_em_1: np.ndarray, a_r_1: np.ndarray) -> np.ndarray:
    """Experiment 2's pose error in W_r: (72) ``1R_ed = Rot(1f, 1theta)`` applied to (37).

    Derivation: (72) is the rotation, in C_1, that turns the measured tool direction onto the desired one,
    so the desired pose is ``Rot(1f, 1theta) 1R_em`` with ``1R_em = 1R_r rR_em``. Substituting in (37),
    ``rR_ea = (1R_r)^-1 Rot(1f, 1theta) 1R_r rR_em (rR_em)^-1 = (1R_r)^-1 Rot(1f, 1theta) 1R_r``, i.e. the
    same rotation written in W_r: ``Rot((1R_r)^-1 1f, 1theta)``. The measured pose ``rR_em`` cancels.
    """
    R_1r = _rot(R_1r, "1R_r")
    f, theta = direction_alignment(a_em_1, a_r_1)
    return np.swapaxes(R_1r, -1, -2) @ rot(f, theta) @ R_1r


# --------------------------------------------------------------------------------------------- translation
def offset_compensation(R_rec: np.ndarray, T_rem: np.ndarray) -> np.ndarray:
    """Translation ``rT_e1`` that keeps the end effector's position fixed under the rotation ``rR_ec``, eq. (41).

    The command (47) acts in W_r by left multiplication (:class:`study.world.robot.SimulatedRobot`): the new
    position is ``rR_ec rT_em + rT_e1 + rT_e2``. "The position of the end effector is assumed to be fixed
    during the pose adjustment", so with ``rT_e2 = 0`` it must equal ``rT_em``, which gives
    ``rT_e1 = rT_em - rR_ec rT_em``. The printed (41), ``-rR_ec rT_em``, is this expression without the
    ``rT_em`` term (the paper's increment is relative to the current position); the test checks the
    position stays fixed.
    """
    R_rec = _rot(R_rec, "rR_ec")
    T = np.asarray(T_rem, dtype=float)
    return T - np.einsum("...ij,...j->...i", R_rec, T)


def constant_step(R_1r: np.ndarray, P_oe_1: np.ndarray, k_s: float) -> np.ndarray:
    """First steps' translation ``rT_e2 = k_s (1R_r)^-1 1P'_oe``, eq. (42).

    ``P_oe_1`` is the direction (normalised here to the unit ``1P'_oe``) from the end effector to the
    object in C_1. As in Sec. VII-A (``k_s = 25 mm``), ``k_s`` is a constant step length in mm, not the
    printed ``0 < k_s < 1`` factor (see READING-NOTES).
    """
    if not (np.isfinite(k_s) and k_s > 0):
        raise InputError(f"k_s: expected a positive step length (mm), got {k_s!r}")
    u = _unit(P_oe_1, "1P'_oe")
    return k_s * np.einsum("...ji,...j->...i", _rot(R_1r, "1R_r"), u)


def scale_distance(r_de: np.ndarray, r_e: np.ndarray, d_em: np.ndarray) -> np.ndarray:
    """Fall-back distance ``d_ed = d_em r_de / r_e`` from the image scale of a moved step (our addition).

    This is (43) in the limit of an affine camera (image lengths proportional to space lengths along the
    line, ``r = s d``), where the cross ratio reduces to a ratio of lengths; it holds well near the target,
    where the loop needs it: there the moves are so small that ``r_e`` sinks into the pixel noise and (43)
    has no valid estimate, yet the tool has not reached the target (``r_de`` is not zero). ``r_e, d_em``
    are those of the latest step with a usable image motion. Batched; ``r_e <= 0`` is bad input.
    """
    r_de, r_e, d_em = (np.asarray(x, dtype=float) for x in (r_de, r_e, d_em))
    if np.any(~(r_e > 0)) or np.any(~(d_em >= 0)) or np.any(~(r_de >= 0)):
        raise InputError("scale distance: need r_e > 0, d_em >= 0 and r_de >= 0")
    return d_em * r_de / r_e


def fuse_distances(d1: float, ok1: bool, d2: float, ok2: bool, reached: bool) -> float | None:
    """The fall-backs of Sec. V-B after (44): the mean of both cameras' estimates, the only valid one when one
    camera's moved image distance is zero, and 0 ("the end effector has reached the target") when both are.

    Deviation, documented: with both moved image distances zero the text's rule makes a loop that pauses
    once stop forever, so 0 is returned only when ``reached`` (the tool-to-target image distances ``r_de``
    are also near zero); otherwise ``None`` tells the caller to keep its previous (filtered) estimate.
    """
    if ok1 and ok2:
        return 0.5 * (float(d1) + float(d2))
    if ok1:
        return float(d1)
    if ok2:
        return float(d2)
    return 0.0 if reached else None


def low_pass(previous: float | None, value: float, alpha: float, moved: float = 0.0) -> float:
    """First-order low-pass filter of the cross-ratio distance (Sec. VII-A filters it; the filter is not
    specified), ``y_i = alpha max(y_{i-1} - moved, 0) + (1 - alpha) x_i``.

    ``moved`` is the distance the end effector moved toward the target since the previous sample
    (``d_em^i``, read from the controller): the previous estimate is carried forward to the current sample
    before it is averaged, so the filter smooths the noise without lagging behind the approach (with
    ``moved = 0`` it is the plain filter, whose lag makes the tool overshoot the target by
    ``alpha Kp d_em / (1 - alpha)``). The first sample passes unchanged.
    """
    if not (0.0 <= alpha < 1.0):
        raise InputError(f"low_pass alpha: expected 0 <= alpha < 1, got {alpha!r}")
    if not (np.isfinite(moved) and moved >= 0):
        raise InputError(f"low_pass moved: expected a non-negative distance, got {moved!r}")
    if not np.isfinite(value) or (previous is not None and not np.isfinite(previous)):
        raise InputError(f"low_pass: expected finite distances, got previous={previous!r}, value={value!r}")
    if previous is None:
        return float(value)
    return alpha * max(float(previous) - float(moved), 0.0) + (1.0 - alpha) * float(value)


def position_error(d_ed: float, R_1r: np.ndarray, P_oe_1: np.ndarray) -> np.ndarray:
    """Tool-to-target error in W_r, eq. (45): ``e_ed = d_ed (1R_r)^-1 1P'_oe`` (unit direction E -> W_o).

    The printed (45) writes ``1P'_eo``; the error must point from the tool to the target for (46) to move
    the tool toward it, and the text defines only ``1P'_oe`` (the unit vector from E to W_o, as in (42)).
    """
    if not (np.isfinite(d_ed) and d_ed >= 0):
        raise InputError(f"d_ed: expected a finite non-negative distance, got {d_ed!r}")
    return float(d_ed) * np.einsum("ji,j->i", _rot(R_1r, "1R_r"), _unit(P_oe_1, "1P'_oe"))


def _gain(K: np.ndarray, name: str) -> np.ndarray:
    K = np.asarray(K, dtype=float)
    if K.shape == (3,):
        K = np.diag(K)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise InputError(f"{name}: expected a 3x3 gain matrix or its diagonal (3,)")
    return K


def pid_step(errors: np.ndarray, Kp: np.ndarray, Ki: np.ndarray | None = None, Kd: np.ndarray | None = None) -> np.ndarray:
    """Approach step ``rT_e2 = Kp e^i + Ki sum_j e^j + Kd (e^i - e^{i-1})``, eq. (46).

    ``errors (n, 3)`` holds ``e_ed^1 .. e_ed^i`` (45) in W_r, the last row the current one. READING-NOTES:
    the printed derivative term's second row ``e_yed^i - e_zed^{i-1}`` is ``e_yed^i - e_yed^{i-1}``.
    With one sample the derivative term is zero.
    """
    e = np.asarray(errors, dtype=float)
    if e.ndim != 2 or e.shape[1] != 3 or e.shape[0] < 1 or not np.all(np.isfinite(e)):
        raise InputError(f"errors: expected a finite (n >= 1, 3) history, got shape {e.shape}")
    out = _gain(Kp, "Kp") @ e[-1]
    if Ki is not None:
        out = out + _gain(Ki, "Ki") @ e.sum(axis=0)
    if Kd is not None and e.shape[0] > 1:
        out = out + _gain(Kd, "Kd") @ (e[-1] - e[-2])
    return out


def limit_step(T: np.ndarray, max_norm: float) -> np.ndarray:
    """Scale the translation so that its length is at most ``max_norm`` (Sec. VII: "limited to 25 mm")."""
    if not (np.isfinite(max_norm) and max_norm > 0):
        raise InputError(f"step limit: expected a positive length, got {max_norm!r}")
    T = np.asarray(T, dtype=float)
    n = np.linalg.norm(T, axis=-1, keepdims=True)
    return T * np.minimum(1.0, max_norm / np.where(n > 0, n, 1.0))


def command(R_rec: np.ndarray, T_e1: np.ndarray, T_e2: np.ndarray) -> np.ndarray:
    """One step's adjustment ``rH_ec = [[rR_ec, rT_e1 + rT_e2], [0, 1]]``, eq. (47)."""
    H = np.eye(4)
    H[:3, :3] = _rot(R_rec, "rR_ec")
    H[:3, 3] = np.asarray(T_e1, dtype=float) + np.asarray(T_e2, dtype=float)
    if not np.all(np.isfinite(H)):
        raise InputError("command: non-finite translation")
    return H


# --------------------------------------------------------------------------------------------- baseline
def triangulate(uv1: np.ndarray, uv2: np.ndarray, K1: np.ndarray, K2: np.ndarray, R1: np.ndarray, t1: np.ndarray,
                R2: np.ndarray, t2: np.ndarray, min_angle_deg: float = 0.5) -> np.ndarray:
    """Stereo point reconstruction for the position-based baseline [2]: the midpoint of the two rays.

    Cameras map ``x_c = R x + t`` (2) with intrinsics ``K = [kx, ky, u0, v0]`` (1); the ray of camera j is
    ``X = c_j + s d_j`` with ``c_j = -R_j^T t_j`` and ``d_j = R_j^T M_in^-1 [u, v, 1]``. The point minimising
    the squared distances to both rays solves ``sum_j (I - d_j d_j^T) X = sum_j (I - d_j d_j^T) c_j``.
    Points ``(..., 2)`` in each image give ``(..., 3)`` in the common frame; rays closer than
    ``min_angle_deg`` to parallel raise :class:`DegenerateGeometryError`.
    """
    sys_A = 0.0
    sys_b = 0.0
    dirs = []
    for uv, K, R, t in ((uv1, K1, R1, t1), (uv2, K2, R2, t2)):
        R = _rot(R, "camera R")
        c = -R.T @ np.asarray(t, dtype=float)
        d = _unit(back_project(uv, K) @ R, "ray")  # rows: R^T ray
        P = np.eye(3) - d[..., :, None] * d[..., None, :]
        sys_A = sys_A + P
        sys_b = sys_b + P @ c
        dirs.append(d)
    ang = np.degrees(np.arccos(np.clip(np.abs(np.einsum("...i,...i->...", dirs[0], dirs[1])), 0.0, 1.0)))
    if np.any(ang < min_angle_deg):
        raise DegenerateGeometryError(f"triangulation: rays within {min_angle_deg} deg of parallel")
    return np.linalg.solve(sys_A, sys_b[..., None])[..., 0]


def position_based_step(tip_r: np.ndarray, base_r: np.ndarray, target_r: np.ndarray, normal_r: np.ndarray,
                        T_rem: np.ndarray, k_theta: float, Kp: np.ndarray, step_limit_mm: float) -> tuple[np.ndarray, dict]:
    """One step of the position-based baseline [2] for Experiment 2, all in W_r from stereo reconstruction.

    The tool direction ``a_em = (tip - base)/|.|`` is turned toward ``a_r = -normal`` (pointing into the
    object) by ``k_theta`` of the angle of (71) about the tool's end point ((39), (41) with the controller's
    ``rT_em``); the translation is ``Kp (target - tip)`` limited to ``step_limit_mm``. Returns ``rH_ec`` (47)
    and the quantities logged.
    """
    tip_r, base_r, target_r = (np.asarray(x, dtype=float) for x in (tip_r, base_r, target_r))
    a_em = _unit(tip_r - base_r, "tool direction")
    a_r = -_unit(normal_r, "object normal")
    f, theta = direction_alignment(a_em, a_r)
    if not (0.0 < k_theta <= 1.0):
        raise InputError(f"k_theta: expected 0 < k_theta <= 1, got {k_theta!r}")
    R_ec = rot(f, k_theta * theta)
    e = target_r - tip_r
    T_e2 = limit_step(_gain(Kp, "Kp") @ e, step_limit_mm)
    H = command(R_ec, offset_compensation(R_ec, T_rem), T_e2)
    return H, {"theta": float(theta), "e": e, "distance": float(np.linalg.norm(e)), "a_em": a_em}
