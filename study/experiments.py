"""Experiments 1 and 2 of Sec. VII in simulation: the scene, the start-up calibration, and the control loops.

Set-up (scenes/experiment{1,2}.toml; the paper prints no geometry, every number there is a documented
choice): the robot frame W_r has its origin at the robot base and z up (mm). Camera C1 sits ~2 m in front
of the work area with its axes parallel to W_r (Sec. V-A), so ``1R_r`` is known by construction
(:data:`R_1R_ALIGNED`); C2 looks at the work area from ~40 deg to the side. The object is a white
rectangular frame (its rectangle P1..P4 of Fig. 1, half-sides a, b); the tool is a colored rectangle
(Experiment 1) or a bar (Experiment 2) whose end point is the origin of the end-effector frame E.

Pose-based loop (Sec. V), :func:`run_pose_based`: at start-up each camera is self-calibrated from a
seeded sequence of rectangle views with :func:`study.calibration.calibrate` (model 4) and ``1R2`` is
computed from the object's parallels (:func:`study.pose.rotation_from_rectangle`,
:func:`study.pose.relative_rotation`); nothing else is known to the controller (no extrinsics, no metric
information). At each step the observer's image features give the object's pose ``1R_o`` from its side
lines (Sec. IV-B), the unit direction ``1P'_oe`` from the tool point to the object's centre, and (from the
third sample on) the cross-ratio distance (43)-(44); the end effector's pose comes from the simulated
controller (:class:`study.robot.SimulatedRobot`). The first ``constant_steps`` steps use (39), (42), (47),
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

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from study import control as ctl
from study.camera import Intrinsics, angle_between_deg, look_at, rectangle_corners, rotation_angle_deg
from study.errors import DegenerateGeometryError, InputError
from study.io import read_toml
from study.robot import SimulatedRobot, pose_matrix

#: ``1R_r`` when C1's axes are parallel to W_r's (Sec. V-A): robot x is image right (x_c = x_r), robot z is
#: image up (y_c = -z_r), so C1 looks along robot +y (z_c = y_r). Columns: W_r's axes written in C1.
R_1R_ALIGNED = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


# ------------------------------------------------------------------------------------------------ spec
@dataclass(frozen=True)
class CameraSetup:
    """A camera's true intrinsics and extrinsics in W_r: ``x_c = R x_r + t`` (2)."""

    name: str
    K: Intrinsics
    R: np.ndarray
    t: np.ndarray

    @property
    def center(self) -> np.ndarray:
        return -self.R.T @ self.t


@dataclass(frozen=True)
class ControlSettings:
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


@dataclass(frozen=True)
class Scene:
    """The simulated work cell: cameras, object and tool geometry (everything in W_r, mm)."""

    cameras: tuple[CameraSetup, CameraSetup]
    image_size: tuple[int, int]
    object_center: np.ndarray
    object_R: np.ndarray  # W_o's axes in W_r (columns)
    a: float
    b: float
    band_mm: float
    object_color: tuple[float, float, float]
    marker_color: tuple[float, float, float]
    tool_kind: str  # "rectangle" | "bar"
    tool_half: tuple[float, float] = (45.0, 30.0)
    bar_length: float = 220.0
    bar_radius: float = 5.0
    tool_color: tuple[float, float, float] = (0.95, 0.5, 0.1)
    tip_color: tuple[float, float, float] = (0.9, 0.1, 0.1)

    @property
    def object_corners(self) -> np.ndarray:
        """P1..P4 (4, 3) in W_r."""
        return rectangle_corners(self.a, self.b) @ self.object_R.T + self.object_center

    @property
    def desired_R(self) -> np.ndarray:
        """True desired end-effector orientation in W_r: ``rR_o oR_ed`` (tool z along -normal)."""
        return self.object_R @ ctl.R_OE_DESIRED

    def tool_corners(self, H_e: np.ndarray) -> np.ndarray:
        ta, tb = self.tool_half
        return rectangle_corners(ta, tb) @ H_e[:3, :3].T + H_e[:3, 3]

    def bar_ends(self, H_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tip = H_e[:3, 3]
        return tip - self.bar_length * H_e[:3, 2], tip.copy()

    def primitives(self, H_e: np.ndarray | None) -> list:
        """Render primitives: the object's frame (four strips and the P1 patch) and the tool at ``H_e``."""
        from study.render import Bar, Quad

        a, b, w = self.a, self.b, self.band_mm

        def quad(x0: float, x1: float, y0: float, y1: float, z: float = 0.0) -> np.ndarray:
            c = np.array([[x1, y1, z], [x0, y1, z], [x0, y0, z], [x1, y0, z]])
            return c @ self.object_R.T + self.object_center

        strips = [quad(-a, a, b - w, b), quad(-a, a, -b, -b + w), quad(-a, -a + w, -b + w, b - w),
                  quad(a - w, a, -b + w, b - w)]
        prims = [Quad(s, color=self.object_color, marker=False) for s in strips]
        prims.append(Quad(quad(a - 0.8 * w, a - 0.25 * w, b - 0.8 * w, b - 0.25 * w, 0.5), color=self.marker_color,
                          marker=False))
        if H_e is not None:
            if self.tool_kind == "rectangle":
                prims.append(Quad(self.tool_corners(H_e), color=self.tool_color, marker=False))
            else:
                p0, p1 = self.bar_ends(H_e)
                prims.append(Bar(p0, p1, radius=self.bar_radius, color=self.tool_color, tip_color=self.tip_color))
        return prims


@dataclass(frozen=True)
class ExperimentSpec:
    number: int
    name: str
    seed: int
    noise_px: float
    scene: Scene
    start_H: np.ndarray
    control: ControlSettings
    exec_noise_mm: float
    exec_noise_deg: float
    calib_views: int
    calib_half: tuple[float, float]
    calib_distance_mm: tuple[float, float]
    calib_tilt_deg: tuple[float, float]
    calib_roll_deg: tuple[float, float]
    r12_frames: int
    calib_refine: bool
    baseline_intrinsic_rel: float
    baseline_extrinsic_deg: float
    baseline_extrinsic_mm: float
    raw: dict = field(default_factory=dict, repr=False)


def _num(d: dict, key: str, name: str, default: Any = None, positive: bool = False, nonneg: bool = False) -> float:
    if key not in d:
        if default is None:
            raise InputError(f"{name}: missing '{key}'")
        return float(default)
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise InputError(f"{name}.{key}: expected a number, got {v!r}")
    if positive and not v > 0:
        raise InputError(f"{name}.{key}: expected a positive number, got {v!r}")
    if nonneg and not v >= 0:
        raise InputError(f"{name}.{key}: expected a non-negative number, got {v!r}")
    return float(v)


def _vec(d: dict, key: str, name: str, n: int = 3, default: Any = None) -> np.ndarray:
    if key not in d:
        if default is None:
            raise InputError(f"{name}: missing '{key}'")
        return np.asarray(default, dtype=float)
    try:
        v = np.asarray(d[key], dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}.{key}: expected {n} numbers") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise InputError(f"{name}.{key}: expected {n} finite numbers, got {d[key]!r}")
    return v


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    n = np.linalg.norm(v)
    if not n > 0:
        raise InputError(f"{name}: zero vector")
    return v / n


def _camera(d: dict, name: str) -> CameraSetup:
    from study.scenes import camera_from_spec

    K = camera_from_spec(d.get("intrinsics", "C1"), f"{name}.intrinsics")
    eye = _vec(d, "eye_mm", name)
    if d.get("aligned_with_robot", False):
        R = R_1R_ALIGNED.copy()
        t = -R @ eye
    else:
        R, t = look_at(eye, _vec(d, "target_mm", name), up=(0.0, 0.0, 1.0))
    return CameraSetup(name=name.split(".")[-1], K=K, R=R, t=t)


def parse_spec(d: dict, name: str) -> ExperimentSpec:
    """Build an :class:`ExperimentSpec` from a parsed TOML table (kinds ``experiment1``/``experiment2``)."""
    kind = d.get("kind")
    if kind not in ("experiment1", "experiment2"):
        raise InputError(f"{name}: kind must be 'experiment1' or 'experiment2', got {kind!r}")
    number = 1 if kind == "experiment1" else 2
    for sec in ("cameras", "object", "tool", "start"):
        if not isinstance(d.get(sec), dict):
            raise InputError(f"{name}: missing table [{sec}]")
    cams = d["cameras"]
    if not all(isinstance(cams.get(c), dict) for c in ("C1", "C2")):
        raise InputError(f"{name}.cameras: needs tables C1 and C2")
    if cams["C1"].get("aligned_with_robot", False) is not True:
        raise InputError(f"{name}.cameras.C1: the method needs C1's axes parallel to W_r (aligned_with_robot = true)")
    c1, c2 = _camera(cams["C1"], f"{name}.cameras.C1"), _camera(cams["C2"], f"{name}.cameras.C2")
    o = d["object"]
    nrm = _unit(_vec(o, "normal", f"{name}.object"), f"{name}.object.normal")
    xh = _vec(o, "x_hint", f"{name}.object", default=[1.0, 0.0, 0.0])
    x = xh - (xh @ nrm) * nrm
    x = _unit(x, f"{name}.object.x_hint (parallel to the normal)")
    R_o = np.stack([x, np.cross(nrm, x), nrm], axis=1)
    a, b = _vec(o, "half_sides_mm", f"{name}.object", n=2)
    if not (a > 0 and b > 0):
        raise InputError(f"{name}.object.half_sides_mm: must be positive")
    band = _num(o, "band_mm", f"{name}.object", 28.0, positive=True)
    if band >= min(a, b):
        raise InputError(f"{name}.object.band_mm: must be smaller than the half-sides")
    t = d["tool"]
    kind_t = t.get("kind")
    if kind_t not in ("rectangle", "bar"):
        raise InputError(f"{name}.tool.kind: expected 'rectangle' or 'bar', got {kind_t!r}")
    extra: dict[str, Any] = {}
    if kind_t == "rectangle":
        th = _vec(t, "half_sides_mm", f"{name}.tool", n=2)
        if not np.all(th > 0):
            raise InputError(f"{name}.tool.half_sides_mm: must be positive")
        extra["tool_half"] = (float(th[0]), float(th[1]))
    else:
        extra["bar_length"] = _num(t, "length_mm", f"{name}.tool", positive=True)
        extra["bar_radius"] = _num(t, "radius_mm", f"{name}.tool", 5.0, positive=True)
        extra["tip_color"] = tuple(_vec(t, "tip_color", f"{name}.tool", default=[0.9, 0.1, 0.1]))
    size = tuple(int(v) for v in d.get("image_size", (768, 576)))
    scene = Scene(cameras=(c1, c2), image_size=size, object_center=_vec(o, "center_mm", f"{name}.object"),
                  object_R=R_o, a=float(a), b=float(b), band_mm=band,
                  object_color=tuple(_vec(o, "color", f"{name}.object", default=[1, 1, 1])),
                  marker_color=tuple(_vec(o, "marker_color", f"{name}.object", default=[0.1, 0.2, 0.95])),
                  tool_kind=kind_t, tool_color=tuple(_vec(t, "color", f"{name}.tool", default=[0.95, 0.5, 0.1])),
                  **extra)
    s = d["start"]
    ax = _unit(_vec(s, "rotation_axis", f"{name}.start"), f"{name}.start.rotation_axis")
    R0 = ctl.rot(ax, np.radians(_num(s, "rotation_deg", f"{name}.start"))) @ scene.desired_R
    start_H = pose_matrix(R0, _vec(s, "tcp_mm", f"{name}.start"))
    c = d.get("control", {})
    dflt = ControlSettings()
    control = ControlSettings(
        k_theta=_num(c, "k_theta", f"{name}.control", dflt.k_theta, positive=True),
        k_s_mm=_num(c, "k_s_mm", f"{name}.control", dflt.k_s_mm, positive=True),
        constant_steps=int(_num(c, "constant_steps", f"{name}.control", dflt.constant_steps, nonneg=True)),
        Kp=tuple(_vec(c, "Kp", f"{name}.control", default=dflt.Kp)), Ki=tuple(_vec(c, "Ki", f"{name}.control", default=dflt.Ki)),
        Kd=tuple(_vec(c, "Kd", f"{name}.control", default=dflt.Kd)),
        step_limit_mm=_num(c, "step_limit_mm", f"{name}.control", dflt.step_limit_mm, positive=True),
        low_pass_alpha=_num(c, "low_pass_alpha", f"{name}.control", dflt.low_pass_alpha, nonneg=True),
        filter_moved=bool(c.get("filter_moved", True)),
        r_zero_px=_num(c, "r_zero_px", f"{name}.control", dflt.r_zero_px, nonneg=True),
        reach_px=_num(c, "reach_px", f"{name}.control", dflt.reach_px, positive=True),
        dir_min_px=_num(c, "dir_min_px", f"{name}.control", dflt.dir_min_px, nonneg=True),
        theta_tol_deg=_num(c, "theta_tol_deg", f"{name}.control", dflt.theta_tol_deg, positive=True),
        position_tol_mm=_num(c, "position_tol_mm", f"{name}.control", dflt.position_tol_mm, positive=True),
        max_steps=int(_num(c, "max_steps", f"{name}.control", dflt.max_steps, positive=True)))
    if not control.k_theta <= 1 or not control.low_pass_alpha < 1:
        raise InputError(f"{name}.control: need 0 < k_theta <= 1 and 0 <= low_pass_alpha < 1")
    r = d.get("robot", {})
    cal = d.get("calibration", {})
    bl = d.get("baseline", {})
    ch = _vec(cal, "half_sides_mm", f"{name}.calibration", n=2, default=[300.0, 200.0])
    return ExperimentSpec(
        number=number, name=str(d.get("name", name)), seed=int(_num(d, "seed", name, nonneg=True)),
        noise_px=_num(d, "noise_px", name, 0.15, nonneg=True), scene=scene, start_H=start_H, control=control,
        exec_noise_mm=_num(r, "exec_noise_mm", f"{name}.robot", 0.0, nonneg=True),
        exec_noise_deg=_num(r, "exec_noise_deg", f"{name}.robot", 0.0, nonneg=True),
        calib_views=int(_num(cal, "views", f"{name}.calibration", 10, positive=True)),
        calib_half=(float(ch[0]), float(ch[1])),
        calib_distance_mm=tuple(_vec(cal, "distance_mm", f"{name}.calibration", n=2, default=[2600, 4200])),
        calib_tilt_deg=tuple(_vec(cal, "tilt_deg", f"{name}.calibration", n=2, default=[25, 55])),
        calib_roll_deg=tuple(_vec(cal, "roll_deg", f"{name}.calibration", n=2, default=[-20, 20])),
        r12_frames=int(_num(cal, "r12_frames", f"{name}.calibration", 5, positive=True)),
        calib_refine=bool(cal.get("refine", True)),
        baseline_intrinsic_rel=_num(bl, "intrinsic_rel_error", f"{name}.baseline", 0.002, nonneg=True),
        baseline_extrinsic_deg=_num(bl, "extrinsic_deg", f"{name}.baseline", 0.05, nonneg=True),
        baseline_extrinsic_mm=_num(bl, "extrinsic_mm", f"{name}.baseline", 0.5, nonneg=True),
        raw=d)


def load_experiment(path_or_number: str | Path | int) -> ExperimentSpec:
    """Load ``scenes/experiment{N}.toml`` (an int) or a spec file path."""
    if isinstance(path_or_number, int):
        if path_or_number not in (1, 2):
            raise InputError(f"experiment: expected 1 or 2, got {path_or_number}")
        path = Path(__file__).resolve().parent.parent / "scenes" / f"experiment{path_or_number}.toml"
    else:
        path = Path(path_or_number)
    return parse_spec(read_toml(path, "scene spec"), path.stem)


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


def _rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(stream)])


def perturb_intrinsics(K: Intrinsics, rel: float, rng: np.random.Generator) -> Intrinsics:
    """Calibration error model: ``kx, ky`` times ``1 + rel g``, ``u0, v0`` plus ``rel kx g`` px."""
    g = rng.normal(size=4)
    return Intrinsics(K.kx * (1 + rel * g[0]), K.ky * (1 + rel * g[1]), K.u0 + rel * K.kx * g[2],
                      K.v0 + rel * K.kx * g[3])


def _random_rotation(deg: float, rng: np.random.Generator) -> np.ndarray:
    ax = rng.normal(size=3)
    return ctl.rot(ax / np.linalg.norm(ax), np.radians(deg))


def _random_vector(mm: float, rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return mm * v / np.linalg.norm(v)


def true_scene(spec: ExperimentSpec, cfg: RunConfig) -> Scene:
    """The scene of one run: C1 physically misaligned by ``cfg.c1_misalignment_deg`` (about its centre)."""
    if cfg.c1_misalignment_deg <= 0:
        return spec.scene
    c1 = spec.scene.cameras[0]
    dR = _random_rotation(cfg.c1_misalignment_deg, _rng(cfg.seed, 7))
    R = dR @ c1.R
    c1m = CameraSetup(c1.name, c1.K, R, -R @ c1.center)
    return replace(spec.scene, cameras=(c1m, spec.scene.cameras[1]))


def make_observer(scene: Scene, cfg: RunConfig):
    from study.observers import AnalyticObserver, RenderedObserver

    if cfg.observer == "analytic":
        return AnalyticObserver(scene, cfg.noise_px, int(_rng(cfg.seed, 1).integers(2**31)))
    if cfg.observer == "rendered":
        return RenderedObserver(scene, cfg.noise_px, int(_rng(cfg.seed, 1).integers(2**31)))
    raise InputError(f"observer: expected 'analytic' or 'rendered', got {cfg.observer!r}")


def self_calibrate(spec: ExperimentSpec, scene: Scene, observer, j: int, seed: int) -> tuple[Intrinsics, dict]:
    """Camera j's intrinsics from a seeded sequence of rectangle views (Sec. III, model 4)."""
    from study.calibration import calibrate
    from study.scenes import ViewSampling, sample_rectangle_views

    cam = scene.cameras[j]
    a, b = spec.calib_half
    vs = ViewSampling(count=spec.calib_views, distance_mm=spec.calib_distance_mm, tilt_deg=spec.calib_tilt_deg,
                      roll_deg=spec.calib_roll_deg)
    R, t = sample_rectangle_views(_rng(seed, 100 + j), spec.calib_views, cam.K, scene.image_size, a, b, vs)
    corners = observer.calibration_corners(j, R, t, a, b)
    res = calibrate(corners, model=4)
    K = res.intrinsics
    info = {"camera": cam.name, "views": spec.calib_views, "views_used": len(res.views_used),
            "closed_form": K.as_dict(), "truth": cam.K.as_dict()}
    if spec.calib_refine:
        from study.refine import refine

        K = refine(corners, res, model=4).intrinsics
    info["estimated"] = K.as_dict()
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
def _euler_deg(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (deg) of ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (fixed axes of W_r)."""
    return Rotation.from_matrix(R).as_euler("xyz", degrees=True)


def _truth_row(scene: Scene, H: np.ndarray, number: int) -> dict:
    T, R = H[:3, 3], H[:3, :3]
    rpy = _euler_deg(R)
    drpy = _euler_deg(scene.desired_R)
    d_vec = scene.object_center - T
    dist = float(np.linalg.norm(d_vec))
    if number == 1:
        ori = float(rotation_angle_deg(R, scene.desired_R))
    else:
        ori = float(angle_between_deg(R[:, 2], scene.desired_R[:, 2]))
    q = Rotation.from_matrix(R).as_quat()
    row = {"x_mm": T[0], "y_mm": T[1], "z_mm": T[2], "roll_deg": rpy[0], "pitch_deg": rpy[1], "yaw_deg": rpy[2],
           "desired_roll_deg": drpy[0], "desired_pitch_deg": drpy[1], "desired_yaw_deg": drpy[2],
           "true_distance_mm": dist, "position_error_mm": dist, "orientation_error_deg": ori,
           "tool_dir_x": R[0, 2], "tool_dir_y": R[1, 2], "tool_dir_z": R[2, 2],
           "true_dir_x": d_vec[0] / max(dist, 1e-12), "true_dir_y": d_vec[1] / max(dist, 1e-12),
           "true_dir_z": d_vec[2] / max(dist, 1e-12), "qx": q[0], "qy": q[1], "qz": q[2], "qw": q[3]}
    return row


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
    from study.observers import diagonal_centre
    from study.pose import line_direction, rectangle_lines, relative_rotation, rotation_from_rectangle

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
            Ks = [perturb_intrinsics(cam.K, cfg.intrinsic_error, _rng(cfg.seed, 10 + j)) for j, cam in enumerate(scene.cameras)]
            calib = [{"camera": cam.name, "estimated": K.as_dict(), "truth": cam.K.as_dict(), "perturbed": cfg.intrinsic_error}
                     for cam, K in zip(scene.cameras, Ks)]
        K1, K2 = Ks
        obj0 = _mean_object(observer, robot.true_pose, spec.r12_frames)
        R_12 = relative_rotation(rotation_from_rectangle(obj0[0], K1), rotation_from_rectangle(obj0[1], K2))
        R_12_true = scene.cameras[0].R @ scene.cameras[1].R.T
        R_1r = R_1R_ALIGNED
        # ---- loop
        rows: list[dict] = []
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
            _, theta = ctl.axis_angle(R_rea)
            R_ec = ctl.step_rotation(R_rea, c.k_theta)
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
                    r_prev, r_cur, rde = ctl.image_distances(hist_uv[j][-3], hist_uv[j][-2], hist_uv[j][-1], centre[j])
                    dj, okj = ctl.cross_ratio_solve(d_em_prev, d_em, r_prev, r_cur, rde)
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
            R_ed_r = R_1r.T @ ctl.desired_pose(R_1o)
            erpy = _euler_deg(R_ed_r)
            row.update({"est_desired_roll_deg": erpy[0], "est_desired_pitch_deg": erpy[1], "est_desired_yaw_deg": erpy[2]})
            rows.append(row)
            if done:
                converged = True
                break
            if i == c.max_steps:
                break
            robot.apply(ctl.command(R_ec, T_e1, T_e2))
        extra = {"calibration": calib, "R_12_error_deg": float(rotation_angle_deg(R_12, R_12_true)),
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
            K = perturb_intrinsics(cam.K, ie, _rng(cfg.seed, 20 + j))
            dR = _random_rotation(ed, _rng(cfg.seed, 30 + j)) if ed > 0 else np.eye(3)
            R = dR @ cam.R
            ctr = cam.center + (_random_vector(em, _rng(cfg.seed, 40 + j)) if em > 0 else 0.0)
            cams.append((K.array, R, -R @ ctr))
        (K1, R1, t1), (K2, R2, t2) = cams
        rows: list[dict] = []
        last_obj = [None, None]
        converged = False
        for i in range(c.max_steps + 1):
            H_true, obs, H_em = _observe_step(robot, observer, last_obj)
            if last_obj[0] is None or last_obj[1] is None:
                raise DegenerateGeometryError("position-based: the object is not visible at the start")
            if obs[0]["bar"] is None or obs[1]["bar"] is None:
                raise DegenerateGeometryError(f"step {i}: the bar is not visible")
            P = ctl.triangulate(last_obj[0], last_obj[1], K1, K2, R1, t1, R2, t2)
            bar = ctl.triangulate(obs[0]["bar"], obs[1]["bar"], K1, K2, R1, t1, R2, t2)
            normal = np.cross(P[0] - P[1], P[0] - P[3])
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
            rows.append(row)
            if done:
                converged = True
                break
            if i == c.max_steps:
                break
            robot.apply(H)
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
