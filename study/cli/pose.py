"""``study camera-pose POSE.json`` and ``study line-pose LINES.json`` (Sec. IV).

camera-pose reads ``{"camera1": {kx, ky, u0, v0}, "camera2": {...}, "corners1": [[u, v] x 4],
"corners2": [[u, v] x 4]}`` (one rectangle's corners P1..P4 in each image) and prints
``{"R1w": 3x3, "R2w": 3x3, "R12": 3x3}``; the columns of R1w are the world axes in camera 1.

line-pose reads ``{"camera1": {...}, "camera2": {...}, "R12": 3x3, "lines": [{"points1": [[u, v], [u, v]],
"points2": [[u, v], [u, v]]}, ...]}`` and prints ``{"directions_c1": [[x, y, z], ...]}`` (unit, oriented
from the first to the second camera-1 point).

Bad input (missing field, wrong shape, booleans or strings for numbers, non-finite numbers, corners that are
not a convex quadrilateral in the order P1..P4, degenerate geometry) raises a StudyError:
study.cli prints one line naming the input and exits with status 2.
"""
from __future__ import annotations

import argparse
import sys


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    if name == "camera-pose":
        parser.add_argument("pose_json", metavar="POSE.json", help="two cameras' intrinsics and the corners P1..P4 "
                            "of one rectangle in each image")
        parser.add_argument("--method", choices=("svd", "paper"), default="svd",
                            help="null vector by SVD (default) or the paper's normalized least squares (28)-(29)")
    else:
        parser.add_argument("lines_json", metavar="LINES.json", help="two cameras' intrinsics, R12 and two image "
                            "points of each line in each camera")
        parser.add_argument("--min-plane-angle", type=float, default=None, metavar="DEG",
                            help="smallest angle between a line's interpretation planes (default: study.geometry.pose's)")


def _camera(doc: dict, key: str, src: str):
    from study.geometry.camera import Intrinsics
    from study.io import field
    return Intrinsics.from_mapping(field(doc, key, src), f"{src}: {key}")


def _camera_pose(args: argparse.Namespace) -> dict:
    from study.io import as_points, field, read_json
    from study.geometry.pose import relative_rotation, rotation_from_rectangle

    src = args.pose_json
    doc = read_json(src)
    K1, K2 = _camera(doc, "camera1", src), _camera(doc, "camera2", src)
    c1 = as_points(field(doc, "corners1", src), f"{src}: corners1", (4, 2))
    c2 = as_points(field(doc, "corners2", src), f"{src}: corners2", (4, 2))
    from study.cli.checks import check_quad
    check_quad(c1, f"{src}: corners1")
    check_quad(c2, f"{src}: corners2")
    R1w = _named(lambda: rotation_from_rectangle(c1, K1, args.method), f"{src}: corners1")
    R2w = _named(lambda: rotation_from_rectangle(c2, K2, args.method), f"{src}: corners2")
    return {"R1w": R1w, "R2w": R2w, "R12": relative_rotation(R1w, R2w)}


def _line_pose(args: argparse.Namespace) -> dict:
    import numpy as np

    from study.errors import InputError
    from study.io import as_points, field, read_json
    from study.geometry.pose import MIN_PLANE_ANGLE_DEG, line_direction

    src = args.lines_json
    doc = read_json(src)
    K1, K2 = _camera(doc, "camera1", src), _camera(doc, "camera2", src)
    R12 = as_points(field(doc, "R12", src), f"{src}: R12", (3, 3))
    if not (np.abs(R12.T @ R12 - np.eye(3)).max() < 1e-6 and np.linalg.det(R12) > 0):
        raise InputError(f"{src}: R12: not a rotation matrix (orthonormal with det +1)")
    lines = field(doc, "lines", src)
    if not isinstance(lines, list) or not lines:
        raise InputError(f"{src}: lines: expected a non-empty list of {{points1, points2}}")
    p1 = np.stack([as_points(field(ln, "points1", f"{src}: lines[{i}]"), f"{src}: lines[{i}].points1", (2, 2))
                   for i, ln in enumerate(lines)])
    p2 = np.stack([as_points(field(ln, "points2", f"{src}: lines[{i}]"), f"{src}: lines[{i}].points2", (2, 2))
                   for i, ln in enumerate(lines)])
    ang = MIN_PLANE_ANGLE_DEG if args.min_plane_angle is None else args.min_plane_angle
    d = _named(lambda: line_direction(p1, p2, K1, K2, R12, ang), f"{src}: lines")
    return {"directions_c1": d}


def _named(fn, prefix: str):
    """Run ``fn``; prefix a StudyError's message with the input it came from."""
    from study.errors import StudyError
    try:
        return fn()
    except StudyError as exc:
        raise type(exc)(f"{prefix}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    from study.cli.checks import emit
    out = _camera_pose(args) if args.command == "camera-pose" else _line_pose(args)
    sys.stdout.write(emit(out, args.pose_json if args.command == "camera-pose" else args.lines_json))
    return 0
