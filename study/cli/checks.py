"""Input checks shared by the ``study`` sub-commands (the error contract of study.cli).

Each check raises :class:`study.errors.InputError` with one line naming the input and the problem.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from study.errors import InputError


def quad_order_problem(c: np.ndarray) -> str | None:
    """Why corners P1..P4 (4, 2) cannot be a rectangle's image in the order of Fig. 1, or None.

    The image of a rectangle in front of a camera is a convex quadrilateral, so walking P1 -> P2 -> P3 -> P4
    turns the same way at every corner (clockwise seen from the front, anticlockwise from the back). Mixed
    turns mean a self-intersecting ("bow-tie") or re-entrant quadrilateral: corners out of order or not a
    rectangle. Collinear or coincident corners (zero turns) are left to the estimators, which name them.
    """
    c = np.asarray(c, dtype=float)
    scale = float(np.max(np.abs(c)))
    if not (np.isfinite(scale) and scale > 0):
        return None
    c = c / scale  # |c| <= 1: no overflow below, the turn signs are unchanged
    e = np.roll(c, -1, axis=0) - c
    f = np.roll(e, -1, axis=0)
    z = e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]
    tol = 1e-12
    if np.any(z > tol) and np.any(z < -tol):
        return "P1..P4 are not a convex quadrilateral (self-intersecting or out of order; expected the order of Fig. 1)"
    return None


def check_quad(c: np.ndarray, name: str) -> None:
    problem = quad_order_problem(c)
    if problem:
        raise InputError(f"{name}: {problem}")


def image_size(value: Any, name: str) -> tuple[int, int]:
    """``[W, H]``: two positive integers (:func:`study.io.image_size_of`, the one reader of every input)."""
    from study.io import image_size_of

    return image_size_of(value, name)


def known_keys(obj: dict, known: tuple[str, ...], name: str) -> None:
    """Refuse a key of ``obj`` not in ``known`` (a misspelt key, e.g. ``colour``, would otherwise be ignored)."""
    unknown = sorted(str(k) for k in obj if k not in known)
    if unknown:
        from study.io import shown

        raise InputError(f"{name}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, map(shown, unknown)))} "
                         f"(known: {', '.join(known)})")


def check_in_image(c: np.ndarray, size: tuple[int, int], name: str) -> None:
    """Every point ``[u, v]`` inside the image ``[-0.5, W - 0.5] x [-0.5, H - 0.5]`` (pixel centres at integers)."""
    W, H = size
    out = (c[..., 0] < -0.5) | (c[..., 0] > W - 0.5) | (c[..., 1] < -0.5) | (c[..., 1] > H - 0.5)
    if np.any(out):
        i = int(np.argwhere(out.reshape(-1))[0][0])
        u, v = c.reshape(-1, 2)[i]
        raise InputError(f"{name}: P{i + 1} = ({u:.6g}, {v:.6g}) is outside the {W}x{H} image")


#: How far outside the image a corner may lie, in image sizes: a corner is the intersection of two fitted edges
#: and stays exact when the sheet runs out of the frame or a hand covers it; beyond this it is absurd input.
MAX_IMAGE_SIZES_OUT = 100


def check_near_image(c: np.ndarray, size: tuple[int, int], name: str, sizes: float = MAX_IMAGE_SIZES_OUT) -> None:
    """Every point ``[u, v]`` within ``sizes`` image sizes of the image (corners outside the image are valid:
    intersections of edges; only absurdly distant ones are refused)."""
    W, H = size
    du = np.maximum(np.maximum(-0.5 - c[..., 0], c[..., 0] - (W - 0.5)), 0.0) / W
    dv = np.maximum(np.maximum(-0.5 - c[..., 1], c[..., 1] - (H - 0.5)), 0.0) / H
    out = np.maximum(du, dv) > sizes
    if np.any(out):
        i = int(np.argwhere(out.reshape(-1))[0][0])
        u, v = c.reshape(-1, 2)[i]
        raise InputError(f"{name}: P{i + 1} = ({u:.6g}, {v:.6g}) is more than {sizes:g} image sizes outside "
                         f"the {W}x{H} image")


def output_dir(path: str | os.PathLike, flag: str = "--out") -> Path:
    """Create the folder ``path`` (or accept an existing one) for files added one by one (a cache); refuse an empty
    name, a file or an unwritable place. A command's ``--out`` is :class:`study.io.OutputFolder` instead (written as
    a whole, foreign files refused)."""
    from study.io import shown

    if str(path).strip() == "":
        raise InputError(f"{flag}: expected a directory name, got an empty string")
    out = Path(path)
    name = shown(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{flag} {name}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{flag} {name}: cannot create the directory ({exc.strerror or exc})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {name}: not writable")
    return out


#: Indentation of the JSON a command prints: None (the default) prints one compact line; ``--json-indent N`` (every
#: command, set by :func:`study.cli.main.main`) N spaces per level, for people.
JSON_INDENT: int | None = None


def emit(obj: Any, what: str) -> str:
    """JSON text of a command's result (one line, or indented by :data:`JSON_INDENT`); a non-finite number in it is
    degenerate input, not NaN on stdout."""
    import json

    from study.errors import DegenerateGeometryError
    from study.io import _jsonable

    try:
        data = _jsonable(obj)
    except ValueError:
        raise DegenerateGeometryError(f"{what}: the result is not finite (degenerate input)") from None
    return json.dumps(data, indent=JSON_INDENT, allow_nan=False) + "\n"


def read_known_camera(path: str, flag: str = "--known-distortion", size: bool = False):
    """(K (4,), coefficients (5,)) from an OpenCV calibration file (:func:`study.world.camera_file.read_camera_yml`);
    with ``size`` also its (image_width, image_height) or None when the file has none. Errors name ``flag``."""
    from study.world.camera_file import read_camera_yml

    cam = read_camera_yml(path, f"{flag} {path}")
    if size:
        return cam.intrinsics.array, cam.distortion, cam.image_size
    return cam.intrinsics.array, cam.distortion
