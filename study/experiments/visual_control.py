"""Experiments 1 and 2 of Sec. VII in simulation: the scene, the start-up calibration, and the control loops.

Set-up (scenes/experiment{1,2}.toml, parsed by :mod:`study.world.specs` into a
:class:`study.world.workcell.ExperimentSpec`; the paper prints no geometry, every number there is a documented
choice): the robot frame W_r has its origin at the robot base and z up (mm). Camera C1 sits ~2 m in front
of the work area with its axes parallel to W_r (Sec. V-A), so ``1R_r`` is known by construction
(:data:`study.control.R_1R_ALIGNED`); C2 looks at the work area from ~40 deg to the side. The object is a white
rectangular frame (its rectangle P1..P4 of Fig. 1, half-sides a, b); the tool is a colored rectangle
(Experiment 1) or a bar (Experiment 2) whose end point is the origin of the end-effector frame E.

Pose-based loop (Sec. V), :func:`run_pose_based`: at start-up each camera is self-calibrated from a
seeded sequence of rectangle views with :func:`study.geometry.calibration.calibrate` (model 4) and ``1R2`` is
computed from the object's parallels (:func:`study.geometry.pose.rotation_from_rectangle`,
:func:`study.geometry.pose.relative_rotation`); nothing else is known to the controller (no extrinsics, no metric
information). At each step the observer's image features give the object's pose ``1R_o`` from its side
lines (Sec. IV-B), the unit direction ``1P'_oe`` from the tool point to the object's centre, and (from the
third sample on) the cross-ratio distance (43)-(44); the end effector's pose comes from the simulated
controller (:class:`study.world.robot.SimulatedRobot`). The first ``constant_steps`` steps use (39), (42), (47),
the following ones (39), (45)-(46), (47) with the low-pass filtered distance and the 25 mm step limit.
Choices where the text is silent (all in the spec's ``[control]`` table):

* an image motion below ``r_zero_px`` counts as "zero" in the fall-backs of (43); when neither camera gives
  an estimate, the distance is 0 ("reached") only if the tool-to-target image distances are below
  ``reach_px`` in both images, else the image scale of the last usable step gives it
  (:func:`study.control.scale_distance`), so a loop that pauses once does not stop forever;
* the filter is first order with ``low_pass_alpha``, the previous estimate carried forward by the distance
  moved (``filter_moved``, :func:`study.control.low_pass`), which removes the overshoot a lagging filter
  causes at the end;
* the loop stops ("converged") at the first step with a zero distance and an estimated pose error below
  ``theta_tol_deg``, or after ``max_steps``.

Position-based baseline ([2], Experiment 2), :func:`run_position_based`: both cameras fully calibrated
(intrinsics and extrinsics in W_r, with seeded calibration errors), the tool's base and tip and the
object's corners triangulated at every step, the same ``k_theta``, ``Kp`` and step limit.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from study import control as ctl
from study.control import R_1R_ALIGNED
from study.errors import DegenerateGeometryError, InputError
from study.geometry.calibration import calibrate
from study.geometry.camera import Intrinsics
from study.geometry.cross_ratio import cross_ratio_solve, image_distances
from study.geometry.pose import line_direction, rectangle_lines, relative_rotation, rotation_from_rectangle
from study.geometry.refine import refine
from study.geometry.so3 import angle_between_deg, angle_deg, axis_angle, cross, euler_xyz_deg, quaternion_xyzw, rot
from study.io import finite_or_null, write_csv, write_json
from study.world.observers import AnalyticObserver, RenderedObserver, diagonal_centre
from study.world.robot import SimulatedRobot
from study.world.sampling import ViewSampling, sample_rectangle_views
from study.world.specs import load_spec
from study.world.workcell import ExperimentSpec, WorkCell

#: The scene specs of Experiments 1 and 2 (shipped with the package, ``scenes/experiment{1,2}.toml``).
EXPERIMENT_SPECS = {1: "experiment1", 2: "experiment2"}


def load_experiment(number: int) -> ExperimentSpec:
    """The :class:`ExperimentSpec` of Experiment ``number`` (1 or 2) from its shipped scene spec."""
    if isinstance(number, bool) or number not in EXPERIMENT_SPECS:
        raise InputError(f"experiment: expected 1 or 2, got {number!r}")
    return load_spec(EXPERIMENT_SPECS[number])


# ------------------------------------------------------------------------------------------ run options
@dataclass(frozen=True)
class RunConfig:
    """What varies between runs of one spec (seeds, noise, calibration errors, observer)."""

    seed: int
    noise_px: float
    observer: str = "analytic"  # "analytic" | "rendered"
    #: None: the pose-based loop self-calibrates; a number: both methods use the true intrinsics with this
    #: relative error (kx, ky scaled by 1 + e g, u0, v0 shifted by e kx g, g ~ N(0, 1) per parameter)
    intrinsic_error: float | None = None
    baseline_intrinsic_error: float | None = None  # None: the spec's nominal
    extrinsic_deg: float | None = None  # baseline's extrinsic rotation error (None: nominal)
    extrinsic_mm: float | None = None
    c1_misalignment_deg: float = 0.0  # pose-based: C1 rotated by this from W_r's axes (1R_r assumed aligned)
    record_images: bool = False
    #: point-correspondence error (px): every camera-2 point is moved along its own image line by N(0, this) (a
    #: point of the same line, not the same point). The pose-based loop uses such points only as points on lines
    #: (30)-(35); the baseline triangulates them as matched points (object corners along an edge, bar ends along the bar)
    match_error_px: float = 0.0


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(stream)])


def along_lines(segments: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Image segments ``(n, 2, 2)`` with each end point moved along its segment's line by ``N(0, sigma)`` px."""
    s = np.asarray(segments, dtype=float)
    d = s[:, 1] - s[:, 0]
    u = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    return s + rng.normal(0.0, sigma, s.shape[:2])[..., None] * u[:, None, :]


def along_edges(corners: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Quadrilateral corners ``(4, 2)``, corner i moved along the edge to corner i+1 by ``N(0, sigma)`` px."""
    c = np.asarray(corners, dtype=float)
    d = np.roll(c, -1, axis=0) - c
    u = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    return c + rng.normal(0.0, sigma, 4)[:, None] * u


def perturb_intrinsics(K: Intrinsics, rel: float, rng: np.random.Generator) -> Intrinsics:
    """Calibration error model: ``kx, ky`` times ``1 + rel g``, ``u0, v0`` plus ``rel kx g`` px."""
    g = rng.normal(size=4)
    return Intrinsics(K.kx * (1 + rel * g[0]), K.ky * (1 + rel * g[1]), K.u0 + rel * K.kx * g[2],
                      K.v0 + rel * K.kx * g[3])


def _random_rotation(deg: float, rng: np.random.Generator) -> np.ndarray:
    ax = rng.normal(size=3)
    return rot(ax / np.linalg.norm(ax), np.radians(deg))


def _random_vector(mm: float, rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return mm * v / np.linalg.norm(v)


def true_scene(spec: ExperimentSpec, cfg: RunConfig) -> WorkCell:
    """The scene of one run: C1 physically misaligned by ``cfg.c1_misalignment_deg`` (about its centre)."""
    if cfg.c1_misalignment_deg <= 0:
        return spec.scene
    c1 = spec.scene.cameras[0]
    dR = _random_rotation(cfg.c1_misalignment_deg, _rng(cfg.seed, 7))
    R = dR @ c1.R
    c1m = c1.moved(R, -R @ c1.center)
    return replace(spec.scene, cameras=(c1m, spec.scene.cameras[1]))


def make_observer(scene: WorkCell, cfg: RunConfig):
    if cfg.observer == "analytic":
        return AnalyticObserver(scene, cfg.noise_px, int(_rng(cfg.seed, 1).integers(2**31)))
    if cfg.observer == "rendered":
        return RenderedObserver(scene, cfg.noise_px, int(_rng(cfg.seed, 1).integers(2**31)))
    raise InputError(f"observer: expected 'analytic' or 'rendered', got {cfg.observer!r}")


@functools.lru_cache(maxsize=512)
def _calibration_views(seed: int, j: int, K: Intrinsics, image_size: tuple[int, int], a: float, b: float,
                       vs: ViewSampling) -> tuple[np.ndarray, np.ndarray]:
    """The poses of camera j's start-up calibration views (a pure function of its seed: cached, read-only)."""
    R, t = sample_rectangle_views(_rng(seed, 100 + j), vs.count, K, image_size, a, b, vs)
    R.setflags(write=False)
    t.setflags(write=False)
    return R, t


@functools.lru_cache(maxsize=512)
def _calibrated(corners: bytes, shape: tuple[int, ...], with_refine: bool) -> tuple[Intrinsics, Intrinsics, int]:
    """``(closed form, estimate, views used)`` of model 4 from the corners (their bytes: a pure function of them,
    cached; the studies' cells that differ only in the control loop calibrate the same seeded views)."""
    c = np.frombuffer(corners, dtype=float).reshape(shape)
    res = calibrate(c, model=4)
    K = refine(c, res, model=4).intrinsics if with_refine else res.intrinsics
    return res.intrinsics, K, len(res.views_used)


def self_calibrate(spec: ExperimentSpec, scene: WorkCell, observer, j: int, seed: int) -> tuple[Intrinsics, dict]:
    """Camera j's intrinsics from a seeded sequence of rectangle views (Sec. III, model 4). The observer draws the
    views' corners (and its noise) every time; the poses and the calibration of the same corners are computed once
    (:func:`_calibration_views`, :func:`_calibrated`)."""
    cam = scene.cameras[j]
    a, b = spec.calib_half
    vs = ViewSampling(count=spec.calib_views, distance_mm=spec.calib_distance_mm, tilt_deg=spec.calib_tilt_deg,
                      roll_deg=spec.calib_roll_deg)
    R, t = _calibration_views(int(seed), j, cam.intrinsics, tuple(scene.image_size), a, b, vs)
    corners = np.ascontiguousarray(observer.calibration_corners(j, R, t, a, b), dtype=float)
    K_cf, K, used = _calibrated(corners.tobytes(), corners.shape, bool(spec.calib_refine))
    info = {"camera": cam.name, "views": spec.calib_views, "views_used": used,
            "closed_form": K_cf.as_dict(), "truth": cam.intrinsics.as_dict(), "estimated": K.as_dict()}
    return K, info


def _mean_object(observer, H: np.ndarray, frames: int) -> list[np.ndarray]:
    acc: list[list[np.ndarray]] = [[], []]
    for _ in range(frames):
        obs = observer.observe(H)
        for j in range(2):
            if obs[j]["object"] is not None:
                acc[j].append(obs[j]["object"])
    for j in range(2):
        if not acc[j]:
            raise DegenerateGeometryError(f"start-up: the object is not visible in camera {j + 1}")
    return [np.mean(a, axis=0) for a in acc]


# ------------------------------------------------------------------------------------------- the loops
def _truth_row(scene: WorkCell, H: np.ndarray, number: int) -> dict:
    """The truth columns of one step; the Euler angles and the quaternion are placeholders (NaN) that
    :func:`_fill_rotations` fills for all steps at once (one batched conversion instead of three per step)."""
    T, R = H[:3, 3], H[:3, :3]
    rpy = drpy = q = (np.nan,) * 4
    d_vec = scene.object_center - T
    dist = float(np.linalg.norm(d_vec))
    if number == 1:
        ori = float(angle_deg(R, scene.desired_R))
    else:
        ori = float(angle_between_deg(R[:, 2], scene.desired_R[:, 2]))
    row = {"x_mm": T[0], "y_mm": T[1], "z_mm": T[2], "roll_deg": rpy[0], "pitch_deg": rpy[1], "yaw_deg": rpy[2],
           "desired_roll_deg": drpy[0], "desired_pitch_deg": drpy[1], "desired_yaw_deg": drpy[2],
           "true_distance_mm": dist, "position_error_mm": dist, "orientation_error_deg": ori,
           "tool_dir_x": R[0, 2], "tool_dir_y": R[1, 2], "tool_dir_z": R[2, 2],
           "true_dir_x": d_vec[0] / max(dist, 1e-12), "true_dir_y": d_vec[1] / max(dist, 1e-12),
           "true_dir_z": d_vec[2] / max(dist, 1e-12), "qx": q[0], "qy": q[1], "qz": q[2], "qw": q[3]}
    return row


def _fill_rotations(rows: list[dict], scene: WorkCell, R_true: list[np.ndarray],
                    R_est_desired: list[np.ndarray] | None = None) -> None:
    """Fill the rotation columns of :func:`_truth_row` (and ``est_desired_*`` of the pose-based loop) from
    the steps' rotations, batched (scipy's batched conversion gives the same bits as one call per step)."""
    if not rows:
        return
    rpy = euler_xyz_deg(np.array(R_true))
    q = quaternion_xyzw(np.array(R_true))
    drpy = euler_xyz_deg(scene.desired_R)
    erpy = None if R_est_desired is None else euler_xyz_deg(np.array(R_est_desired))
    for k, row in enumerate(rows):
        row.update({"roll_deg": rpy[k, 0], "pitch_deg": rpy[k, 1], "yaw_deg": rpy[k, 2],
                    "desired_roll_deg": drpy[0], "desired_pitch_deg": drpy[1], "desired_yaw_deg": drpy[2],
                    "qx": q[k, 0], "qy": q[k, 1], "qz": q[k, 2], "qw": q[k, 3]})
        if erpy is not None:
            row.update({"est_desired_roll_deg": erpy[k, 0], "est_desired_pitch_deg": erpy[k, 1],
                        "est_desired_yaw_deg": erpy[k, 2]})


@dataclass
class RunResult:
    method: str
    rows: list[dict]
    summary: dict
    final_H: np.ndarray
    start_H: np.ndarray


def _summary(method: str, rows: list[dict], converged: bool, cfg: RunConfig, obs_name: str, extra: dict) -> dict:
    last = rows[-1]
    return {"method": method, "converged": bool(converged), "steps": int(last["step"]),
            "final_position_error_mm": float(last["position_error_mm"]),
            "final_orientation_error_deg": float(last["orientation_error_deg"]),
            "final_estimated_distance_mm": float(last["est_distance_mm"]),
            "observer": obs_name, "seed": int(cfg.seed), "noise_px": float(cfg.noise_px), **extra}


def _observe_step(robot, observer, last_obj: list) -> tuple[np.ndarray, list[dict], np.ndarray]:
    """One sampling of the loop: the true pose (for the truth columns only), both cameras' observations,
    the pose the robot controller reports (40); ``last_obj`` keeps each camera's last seen object corners
    (the object may be hidden by the tool near the end)."""
    H_true = robot.true_pose
    obs = observer.observe(H_true)
    for j in range(2):
        if obs[j]["object"] is not None:
            last_obj[j] = obs[j]["object"]
    return H_true, obs, robot.measured()


def run_pose_based(spec: ExperimentSpec, cfg: RunConfig, observer=None) -> RunResult:
    """The pose-based scheme of Sec. V for Experiment 1 (rectangle tool) or 2 (bar, (71)-(72))."""
    c = spec.control
    scene = true_scene(spec, cfg)
    own = observer is None
    if own:
        observer = make_observer(scene, cfg)
    try:
        robot = SimulatedRobot(spec.start_H, seed=int(_rng(cfg.seed, 2).integers(2**31)),
                               exec_noise_mm=spec.exec_noise_mm, exec_noise_deg=spec.exec_noise_deg)
        # ---- start-up: intrinsics, 1R2 from the object's parallels; 1R_r by construction (C1 aligned)
        calib: list[dict] = []
        if cfg.intrinsic_error is None:
            Ks = []
            for j in range(2):
                K, info = self_calibrate(spec, scene, observer, j, cfg.seed)
                Ks.append(K)
                calib.append(info)
        else:
            Ks = [perturb_intrinsics(cam.intrinsics, cfg.intrinsic_error, _rng(cfg.seed, 10 + j)) for j, cam in enumerate(scene.cameras)]
            calib = [{"camera": cam.name, "estimated": K.as_dict(), "truth": cam.intrinsics.as_dict(), "perturbed": cfg.intrinsic_error}
                     for cam, K in zip(scene.cameras, Ks)]
        K1, K2 = Ks
        obj0 = _mean_object(observer, robot.true_pose, spec.r12_frames)
        R_12 = relative_rotation(rotation_from_rectangle(obj0[0], K1), rotation_from_rectangle(obj0[1], K2))
        R_12_true = scene.cameras[0].R @ scene.cameras[1].R.T
        R_1r = R_1R_ALIGNED
        # ---- loop
        rows: list[dict] = []
        R_trues: list[np.ndarray] = []
        R_est_desired: list[np.ndarray] = []
        hist_uv: list[list[np.ndarray]] = [[], []]
        hist_T: list[np.ndarray] = []
        errors: list[np.ndarray] = []
        scale: list[tuple[float, float] | None] = [None, None]
        last_obj = [obj0[0], obj0[1]]
        P_oe = None
        R_1o = None
        a_em = None
        d_f: float | None = None
        converged = False
        Kp, Ki, Kd = (np.diag(np.asarray(k, dtype=float)) for k in (c.Kp, c.Ki, c.Kd))
        use_i = any(c.Ki) or any(c.Kd)
        degenerate = 0
        match_rng = _rng(cfg.seed, 60)
        for i in range(c.max_steps + 1):
            H_true, obs, H_em = _observe_step(robot, observer, last_obj)
            if obs[0]["tool"] is None or obs[1]["tool"] is None:
                raise DegenerateGeometryError(f"step {i}: the tool is not visible in camera "
                                              f"{1 if obs[0]['tool'] is None else 2}")
            tool = [obs[0]["tool"], obs[1]["tool"]]
            centre = [diagonal_centre(last_obj[0]), diagonal_centre(last_obj[1])]
            # object pose 1R_o from its side lines (Sec. IV-B, V-B)
            lx1, ly1 = rectangle_lines(last_obj[0])
            lx2, ly2 = rectangle_lines(last_obj[1])
            # every space line of this step in one batched call of Sec. IV-B's (30)-(35): the object's two
            # +X and two +Y sides, the tool point -> object centre line, and the bar (Experiment 2)
            pts1 = [lx1, ly1, np.stack([tool[0], centre[0]])[None]]
            pts2 = [lx2, ly2, np.stack([tool[1], centre[1]])[None]]
            if spec.number == 2:
                pts1.append(obs[0]["bar"][None])
                pts2.append(obs[1]["bar"][None])
            P1, P2 = np.concatenate(pts1), np.concatenate(pts2)
            if cfg.match_error_px > 0:
                P2 = along_lines(P2, cfg.match_error_px, match_rng)
            try:
                dirs = line_direction(P1, P2, K1, K2, R_12)
            except DegenerateGeometryError:  # find which ones: keep the previous value of those
                degenerate += 1
                dirs = [None] * len(P1)
                for k in range(len(P1)):
                    try:
                        dirs[k] = line_direction(P1[k], P2[k], K1, K2, R_12)
                    except DegenerateGeometryError:
                        pass
            if all(dirs[k] is not None for k in range(4)):
                R_1o = ctl.rotation_from_edges(np.stack(dirs[0:2]), np.stack(dirs[2:4]))
            elif R_1o is None:
                raise DegenerateGeometryError(f"step {i}: the object's sides give no direction (Sec. VII-B)")
            r_de = [float(np.linalg.norm(centre[j] - tool[j])) for j in range(2)]
            dir_held = P_oe is not None and min(r_de) < c.dir_min_px
            if dirs[4] is not None and not dir_held:
                # direction from the tool point to the object's centre; when the two points nearly coincide in
                # one image, that camera's interpretation plane is set by the pixel noise: keep the last one
                P_oe = dirs[4]
            elif P_oe is None:
                raise DegenerateGeometryError(f"step {i}: the tool-to-object line gives no direction")
            # pose error (37)-(38)
            if spec.number == 1:
                R_rea = ctl.pose_error(R_1r, ctl.desired_pose(R_1o), H_em[:3, :3])
            else:
                if dirs[5] is not None:
                    a_em = dirs[5]
                elif a_em is None:
                    raise DegenerateGeometryError(f"step {i}: the bar gives no direction")
                R_rea = ctl.alignment_pose_error(R_1r, a_em, -R_1o[:, 2])
            f_theta = axis_angle(R_rea)
            theta = f_theta[1]
            R_ec = ctl.step_rotation(R_rea, c.k_theta, f_theta)
            T_em = H_em[:3, 3]
            T_e1 = ctl.offset_compensation(R_ec, T_em)
            # distance (43)-(44) with the fall-backs, low-pass filtered
            for j in range(2):
                hist_uv[j].append(tool[j])
            hist_T.append(T_em.copy())
            d_raw = None
            source = "none"
            d_cams = [0.0, 0.0]
            ok_cams = [False, False]
            if i >= 2:
                d_em_prev = float(np.linalg.norm(hist_T[-2] - hist_T[-3]))
                d_em = float(np.linalg.norm(hist_T[-1] - hist_T[-2]))
                for j in range(2):
                    r_prev, r_cur, rde = image_distances(hist_uv[j][-3], hist_uv[j][-2], hist_uv[j][-1], centre[j])
                    dj, okj = cross_ratio_solve(d_em_prev, d_em, r_prev, r_cur, rde)
                    ok_cams[j] = bool(okj) and r_prev >= c.r_zero_px and r_cur >= c.r_zero_px
                    d_cams[j] = float(dj)
                    if r_cur >= c.r_zero_px and d_em > 0:
                        scale[j] = (r_cur, d_em)
                reached = all(r < c.reach_px for r in r_de)
                d_raw = ctl.fuse_distances(d_cams[0], ok_cams[0], d_cams[1], ok_cams[1], reached)
                source = "reached" if d_raw == 0.0 else ("cross_ratio" if d_raw is not None else "none")
                if d_raw is None and any(s is not None for s in scale):
                    # (43) has no estimate but the target is not reached: the image scale of the last usable step
                    d_raw = float(np.mean([ctl.scale_distance(r_de[j], *scale[j]) for j in range(2) if scale[j] is not None]))
                    source = "scale"
                if d_raw is not None:
                    moved = d_em if c.filter_moved else 0.0
                    d_f = 0.0 if d_raw == 0.0 else ctl.low_pass(d_f, d_raw, c.low_pass_alpha, moved)
            # translation: (42) for the first steps, then (45)-(46); step limit
            phase = "constant" if (i < c.constant_steps or d_f is None) else "pid"
            if phase == "constant":
                T_e2 = ctl.constant_step(R_1r, P_oe, c.k_s_mm)
            else:
                errors.append(ctl.position_error(d_f, R_1r, P_oe))
                T_e2 = ctl.pid_step(np.array(errors), Kp, Ki if use_i else None, Kd if use_i else None)
            T_e2 = ctl.limit_step(T_e2, c.step_limit_mm)
            done = phase == "pid" and d_f == 0.0 and np.degrees(theta) < c.theta_tol_deg
            dir_r = R_1r.T @ P_oe
            row = {"step": i, "method": "pose_based", **_truth_row(scene, H_true, spec.number),
                   "est_distance_mm": d_f if d_f is not None else np.nan,
                   "raw_distance_mm": d_raw if d_raw is not None else np.nan,
                   "distance_c1_mm": d_cams[0] if ok_cams[0] else np.nan,
                   "distance_c2_mm": d_cams[1] if ok_cams[1] else np.nan,
                   "image_distance_c1_px": r_de[0], "image_distance_c2_px": r_de[1],
                   "est_dir_x": dir_r[0], "est_dir_y": dir_r[1], "est_dir_z": dir_r[2],
                   "est_theta_deg": float(np.degrees(theta)), "phase": phase, "distance_source": source, "direction_held": bool(dir_held),
                   "step_mm": float(np.linalg.norm(T_e2)) if not done else 0.0}
            R_trues.append(H_true[:3, :3].copy())
            R_est_desired.append(R_1r.T @ ctl.desired_pose(R_1o))
            row.update({"est_desired_roll_deg": np.nan, "est_desired_pitch_deg": np.nan, "est_desired_yaw_deg": np.nan})
            rows.append(row)
            if done:
                converged = True
                break
            if i == c.max_steps:
                break
            robot.apply(ctl.command(R_ec, T_e1, T_e2))
        _fill_rotations(rows, scene, R_trues, R_est_desired)
        extra = {"calibration": calib, "R_12_error_deg": float(angle_deg(R_12, R_12_true)),
                 "degenerate_measurements": degenerate,
                 "feature_failures": dict(getattr(observer, "failures", {}))}
        summ = _summary("pose_based", rows, converged, cfg, observer.name, extra)
        return RunResult("pose_based", rows, summ, robot.true_pose, spec.start_H)
    finally:
        if own:
            observer.close()


def run_position_based(spec: ExperimentSpec, cfg: RunConfig, observer=None) -> RunResult:
    """The position-based baseline of [2]: calibrated stereo, triangulated tool and target, same limits."""
    c = spec.control
    scene = spec.scene  # the baseline calibrates C1's pose, so its physical alignment plays no role
    if spec.number != 2:
        raise InputError("position-based baseline: defined for Experiment 2 (bar tool) only")
    own = observer is None
    if own:
        observer = make_observer(scene, cfg)
    try:
        robot = SimulatedRobot(spec.start_H, seed=int(_rng(cfg.seed, 3).integers(2**31)),
                               exec_noise_mm=spec.exec_noise_mm, exec_noise_deg=spec.exec_noise_deg)
        ie = cfg.baseline_intrinsic_error if cfg.baseline_intrinsic_error is not None else (
            cfg.intrinsic_error if cfg.intrinsic_error is not None else spec.baseline_intrinsic_rel)
        ed = spec.baseline_extrinsic_deg if cfg.extrinsic_deg is None else cfg.extrinsic_deg
        em = spec.baseline_extrinsic_mm if cfg.extrinsic_mm is None else cfg.extrinsic_mm
        cams = []
        for j, cam in enumerate(scene.cameras):
            K = perturb_intrinsics(cam.intrinsics, ie, _rng(cfg.seed, 20 + j))
            dR = _random_rotation(ed, _rng(cfg.seed, 30 + j)) if ed > 0 else np.eye(3)
            R = dR @ cam.R
            ctr = cam.center + (_random_vector(em, _rng(cfg.seed, 40 + j)) if em > 0 else 0.0)
            cams.append((K.array, R, -R @ ctr))
        (K1, R1, t1), (K2, R2, t2) = cams
        rows: list[dict] = []
        R_trues: list[np.ndarray] = []
        last_obj = [None, None]
        converged = False
        match_rng = _rng(cfg.seed, 60)
        for i in range(c.max_steps + 1):
            H_true, obs, H_em = _observe_step(robot, observer, last_obj)
            if last_obj[0] is None or last_obj[1] is None:
                raise DegenerateGeometryError("position-based: the object is not visible at the start")
            if obs[0]["bar"] is None or obs[1]["bar"] is None:
                raise DegenerateGeometryError(f"step {i}: the bar is not visible")
            obj2, bar2 = last_obj[1], obs[1]["bar"]
            if cfg.match_error_px > 0:  # a point of the same edge / bar in camera 2, not the same point
                obj2 = along_edges(obj2, cfg.match_error_px, match_rng)
                bar2 = along_lines(bar2[None], cfg.match_error_px, match_rng)[0]
            P = ctl.triangulate(last_obj[0], obj2, K1, K2, R1, t1, R2, t2)
            bar = ctl.triangulate(obs[0]["bar"], bar2, K1, K2, R1, t1, R2, t2)
            normal = cross(P[0] - P[1], P[0] - P[3])
            centre = P.mean(axis=0)
            H, info = ctl.position_based_step(bar[1], bar[0], centre, normal, H_em[:3, 3], c.k_theta,
                                              np.asarray(c.Kp), c.step_limit_mm)
            done = info["distance"] < c.position_tol_mm and np.degrees(info["theta"]) < c.theta_tol_deg
            e_r = info["e"] / max(info["distance"], 1e-12)
            row = {"step": i, "method": "position_based", **_truth_row(scene, H_true, spec.number),
                   "est_distance_mm": info["distance"], "raw_distance_mm": info["distance"],
                   "distance_c1_mm": np.nan, "distance_c2_mm": np.nan,
                   "image_distance_c1_px": float(np.linalg.norm(obs[0]["tool"] - np.mean(last_obj[0], axis=0))),
                   "image_distance_c2_px": float(np.linalg.norm(obs[1]["tool"] - np.mean(last_obj[1], axis=0))),
                   "est_dir_x": e_r[0], "est_dir_y": e_r[1], "est_dir_z": e_r[2],
                   "est_theta_deg": float(np.degrees(info["theta"])), "phase": "position", "distance_source": "stereo", "direction_held": False,
                   "step_mm": float(np.linalg.norm(H[:3, 3] - (np.eye(3) - H[:3, :3]) @ H_em[:3, 3])) if not done else 0.0,
                   "est_desired_roll_deg": np.nan, "est_desired_pitch_deg": np.nan, "est_desired_yaw_deg": np.nan}
            R_trues.append(H_true[:3, :3].copy())
            rows.append(row)
            if done:
                converged = True
                break
            if i == c.max_steps:
                break
            robot.apply(H)
        _fill_rotations(rows, scene, R_trues)
        extra = {"calibration": {"intrinsic_rel_error": ie, "extrinsic_deg": ed, "extrinsic_mm": em},
                 "feature_failures": dict(getattr(observer, "failures", {}))}
        summ = _summary("position_based", rows, converged, cfg, observer.name, extra)
        return RunResult("position_based", rows, summ, robot.true_pose, spec.start_H)
    finally:
        if own:
            observer.close()


SETTINGS_IDS = ("k_theta", "k_s_mm", "Kp", "step_limit_mm")


def settings_dict(spec: ExperimentSpec) -> dict:
    c = spec.control
    return {"k_theta": c.k_theta, "k_s_mm": c.k_s_mm, "constant_steps": c.constant_steps, "Kp": list(c.Kp),
            "Ki": list(c.Ki), "Kd": list(c.Kd), "step_limit_mm": c.step_limit_mm,
            "low_pass_alpha": c.low_pass_alpha, "filter_moved": c.filter_moved, "r_zero_px": c.r_zero_px, "reach_px": c.reach_px, "dir_min_px": c.dir_min_px,
            "theta_tol_deg": c.theta_tol_deg, "max_steps": c.max_steps}


def run_experiment(number: int, seed: int | None = None, noise_px: float | None = None, observer: str = "rendered",
                   spec: ExperimentSpec | None = None) -> tuple[list[dict], dict]:
    """Run Experiment ``number`` (1: pose-based; 2: pose-based and position-based) and return
    ``(trajectory rows, summary)`` as the CLI writes them."""
    spec = load_experiment(number) if spec is None else spec
    cfg = RunConfig(seed=spec.seed if seed is None else int(seed),
                    noise_px=spec.noise_px if noise_px is None else float(noise_px), observer=observer)
    if number == 1:
        r = run_pose_based(spec, cfg)
        summ = {"experiment": 1, **r.summary, "settings": settings_dict(spec)}
        return r.rows, summ
    obs = make_observer(true_scene(spec, cfg), cfg)
    try:
        rp = run_pose_based(spec, cfg, observer=obs)
        rb = run_position_based(spec, cfg, observer=obs)
    finally:
        obs.close()
    summ = {"experiment": 2, "converged": rp.summary["converged"] and rb.summary["converged"],
            "steps": rp.summary["steps"], "final_position_error_mm": rp.summary["final_position_error_mm"],
            "final_orientation_error_deg": rp.summary["final_orientation_error_deg"],
            "pose_based": rp.summary, "position_based": rb.summary, "observer": observer, "seed": cfg.seed,
            "noise_px": cfg.noise_px, "settings": settings_dict(spec)}
    return rp.rows + rb.rows, summ


def write_run(rows: list[dict], summary: dict, csv_path, json_path) -> None:
    """Write a run's trajectory table and its summary atomically; a quantity never estimated is ``null``."""
    write_csv(csv_path, pd.DataFrame(rows))
    write_json(json_path, finite_or_null(summary))


def experiment_values(summary: dict) -> dict:
    """The reproduced values (``results/values/experiments.json``) of one experiment's summary
    (:func:`run_experiment`): convergence, steps, final errors, and for Experiment 1 the start-up ``1R2`` error and
    the control settings used."""
    vals = {}
    if summary["experiment"] == 1:
        s = summary
        note = f"Experiment 1, {s['observer']} observer, seed {s['seed']}, {s['noise_px']} px feature noise"
        st = s["settings"]
        vals.update({
            "exp1_converged": {"value": bool(s["converged"]), "note": note},
            "exp1_steps": {"value": int(s["steps"]), "note": note + ": control steps executed"},
            "exp1_final_position_error_mm": {"value": round(s["final_position_error_mm"], 3), "note": note + ": |tool end point - object centre|"},
            "exp1_final_orientation_error_deg": {"value": round(s["final_orientation_error_deg"], 3), "note": note + ": geodesic angle to the desired pose"},
            "exp1_R12_error_deg": {"value": round(s["R_12_error_deg"], 3), "note": "1R2 from the object's parallels at start-up vs truth"},
            "k_theta": {"value": st["k_theta"], "note": "(39), Sec. VII-A"},
            "k_s_mm": {"value": st["k_s_mm"], "note": "(42) as a constant step length, first three steps"},
            "Kp": {"value": st["Kp"], "note": "diagonal of Kp in (46), (70); Ki = Kd = 0"},
            "step_limit_mm": {"value": st["step_limit_mm"], "note": "translation per step limited to this"},
            "low_pass_alpha": {"value": st["low_pass_alpha"], "note": "first-order filter of the cross-ratio distance (our choice)"},
        })
        return vals
    for m in ("pose_based", "position_based"):
        r = summary[m]
        note = f"Experiment 2 ({m.replace('_', '-')}), {r['observer']} observer, seed {r['seed']}, {r['noise_px']} px"
        vals[f"exp2_{m}_converged"] = {"value": bool(r["converged"]), "note": note}
        vals[f"exp2_{m}_steps"] = {"value": int(r["steps"]), "note": note + ": control steps executed"}
        vals[f"exp2_{m}_final_position_error_mm"] = {"value": round(r["final_position_error_mm"], 3), "note": note}
        vals[f"exp2_{m}_final_orientation_error_deg"] = {"value": round(r["final_orientation_error_deg"], 3),
                                                         "note": note + ": angle between tool axis and -normal"}
    return vals
