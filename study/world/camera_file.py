"""The camera file ``camera.yml``: OpenCV's calibration file (``cv2.FileStorage`` YAML), read and written.

The keys are those of OpenCV's calibration sample: ``image_width``, ``image_height``, ``camera_matrix`` (3x3),
``distortion_coefficients`` (k1, k2, p1, p2, k3 as a 5x1 matrix), optionally ``avg_reprojection_error``, and
``study_version`` (the package that wrote it). ``cv2.FileStorage(path, cv2.FILE_STORAGE_READ)`` reads what
:func:`write_camera_yml` writes; :func:`read_camera_yml` reads it back and any OpenCV calibration file (YAML, XML or
JSON) with ``camera_matrix`` and ``distortion_coefficients``. Model (1) has no skew: a camera matrix is
``[[kx, 0, u0], [0, ky, v0], [0, 0, 1]]``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import study
from study.errors import InputError
from study.geometry.camera import Intrinsics, check_focal_lengths
from study.io import atomic_write, shown


@dataclass(frozen=True)
class CameraFile:
    """What a camera file holds: ``intrinsics``, ``distortion`` (OpenCV's k1, k2, p1, p2, k3), ``image_size``
    ``(W, H)`` or None, ``rms_px`` (``avg_reprojection_error``) or None, ``version`` (``study_version``) or None."""

    intrinsics: Intrinsics
    distortion: np.ndarray
    image_size: tuple[int, int] | None = None
    rms_px: float | None = None
    version: str | None = None


def _silence_opencv() -> None:
    import cv2

    try:  # OpenCV logs its parse errors on stderr itself: the one-line error says it
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    except AttributeError:
        pass


def write_camera_yml(path: str | os.PathLike, camera: Intrinsics | dict | np.ndarray, distortion=None,
                     image_size: tuple[int, int] | None = None, rms_px: float | None = None) -> Path:
    """Write OpenCV's calibration file (atomically: a temporary file, then a rename).

    Parameters
    ----------
    path : str or path
        The file to write (``.yml`` or ``.yaml``: YAML; ``.xml``, ``.json``: OpenCV's other formats).
    camera : Intrinsics, mapping {kx, ky, u0, v0} or array [kx, ky, u0, v0]
        The intrinsics of model (1).
    distortion : array of 5, optional
        OpenCV's k1, k2, p1, p2, k3 (default: none, zeros).
    image_size : (W, H), optional
        Written as ``image_width``, ``image_height`` when given.
    rms_px : float, optional
        Written as ``avg_reprojection_error`` when given.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import pathlib, tempfile, cv2
    >>> from study import Intrinsics, write_camera_yml, read_camera_yml
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = write_camera_yml(pathlib.Path(d) / "camera.yml", Intrinsics(2499.9, 2364.1, 367.4, 285.2),
    ...                             image_size=(768, 576))
    ...     fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)    # OpenCV reads it
    ...     print(fs.getNode("camera_matrix").mat()[0, 0], fs.getNode("image_width").real())
    ...     fs.release()
    ...     print(read_camera_yml(path).intrinsics)
    2499.9 768.0
    Intrinsics(kx=2499.9, ky=2364.1, u0=367.4, v0=285.2)
    """
    import cv2

    if isinstance(camera, Intrinsics):
        K = camera
    elif isinstance(camera, dict):
        K = Intrinsics.from_mapping(camera)
    else:
        K = Intrinsics(*np.asarray(camera, dtype=float).reshape(4))
    d = np.zeros(5) if distortion is None else np.asarray(distortion, dtype=float).reshape(-1)
    if d.size != 5 or not np.all(np.isfinite(d)):
        raise InputError(f"distortion: expected 5 finite numbers (k1, k2, p1, p2, k3), got {d.size}")
    fmt = {".xml": cv2.FILE_STORAGE_FORMAT_XML, ".json": cv2.FILE_STORAGE_FORMAT_JSON}.get(
        Path(path).suffix.lower(), cv2.FILE_STORAGE_FORMAT_YAML)

    def _w(tmp: str) -> None:
        fs = cv2.FileStorage(tmp, cv2.FILE_STORAGE_WRITE | fmt)
        if image_size is not None:
            fs.write("image_width", int(image_size[0]))
            fs.write("image_height", int(image_size[1]))
        fs.write("camera_matrix", K.matrix)
        fs.write("distortion_coefficients", d.reshape(5, 1))
        if rms_px is not None:
            fs.write("avg_reprojection_error", float(rms_px))
        fs.write("study_version", str(study.__version__))
        fs.release()

    return atomic_write(path, _w)


def read_camera_yml(path: str | os.PathLike, name: str | None = None) -> CameraFile:
    """Read an OpenCV calibration file (YAML, XML or JSON with ``camera_matrix`` and ``distortion_coefficients``).

    Parameters
    ----------
    path : str or path
        The file, e.g. the ``camera.yml`` of ``study calibrate-images --out``.
    name : str, optional
        How messages name the file (default: the path).

    Returns
    -------
    CameraFile
        The intrinsics, distortion (5: k1, k2, p1, p2, k3; fewer in the file are padded with zeros), image size,
        RMS and the writing version when the file has them.

    Raises
    ------
    InputError
        No such file, not an OpenCV calibration file, a camera matrix with skew or without positive focal lengths,
        or rational / prism distortion terms (not modelled).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from study import Intrinsics, write_camera_yml, read_camera_yml
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = write_camera_yml(pathlib.Path(d) / "camera.yml", Intrinsics(530.0, 531.0, 320.0, 240.0),
    ...                             [-0.28, 0.1, 0.0, 0.0, 0.0], (640, 480))
    ...     cam = read_camera_yml(path)
    >>> cam.image_size, cam.distortion[:2].tolist()
    ((640, 480), [-0.28, 0.1])
    """
    import cv2

    label = shown(path) if name is None else name
    if not os.path.isfile(path):
        raise InputError(f"{label}: no such file")
    bad = InputError(f"{label}: not an OpenCV calibration file (YAML, XML or JSON with camera_matrix and "
                     "distortion_coefficients)")
    _silence_opencv()
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        if not fs.isOpened():
            raise bad
        K = fs.getNode("camera_matrix").mat()
        d = fs.getNode("distortion_coefficients").mat()
        w, h = fs.getNode("image_width"), fs.getNode("image_height")
        size = (int(w.real()), int(h.real())) if not (w.empty() or h.empty()) else None
        r = fs.getNode("avg_reprojection_error")
        rms = None if r.empty() else float(r.real())
        v = fs.getNode("study_version")
        version = None if v.empty() else v.string()
        fs.release()
    except (cv2.error, SystemError):
        raise bad from None
    if K is None or np.shape(K) != (3, 3) or not np.all(np.isfinite(K)) or not (K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(f"{label}: 'camera_matrix' must be a finite 3x3 matrix with fx, fy > 0")
    check_focal_lengths(K[0, 0], K[1, 1], f"{label}: camera_matrix")
    if d is None or np.size(d) not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(d)):
        raise InputError(f"{label}: 'distortion_coefficients' must hold 4, 5, 8, 12 or 14 finite numbers")
    d = np.ravel(d).astype(float)
    if np.size(d) > 5 and np.any(d[5:] != 0):
        raise InputError(f"{label}: only k1, k2, p1, p2, k3 are modelled (rational and prism terms must be 0)")
    d = np.concatenate([d[:5], np.zeros(max(0, 5 - d.size))])
    if size is not None and not (size[0] > 0 and size[1] > 0):
        size = None
    return CameraFile(Intrinsics(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])), d, size, rms,
                      version)
