"""``study camera-pose``, ``study line-pose``, ``study plane-pose`` and ``study cuboid-pose`` (Sec. IV).

Every command reads one JSON object (``-``: standard input), prints one JSON object with the answer, its angular
uncertainty (first order, at the corner / point noise ``--noise-px``, default 0.5 px or the input's ``noise_px``)
and a ``warnings`` list, and refuses bad input with one line on stderr (exit 2). A camera is
``{"kx", "ky", "u0", "v0"}``, optionally with ``"stderr": {"kx", "ky", "u0", "v0"}`` (as ``study calibrate``
prints it) whose uncertainty is propagated too.

camera-pose reads ``{"camera1": {...}, "corners1": [[u, v] x 4], "camera2": {...}, "corners2": [[u, v] x 4],
"rectangle": {"a", "b"}}`` (one rectangle's corners P1..P4 in each image; camera 2 and the rectangle's half-sides
are optional) and prints ``R1w`` (the columns are the world axes in camera 1), ``R1w_std_deg`` (RMS angle of the
rotation error), ``R1w_bound95_deg`` (95 % bound of the error angle), ``aspect1`` (b / a seen by camera 1, with its
``stderr``), ``t1_mm`` and its covariance ``t1_cov_mm2`` when the rectangle's size is given (like OpenCV's solvePnP),
the same for camera 2, and ``R12`` with ``R12_std_deg`` and ``R12_bound95_deg``. The corner order is checked: the
two lists must run the same way round on screen (signed area), and both cameras must see the same aspect b / a (a
list shifted by one corner swaps a and b); an inconsistent order is refused with the reason.

line-pose reads ``{"camera1", "camera2", "R12": 3x3, "lines": [{"points1": [[u, v], [u, v]], "points2": [[u, v],
[u, v]]}, ...]}`` and answers line by line: ``directions_c1`` (unit, oriented from the first to the second
camera-1 point; ``null`` for a line without an answer, at its place), ``status`` (``"ok"`` or the reason),
``std_deg``, ``bound95_deg``, ``plane_angle_deg`` (the angle between the line's two interpretation planes); exit 0
when at least one line is answered.

plane-pose reads ``{"camera1", "camera2", "R12", "points1": [[u, v] x k], "points2": [[u, v] x k]}`` (k >= 3 points
of a plane, the same points in the same order in both images) and prints ``normal_c1`` (sign of (P0->P1) x
(P0->P2)) with ``std_deg``, ``bound95_deg``, ``points_used`` and ``points_dropped`` (a point whose segment from
point 0 is degenerate is left out with a warning; the answer comes from the rest).

cuboid-pose reads ``{"camera1", "camera2", "R12", "edges": [{"points1", "points2"} x 3]}`` (edges along the
cuboid's x, y and z axes, right-handed, each as in line-pose) and prints ``R_c1`` (columns: the cuboid's axes in
camera 1) with ``std_deg``, ``bound95_deg`` and the measured ``directions_c1``.
"""
from __future__ import annotations

import argparse
import sys

CAMERA = '{"kx": 2499.9, "ky": 2364.1, "u0": 367.4, "v0": 285.2}'
CAMERA2 = '{"kx": 2478.1, "ky": 2352.6, "u0": 374.1, "v0": 261.5}'
#: The examples' two cameras: the paper's C1 and C2, camera 2 800 mm right of and 250 mm below camera 1, turned
#: 16.3 deg toward it (R12 maps camera-2 vectors into camera 1).
R12 = "[[0.96, 0, -0.28], [0, 1, 0], [0.28, 0, 0.96]]"
EPILOGS = {
    "camera-pose": f"""input: {{"camera1": CAM, "corners1": [[u,v] x 4], "camera2": CAM, "corners2": [[u,v] x 4],
  "rectangle": {{"a": mm, "b": mm}}, "noise_px": S}}   (camera2/corners2, rectangle, noise_px optional)
  CAM = {{"kx", "ky", "u0", "v0"}} (+ optional "stderr": {{"kx", "ky", "u0", "v0"}}); corners P1..P4 of Fig. 1,
  counter-clockwise on screen seen from the front
example (a 600 x 400 mm rectangle 4.25 m in front of the paper's camera C1):
$ study camera-pose - <<'EOF'
{{"camera1": {CAMERA}, "rectangle": {{"a": 300, "b": 200}},
 "corners1": [[591.8, 261.0], [332.9, 281.9], [245.2, 455.5], [507.3, 451.8]], "noise_px": 0.1}}
EOF
output: {{"R1w", "R1w_std_deg", "R1w_bound95_deg", "aspect1", "t1_mm", ..., "R12", "R12_std_deg", "warnings"}}""",
    "line-pose": f"""input: {{"camera1": CAM, "camera2": CAM, "R12": 3x3, "lines": [{{"points1": [[u,v],[u,v]],
  "points2": [[u,v],[u,v]]}}, ...], "noise_px": S}}   (R12 maps camera-2 vectors into camera 1)
example (two edges of a box 3 m in front of camera 1, camera 2 0.8 m to its right):
$ study line-pose - <<'EOF'
{{"camera1": {CAMERA}, "camera2": {CAMERA2},
 "R12": {R12}, "noise_px": 0.1,
 "lines": [{{"points1": [[325.7, 285.2], [486.4, 285.2]], "points2": [[393.2, 72.9], [573.5, 78.0]]}},
           {{"points1": [[325.7, 285.2], [325.7, 482.2]], "points2": [[393.2, 72.9], [393.2, 261.5]]}}]}}
EOF
output: {{"directions_c1": [[x,y,z] or null], "status": ["ok" or reason], "std_deg", "bound95_deg",
  "plane_angle_deg", "warnings"}}""",
    "plane-pose": f"""input: {{"camera1": CAM, "camera2": CAM, "R12": 3x3, "points1": [[u,v] x k], "points2": [[u,v] x k]}}
example (three corners of a box's face, the cameras of line-pose's example):
$ study plane-pose - <<'EOF'
{{"camera1": {CAMERA}, "camera2": {CAMERA2},
 "R12": {R12}, "noise_px": 0.1,
 "points1": [[325.7, 285.2], [486.4, 285.2], [325.7, 482.2]], "points2": [[393.2, 72.9], [573.5, 78.0], [393.2, 261.5]]}}
EOF
output: {{"normal_c1": [x,y,z], "std_deg", "bound95_deg", "points_used", "points_dropped", "warnings"}}""",
    "cuboid-pose": f"""input: {{"camera1": CAM, "camera2": CAM, "R12": 3x3, "edges": [{{"points1": [[u,v],[u,v]],
  "points2": [[u,v],[u,v]]}} x 3]}}  (edges along the cuboid's x, y, z axes, right-handed)
example (the box of line-pose's example, its three edges from one corner):
$ study cuboid-pose - <<'EOF'
{{"camera1": {CAMERA}, "camera2": {CAMERA2},
 "R12": {R12}, "noise_px": 0.1,
 "edges": [{{"points1": [[325.7, 285.2], [486.4, 285.2]], "points2": [[393.2, 72.9], [573.5, 78.0]]}},
           {{"points1": [[325.7, 285.2], [325.7, 482.2]], "points2": [[393.2, 72.9], [393.2, 261.5]]}},
           {{"points1": [[325.7, 285.2], [211.2, 285.2]], "points2": [[393.2, 72.9], [326.8, 86.0]]}}]}}
EOF
output: {{"R_c1": 3x3, "std_deg", "bound95_deg", "directions_c1", "warnings"}}""",
}


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOGS[name]
    metavar = {"camera-pose": "POSE.json", "line-pose": "LINES.json", "plane-pose": "PLANE.json",
               "cuboid-pose": "CUBOID.json"}[name]
    parser.add_argument("input", metavar=metavar, help="the command's JSON input (see below; '-': stdin)")
    parser.add_argument("--noise-px", type=float, default=None, metavar="S",
                        help="corner / point noise per coordinate (px) for the error bars (default: the input's "
                        "noise_px, else 0.5)")
    if name == "camera-pose":
        parser.add_argument("--method", choices=("svd", "paper"), default="svd",
                            help="null vector by SVD (default) or the paper's normalized least squares (28)-(29)")
    else:
        parser.add_argument("--min-plane-angle", type=float, default=None, metavar="DEG",
                            help="smallest angle between a line's interpretation planes (default: study.geometry.pose's"
                            + ("; plane-pose: none, nearly singular segments get a small weight instead)"
                               if name == "plane-pose" else ")"))


def _camera(doc: dict, key: str, src: str):
    """Intrinsics and the optional covariance (4, 4) of ``doc[key]``."""
    import math

    import numpy as np

    from study.cli.checks import known_keys
    from study.errors import InputError
    from study.geometry.camera import Intrinsics
    from study.io import field

    d = field(doc, key, src)
    if isinstance(d, dict):
        known_keys(d, ("kx", "ky", "u0", "v0", "stderr"), f"{src}: {key}")
    K = Intrinsics.from_mapping(d, f"{src}: {key}")
    cov = None
    if isinstance(d, dict) and d.get("stderr") is not None:
        se = d["stderr"]
        if not isinstance(se, dict):
            raise InputError(f"{src}: {key}.stderr: expected an object {{kx, ky, u0, v0}}")
        known_keys(se, ("kx", "ky", "u0", "v0", "aspect"), f"{src}: {key}.stderr")
        vals = []
        for k in ("kx", "ky", "u0", "v0"):
            v = se.get(k)
            if v is None:
                v = 0.0
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise InputError(f"{src}: {key}.stderr.{k}: expected a non-negative number or null, got {v!r}")
            vals.append(float(v))
        cov = np.diag(np.square(vals))
    return K, cov


def _noise(args, doc: dict, src: str) -> tuple[float, str]:
    import math

    from study.errors import InputError
    from study.geometry.assessed import DEFAULT_POSE_NOISE_PX

    if args.noise_px is not None:
        v, how = args.noise_px, "given (--noise-px)"
        flag = "--noise-px"
    elif "noise_px" in doc:
        v, how = doc["noise_px"], "given (noise_px)"
        flag = f"{src}: noise_px"
    else:
        return DEFAULT_POSE_NOISE_PX, f"assumed ({DEFAULT_POSE_NOISE_PX:g} px: no --noise-px or noise_px given)"
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
        raise InputError(f"{flag}: expected a non-negative number of pixels, got {v!r}")
    return float(v), how


def _R12(doc: dict, src: str):
    import numpy as np

    from study.errors import InputError
    from study.io import as_points, field

    R12 = as_points(field(doc, "R12", src), f"{src}: R12", (3, 3))
    if not (np.abs(R12.T @ R12 - np.eye(3)).max() < 1e-6 and np.linalg.det(R12) > 0):
        raise InputError(f"{src}: R12: not a rotation matrix (orthonormal with det +1)")
    return R12


def _read(args, known: tuple[str, ...]):
    from study.cli.checks import known_keys
    from study.errors import InputError
    from study.io import read_json, shown

    src = shown(args.input)
    doc = read_json(args.input)
    if not isinstance(doc, dict):
        raise InputError(f"{src}: expected a JSON object")
    known_keys(doc, known, src)
    return doc, src


def _camera_pose(args: argparse.Namespace) -> dict:
    import math

    import numpy as np

    from study.cli.checks import check_quad, known_keys
    from study.errors import InputError
    from study.geometry.assessed import assess_camera_pose
    from study.io import as_points, field

    doc, src = _read(args, ("camera1", "camera2", "corners1", "corners2", "rectangle", "noise_px"))
    K1, K1c = _camera(doc, "camera1", src)
    c1 = as_points(field(doc, "corners1", src), f"{src}: corners1", (4, 2))
    check_quad(c1, f"{src}: corners1")
    two = "corners2" in doc or "camera2" in doc
    K2 = K2c = c2 = None
    if two:
        K2, K2c = _camera(doc, "camera2", src)
        c2 = as_points(field(doc, "corners2", src), f"{src}: corners2", (4, 2))
        check_quad(c2, f"{src}: corners2")
    half = None
    if "rectangle" in doc:
        rect = doc["rectangle"]
        if not isinstance(rect, dict):
            raise InputError(f"{src}: rectangle: expected an object {{a, b}} (half-sides, mm)")
        known_keys(rect, ("a", "b"), f"{src}: rectangle")
        ab = []
        for k in ("a", "b"):
            v = field(rect, k, f"{src}: rectangle")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise InputError(f"{src}: rectangle.{k}: expected a positive number (mm), got {v!r}")
            ab.append(float(v))
        half = (ab[0], ab[1])
    sigma, how = _noise(args, doc, src)
    ans = _named(lambda: assess_camera_pose(c1, K1, c2, K2, noise_px=sigma, half_sides=half, method=args.method,
                                            K1_cov=K1c, K2_cov=K2c), src)
    out: dict = {}
    for j, cam in enumerate(ans.cameras, start=1):
        out[f"R{j}w"] = cam.R
        out[f"R{j}w_std_deg"] = cam.std_deg
        out[f"R{j}w_bound95_deg"] = cam.bound95_deg
        out[f"aspect{j}"] = {"value": cam.aspect, "stderr": cam.aspect_std}
        if cam.t is not None:
            out[f"t{j}_mm"] = cam.t
            out[f"t{j}_stderr_mm"] = np.sqrt(np.clip(np.diag(cam.t_cov), 0.0, None))
            out[f"t{j}_cov_mm2"] = cam.t_cov
    if ans.R12 is not None:
        out["R12"] = ans.R12
        out["R12_std_deg"] = ans.R12_std_deg
        out["R12_bound95_deg"] = ans.R12_bound95_deg
    out["noise_px"] = sigma
    out["noise_source"] = how
    out["warnings"] = ans.warnings
    return out


def _lines_of(items, src: str, key: str):
    import numpy as np

    from study.cli.checks import known_keys
    from study.errors import InputError
    from study.io import as_points, field

    if not isinstance(items, list) or not items:
        raise InputError(f"{src}: {key}: expected a non-empty list of {{points1, points2}}")
    for i, ln in enumerate(items):
        if isinstance(ln, dict):
            known_keys(ln, ("points1", "points2"), f"{src}: {key}[{i}]")
    p1 = np.stack([as_points(field(ln, "points1", f"{src}: {key}[{i}]"), f"{src}: {key}[{i}].points1", (2, 2))
                   for i, ln in enumerate(items)])
    p2 = np.stack([as_points(field(ln, "points2", f"{src}: {key}[{i}]"), f"{src}: {key}[{i}].points2", (2, 2))
                   for i, ln in enumerate(items)])
    return p1, p2


def _min_angle(args) -> float:
    import math

    from study.errors import InputError
    from study.geometry.pose import MIN_PLANE_ANGLE_DEG

    ang = MIN_PLANE_ANGLE_DEG if args.min_plane_angle is None else args.min_plane_angle
    if not (math.isfinite(ang) and 0 <= ang < 90):
        raise InputError(f"--min-plane-angle: expected a number in [0, 90), got {ang!r}")
    return ang


def _line_pose(args: argparse.Namespace) -> dict:
    import math

    from study.errors import DegenerateGeometryError
    from study.geometry.assessed import assess_line_pose
    from study.io import field

    doc, src = _read(args, ("camera1", "camera2", "R12", "lines", "noise_px"))
    (K1, _), (K2, _) = _camera(doc, "camera1", src), _camera(doc, "camera2", src)
    R12 = _R12(doc, src)
    p1, p2 = _lines_of(field(doc, "lines", src), src, "lines")
    sigma, how = _noise(args, doc, src)
    ans = _named(lambda: assess_line_pose(p1, p2, K1, K2, R12, noise_px=sigma, min_plane_angle_deg=_min_angle(args)),
                 src)
    if all(s != "ok" for s in ans.status):
        raise DegenerateGeometryError(f"{src}: lines: line 0: {ans.status[0]} (no line answered)")

    def num(x):
        return float(x) if math.isfinite(float(x)) else None

    warns = [f"line {i}: {w}" for i, ws in enumerate(ans.warnings) for w in ws]
    return {"directions_c1": [None if s != "ok" else [float(v) for v in d] for d, s in zip(ans.directions, ans.status)],
            "status": ans.status, "std_deg": [num(x) for x in ans.std_deg],
            "bound95_deg": [num(x) for x in ans.bound95_deg],
            "plane_angle_deg": [num(x) for x in ans.plane_angle_deg], "noise_px": sigma, "noise_source": how,
            "warnings": warns}


def _plane_pose(args: argparse.Namespace) -> dict:
    from study.geometry.assessed import assess_plane_pose
    from study.io import as_points, field

    doc, src = _read(args, ("camera1", "camera2", "R12", "points1", "points2", "noise_px"))
    (K1, _), (K2, _) = _camera(doc, "camera1", src), _camera(doc, "camera2", src)
    R12 = _R12(doc, src)
    p1 = as_points(field(doc, "points1", src), f"{src}: points1", (None, 2))
    p2 = as_points(field(doc, "points2", src), f"{src}: points2", (None, 2))
    sigma, how = _noise(args, doc, src)
    ang = None if args.min_plane_angle is None else _min_angle(args)  # default: none (assess_plane_pose)
    ans = _named(lambda: assess_plane_pose(p1, p2, K1, K2, R12, noise_px=sigma, min_plane_angle_deg=ang), src)
    return {"normal_c1": ans.normal, "std_deg": ans.std_deg, "bound95_deg": ans.bound95_deg,
            "points_used": [0] + ans.used, "points_dropped": [{"index": i, "reason": r} for i, r in ans.dropped],
            "noise_px": sigma, "noise_source": how, "warnings": ans.warnings}


def _cuboid_pose(args: argparse.Namespace) -> dict:
    from study.errors import InputError
    from study.geometry.assessed import assess_cuboid_pose
    from study.io import field

    doc, src = _read(args, ("camera1", "camera2", "R12", "edges", "noise_px"))
    (K1, _), (K2, _) = _camera(doc, "camera1", src), _camera(doc, "camera2", src)
    R12 = _R12(doc, src)
    p1, p2 = _lines_of(field(doc, "edges", src), src, "edges")
    if len(p1) != 3:
        raise InputError(f"{src}: edges: expected 3 edges (along the cuboid's x, y and z axes), got {len(p1)}")
    sigma, how = _noise(args, doc, src)
    ans = _named(lambda: assess_cuboid_pose(p1, p2, K1, K2, R12, noise_px=sigma, min_plane_angle_deg=_min_angle(args)),
                 f"{src}: edges")
    return {"R_c1": ans.R, "std_deg": ans.std_deg, "bound95_deg": ans.bound95_deg, "directions_c1": ans.directions,
            "noise_px": sigma, "noise_source": how, "warnings": ans.warnings}


def _named(fn, prefix: str):
    """Run ``fn``; prefix a StudyError's message with the input it came from."""
    from study.errors import StudyError
    try:
        return fn()
    except StudyError as exc:
        msg = str(exc)
        raise type(exc)(msg if msg.startswith(prefix) else f"{prefix}: {msg}") from None


def run(args: argparse.Namespace) -> int:
    from study.cli.checks import emit
    from study.io import shown

    fn = {"camera-pose": _camera_pose, "line-pose": _line_pose, "plane-pose": _plane_pose,
          "cuboid-pose": _cuboid_pose}[args.command]
    out = fn(args)
    sys.stdout.write(emit(out, shown(args.input)))
    return 0
