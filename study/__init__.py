"""Reference reproduction of Xu, Li, Shen, Tan, "New Pose-Detection Method for Self-Calibrated Cameras Based on
Parallel Lines and Its Application in Visual Control System", IEEE TSMC-B 36(5), 2006.

Conventions (paper Sec. II; stated once, here and in README): camera frame with its origin at the optical
centre, z along the optical axis into the scene, x to the right, y down; model (1) ``u = kx x/z + u0``,
``v = ky y/z + v0`` with pixel centres at integer coordinates (OpenCV's convention); extrinsics (2)
``x_c = R x_w + t``; ``aRb`` maps vectors written in frame b into frame a; lengths in millimetres.

The public API (imported lazily, so ``import study`` stays cheap)::

    from study import Intrinsics, Camera, calibrate, refine, cramer_rao_bound
    from study import rotation_from_parallels, relative_rotation, line_direction, plane_normal, cuboid_rotation
    from study import cross_ratio_distance, detect_rectangle
    from study import StudyError, InputError, DegenerateGeometryError, FeatureError, RenderError

Layers (subpackages): :mod:`study.geometry` (the estimators, pure numpy), :mod:`study.control` (the Sec. V law),
:mod:`study.world` (scene specs, rendering, features, observers, robot), :mod:`study.experiments` (studies),
:mod:`study.output` (figures, claims, report), :mod:`study.cli` (the ``study`` command).
"""
from __future__ import annotations

from study import signals as _signals

if _signals.is_command_process():  # the ``study`` command: SIGINT/SIGTERM from its first line on (study.signals)
    _signals.install_early()

import importlib
from typing import Any

from study.errors import DegenerateGeometryError, FeatureError, InputError, RenderError, StudyError


#: public name -> module that defines it
_LAZY = {
    "Intrinsics": "study.geometry.camera",
    "Camera": "study.geometry.camera",
    "calibrate": "study.geometry.calibration",
    "refine": "study.geometry.refine",
    "cramer_rao_bound": "study.geometry.refine",
    "rotation_from_parallels": "study.geometry.pose",
    "rotation_from_rectangle": "study.geometry.pose",
    "relative_rotation": "study.geometry.pose",
    "line_direction": "study.geometry.pose",
    "plane_normal": "study.geometry.pose",
    "cuboid_rotation": "study.geometry.pose",
    "cross_ratio_distance": "study.geometry.cross_ratio",
    "detect_rectangle": "study.world.features",
    # the assessed pipelines of the command line: answers with error bars, warnings and refusals
    "assess_calibration": "study.geometry.assessed",
    "assess_camera_pose": "study.geometry.assessed",
    "assess_line_pose": "study.geometry.assessed",
    "assess_plane_pose": "study.geometry.assessed",
    "assess_cuboid_pose": "study.geometry.assessed",
    "calibrate_images": "study.experiments.real",
    # files and synthetic data
    "read_camera_yml": "study.world.camera_file",
    "write_camera_yml": "study.world.camera_file",
    "synthetic_views": "study.world.sampling",
}

__all__ = sorted(_LAZY) + ["StudyError", "InputError", "DegenerateGeometryError", "FeatureError", "RenderError",
                           "__version__"]


def _version() -> str:
    """The package's version from its metadata (pyproject.toml's ``version``, the one place it is written); in a
    source checkout that was never installed, read from that pyproject.toml."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("study")
    except PackageNotFoundError:
        from pathlib import Path

        try:
            import tomllib
        except ImportError:  # Python 3.10: no TOML reader in the standard library
            return "0+unknown"

        pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
        try:
            project = tomllib.loads(pyproject.read_text(encoding="utf-8")).get("project", {})
        except (OSError, tomllib.TOMLDecodeError):
            return "0+unknown"
        return str(project.get("version", "0+unknown")) if project.get("name") == "study" else "0+unknown"


def __getattr__(name: str) -> Any:
    if name == "__version__":
        value = _version()
        globals()[name] = value
        return value
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'study' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
