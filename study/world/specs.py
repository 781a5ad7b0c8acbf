"""Declarative, seeded scene specs (``scenes/*.toml``): every kind is parsed here, and only here.

Every random draw of a scene comes from ``numpy.random.default_rng`` with a seed written in its spec, so a spec
names one scene exactly. Poses follow eq. (2): ``x_c = R x_w + t``; rectangles have the corners P1..P4 of Fig. 1
(:func:`study.geometry.camera.rectangle_corners`). Kinds (the ``kind`` key) and what they become:

``calibration_sequence`` -> :class:`study.world.sampling.CalibrationSequence`
    one rectangle seen from ``views.count`` sampled camera poses (Sec. III).
``rig`` -> :class:`study.world.rig.Rig`
    two or more fixed cameras placed by eye, target and up vector; fixed rectangles and boxes; seeded rectangle
    placements seen by every camera (Sec. IV-A: ``1R2`` from a common rectangle).
``pose_two_cameras`` -> :class:`study.world.rig.Rig`
    cameras C1, C2 written in camera 1's frame, with the parameters of the pose and sensitivity studies
    (Secs. IV, VI) in ``Rig.studies``.
``experiment1`` / ``experiment2`` -> :class:`study.world.workcell.ExperimentSpec`
    the set-ups of Sec. VII (cameras C1, C2 in the robot frame, the object, the tool, the start pose, the
    control gains, the start-up calibration, the baseline's calibration errors, seeds).

:func:`load_spec` takes a path or the bare name of a spec shipped with the package (``"experiment1"``); the
specs are package data (``study/scenes`` in an installed package, ``scenes/`` in the repository).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from study.control import R_1R_ALIGNED, ControlSettings
from study.errors import InputError
from study.geometry.camera import C1, C2, IMAGE_SIZE, Camera, Intrinsics, look_at
from study.geometry.so3 import cross, from_euler_xyz_deg, rot
from study.io import image_size_of, read_toml
from study.world.robot import pose_matrix
from study.world.rig import Rig, RigBox, RigPlacements, RigRectangle
from study.world.sampling import CalibrationSequence, ViewSampling
from study.world.workcell import ExperimentSpec, WorkCell

NAMED_CAMERAS = {"C1": C1, "C2": C2}
KINDS = ("calibration_sequence", "rig", "pose_two_cameras", "experiment1", "experiment2")


# ------------------------------------------------------------------------------------------ locating specs
def scenes_dir() -> Path:
    """The folder of the scene specs shipped with the package: ``study/scenes`` in an installed package, the
    repository's ``scenes/`` in a checkout (``pyproject.toml`` maps the one onto the other)."""
    installed = Path(__file__).resolve().parents[1] / "scenes"
    return installed if installed.is_dir() else Path(__file__).resolve().parents[2] / "scenes"


def spec_path(name_or_path: str | Path) -> Path:
    """``name_or_path`` if it names a file (or any path with a folder or a suffix); else the shipped spec
    ``scenes/<name>.toml``."""
    p = Path(name_or_path)
    if p.exists() or p.suffix or len(p.parts) > 1:
        return p
    return scenes_dir() / f"{p.name}.toml"


def load_spec(name_or_path: str | Path) -> Any:
    """Load a scene spec (a path, or a shipped spec's name such as ``"calibration_c1"``) into the object its
    ``kind`` names (module docstring); bad specs raise :class:`InputError` naming the file and the key, and so does
    a key the kind does not know (a misspelt ``colour`` would otherwise be ignored: :data:`SCHEMAS`)."""
    path = spec_path(name_or_path)
    d = read_toml(path, "scene spec")
    kind = d.get("kind")
    if kind not in LOADERS:
        raise InputError(f"{path}: unknown or missing kind {kind!r} (known: {', '.join(KINDS)})")
    check_keys(d, SCHEMAS[kind], str(path))
    return LOADERS[kind](d, path.stem)


# ----------------------------------------------------------------------------------------------- schemas
_CAMERA_KEYS = {"kx": None, "ky": None, "u0": None, "v0": None}
_VIEWS = {"count": None, "distance_mm": None, "tilt_deg": None, "azimuth_margin_deg": None, "roll_deg": None,
          "aim_jitter_px": None, "margin_px": None, "fp_max": None}
_EXP_CAMERA = {"intrinsics": _CAMERA_KEYS, "eye_mm": None, "target_mm": None, "aligned_with_robot": None}
_CONTROL = {k: None for k in ("k_theta", "k_s_mm", "constant_steps", "Kp", "Ki", "Kd", "step_limit_mm",
                              "low_pass_alpha", "filter_moved", "r_zero_px", "reach_px", "dir_min_px",
                              "theta_tol_deg", "position_tol_mm", "max_steps")}
_EXPERIMENT = {"kind": None, "name": None, "seed": None, "noise_px": None, "image_size": None,
               "cameras": {"C1": _EXP_CAMERA, "C2": _EXP_CAMERA},
               "object": {k: None for k in ("normal", "x_hint", "half_sides_mm", "band_mm", "center_mm", "color",
                                            "marker_color")},
               "tool": {k: None for k in ("kind", "half_sides_mm", "length_mm", "radius_mm", "tip_color", "color")},
               "start": {k: None for k in ("rotation_axis", "rotation_deg", "tcp_mm")},
               "control": _CONTROL, "robot": {"exec_noise_mm": None, "exec_noise_deg": None},
               "calibration": {k: None for k in ("half_sides_mm", "views", "distance_mm", "tilt_deg", "roll_deg",
                                                 "r12_frames", "refine")},
               "baseline": {k: None for k in ("intrinsic_rel_error", "extrinsic_deg", "extrinsic_mm")}}
#: Every key each spec kind knows: a nested table is a dict, ``"*"`` stands for any table name, a list of tables
#: is ``[schema]``, ``None`` a leaf (its value is checked by the loader). Camera intrinsics may be a name ("C1")
#: or a table.
SCHEMAS: dict[str, dict] = {
    "calibration_sequence": {"kind": None, "name": None, "seed": None, "camera": _CAMERA_KEYS, "image_size": None,
                             "rectangle": {"a": None, "b": None}, "views": _VIEWS},
    "rig": {"kind": None, "name": None, "seed": None, "image_size": None,
            "cameras": {"*": {"intrinsics": _CAMERA_KEYS, "eye_mm": None, "target_mm": None, "up": None}},
            "rectangles": [{k: None for k in ("a", "b", "euler_xyz_deg", "center_mm", "color")}],
            "boxes": [{k: None for k in ("size_mm", "euler_xyz_deg", "center_mm", "color")}],
            "placements": {k: None for k in ("count", "a", "b", "center_mm", "center_jitter_mm", "tilt_deg",
                                             "margin_px")}},
    "pose_two_cameras": {"kind": None, "name": None, "seed": None, "image_size": None, "margin_px": None,
                         "camera1": {"eye": None, "target": None, "intrinsics": _CAMERA_KEYS},
                         "camera2": {"eye": None, "target": None, "intrinsics": _CAMERA_KEYS},
                         "lines": {k: None for k in ("count", "center_min_mm", "center_max_mm", "length_mm",
                                                     "camera2_start", "camera2_end")},
                         "parallels": {k: None for k in ("a_mm", "b_mm", "tilt_deg", "azimuth_margin_deg",
                                                         "center_jitter_mm")}},
    "experiment1": _EXPERIMENT,
    "experiment2": _EXPERIMENT,
}


def check_keys(d: Any, schema: Any, name: str) -> None:
    """Refuse a key of the parsed spec ``d`` that ``schema`` does not know (:data:`SCHEMAS`), naming it and its
    place, with the known keys."""
    if isinstance(schema, dict) and isinstance(d, dict):
        for k, v in d.items():
            sub = schema[k] if k in schema else schema.get("*", KeyError)
            if sub is KeyError:
                known = ", ".join(sorted(x for x in schema if x != "*"))
                raise InputError(f"{name}: unknown key {k!r} (known: {known})")
            check_keys(v, sub, f"{name}.{k}")
    elif isinstance(schema, list) and isinstance(d, list):
        for i, x in enumerate(d):
            check_keys(x, schema[0], f"{name}[{i}]")


# ----------------------------------------------------------------------------------------------- readers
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


def _vec(d: dict, key: str, name: str, n: int = 3, default: Any = None) -> np.ndarray:
    """``d[key]`` as ``n`` finite floats (``default`` when absent; absent without a default is an error)."""
    v = d.get(key, default)
    if v is None:
        raise InputError(f"{name}: missing '{key}'")
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}.{key}: expected {n} numbers") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}.{key}: expected {n} finite numbers, got {v!r}")
    return arr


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


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    n = np.linalg.norm(v)
    if not n > 0:
        raise InputError(f"{name}: zero vector")
    return v / n


def _seed(d: dict, name: str) -> int:
    try:
        return int(d["seed"])
    except KeyError:
        raise InputError(f"{name}: missing 'seed'") from None


def _image_size(d: dict, name: str = "spec") -> tuple[int, int]:
    """``image_size`` (default 768 x 576), read as every input reads it (:func:`study.io.image_size_of`)."""
    return image_size_of(d.get("image_size", list(IMAGE_SIZE)), f"{name}.image_size")


# ----------------------------------------------------------------------------------- calibration_sequence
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
    return CalibrationSequence(name=d.get("name", name), seed=seed,
                               camera=camera_from_spec(d.get("camera", "C1"), f"{name}.camera"),
                               image_size=_image_size(d), a=a, b=b, views=views)


# -------------------------------------------------------------------------------------------------- rigs
def _rig(d: dict, name: str) -> Rig:
    seed = _seed(d, name)
    size = _image_size(d)
    cams_d = d.get("cameras")
    if not isinstance(cams_d, dict) or len(cams_d) < 2:
        raise InputError(f"{name}.cameras: expected at least two camera tables")
    cams = []
    for cname, c in cams_d.items():
        nm = f"{name}.cameras.{cname}"
        K = camera_from_spec(c.get("intrinsics", cname), f"{nm}.intrinsics")
        R, t = look_at(_vec(c, "eye_mm", nm), _vec(c, "target_mm", nm), _vec(c, "up", nm, 3, (0.0, 0.0, 1.0)))
        cams.append(Camera(cname, K, R, t, size))
    rects = []
    for i, r in enumerate(d.get("rectangles", [])):
        nm = f"{name}.rectangles[{i}]"
        a, b = float(r.get("a", 0)), float(r.get("b", 0))
        if not (a > 0 and b > 0):
            raise InputError(f"{nm}: a and b must be positive")
        rects.append(RigRectangle(a, b, from_euler_xyz_deg(_vec(r, "euler_xyz_deg", nm, 3, (0.0, 0.0, 0.0))),
                                  _vec(r, "center_mm", nm), tuple(_vec(r, "color", nm, 3, (1.0, 1.0, 1.0)))))
    boxes = []
    for i, bx in enumerate(d.get("boxes", [])):
        nm = f"{name}.boxes[{i}]"
        size_mm = _vec(bx, "size_mm", nm)
        if np.any(size_mm <= 0):
            raise InputError(f"{nm}.size_mm: every edge must be positive")
        boxes.append(RigBox(from_euler_xyz_deg(_vec(bx, "euler_xyz_deg", nm, 3, (0.0, 0.0, 0.0))),
                            _vec(bx, "center_mm", nm), size_mm, tuple(_vec(bx, "color", nm, 3, (0.3, 0.5, 0.9)))))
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
    return Rig(d.get("name", name), seed, size, tuple(cams), tuple(rects), tuple(boxes), placements)


def _pose_two_cameras(d: dict, name: str) -> Rig:
    """Cameras ``camera1``/``camera2`` given by ``eye`` and ``target`` in camera 1's frame; image x as close as
    possible to the rig's x and image down to the rig's +y (as camera 1)."""
    seed = _seed(d, name)
    size = _image_size(d)
    cams = []
    for key, dflt in (("camera1", "C1"), ("camera2", "C2")):
        c = d.get(key)
        if not isinstance(c, dict):
            raise InputError(f"{name}: missing table [{key}]")
        nm = f"{name}.{key}"
        R, t = look_at(_vec(c, "eye", nm), _vec(c, "target", nm), up=(0.0, -1.0, 0.0))
        cams.append(Camera(key, camera_from_spec(c.get("intrinsics", dflt), nm), R, t, size))
    studies = {}
    for key in ("lines", "parallels"):
        if not isinstance(d.get(key), dict):
            raise InputError(f"{name}: missing table [{key}]")
        studies[key] = dict(d[key])
    return Rig(d.get("name", name), seed, size, tuple(cams), margin_px=float(d.get("margin_px", 5.0)),
               target=_vec(d["camera1"], "target", f"{name}.camera1"), studies=studies)


# ------------------------------------------------------------------------------------- experiments 1, 2
def _experiment_camera(d: dict, name: str, size: tuple[int, int]) -> Camera:
    K = camera_from_spec(d.get("intrinsics", "C1"), f"{name}.intrinsics")
    eye = _vec(d, "eye_mm", name)
    if d.get("aligned_with_robot", False):
        R = R_1R_ALIGNED.copy()
        t = -R @ eye
    else:
        R, t = look_at(eye, _vec(d, "target_mm", name), up=(0.0, 0.0, 1.0))
    return Camera(name.split(".")[-1], K, R, t, size)


def _experiment(d: dict, name: str) -> ExperimentSpec:
    """An :class:`ExperimentSpec` from a parsed TOML table of kind ``experiment1``/``experiment2``."""
    kind = d.get("kind")
    if kind not in ("experiment1", "experiment2"):
        raise InputError(f"{name}: kind must be 'experiment1' or 'experiment2', got {kind!r}")
    number = 1 if kind == "experiment1" else 2
    for sec in ("cameras", "object", "tool", "start"):
        if not isinstance(d.get(sec), dict):
            raise InputError(f"{name}: missing table [{sec}]")
    size = _image_size(d, name)
    cams = d["cameras"]
    if not all(isinstance(cams.get(c), dict) for c in ("C1", "C2")):
        raise InputError(f"{name}.cameras: needs tables C1 and C2")
    if cams["C1"].get("aligned_with_robot", False) is not True:
        raise InputError(f"{name}.cameras.C1: the method needs C1's axes parallel to W_r (aligned_with_robot = true)")
    c1 = _experiment_camera(cams["C1"], f"{name}.cameras.C1", size)
    c2 = _experiment_camera(cams["C2"], f"{name}.cameras.C2", size)
    o = d["object"]
    nrm = _unit(_vec(o, "normal", f"{name}.object"), f"{name}.object.normal")
    xh = _vec(o, "x_hint", f"{name}.object", default=[1.0, 0.0, 0.0])
    x = xh - (xh @ nrm) * nrm
    x = _unit(x, f"{name}.object.x_hint (parallel to the normal)")
    R_o = np.stack([x, cross(nrm, x), nrm], axis=1)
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
    scene = WorkCell(cameras=(c1, c2), image_size=size, object_center=_vec(o, "center_mm", f"{name}.object"),
                     object_R=R_o, a=float(a), b=float(b), band_mm=band,
                     object_color=tuple(_vec(o, "color", f"{name}.object", default=[1, 1, 1])),
                     marker_color=tuple(_vec(o, "marker_color", f"{name}.object", default=[0.1, 0.2, 0.95])),
                     tool_kind=kind_t, tool_color=tuple(_vec(t, "color", f"{name}.tool", default=[0.95, 0.5, 0.1])),
                     **extra)
    s = d["start"]
    ax = _unit(_vec(s, "rotation_axis", f"{name}.start"), f"{name}.start.rotation_axis")
    R0 = rot(ax, np.radians(_num(s, "rotation_deg", f"{name}.start"))) @ scene.desired_R
    start_H = pose_matrix(R0, _vec(s, "tcp_mm", f"{name}.start"))
    c = d.get("control", {})
    cn = f"{name}.control"
    dflt = ControlSettings()
    control = ControlSettings(
        k_theta=_num(c, "k_theta", cn, dflt.k_theta, positive=True),
        k_s_mm=_num(c, "k_s_mm", cn, dflt.k_s_mm, positive=True),
        constant_steps=int(_num(c, "constant_steps", cn, dflt.constant_steps, nonneg=True)),
        Kp=tuple(_vec(c, "Kp", cn, default=dflt.Kp)), Ki=tuple(_vec(c, "Ki", cn, default=dflt.Ki)),
        Kd=tuple(_vec(c, "Kd", cn, default=dflt.Kd)),
        step_limit_mm=_num(c, "step_limit_mm", cn, dflt.step_limit_mm, positive=True),
        low_pass_alpha=_num(c, "low_pass_alpha", cn, dflt.low_pass_alpha, nonneg=True),
        filter_moved=bool(c.get("filter_moved", True)),
        r_zero_px=_num(c, "r_zero_px", cn, dflt.r_zero_px, nonneg=True),
        reach_px=_num(c, "reach_px", cn, dflt.reach_px, positive=True),
        dir_min_px=_num(c, "dir_min_px", cn, dflt.dir_min_px, nonneg=True),
        theta_tol_deg=_num(c, "theta_tol_deg", cn, dflt.theta_tol_deg, positive=True),
        position_tol_mm=_num(c, "position_tol_mm", cn, dflt.position_tol_mm, positive=True),
        max_steps=int(_num(c, "max_steps", cn, dflt.max_steps, positive=True)))
    if not control.k_theta <= 1 or not control.low_pass_alpha < 1:
        raise InputError(f"{cn}: need 0 < k_theta <= 1 and 0 <= low_pass_alpha < 1")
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


LOADERS = {"calibration_sequence": _calibration_sequence, "rig": _rig, "pose_two_cameras": _pose_two_cameras,
           "experiment1": _experiment, "experiment2": _experiment}
