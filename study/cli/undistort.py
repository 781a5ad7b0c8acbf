"""``study undistort CAMERA.yml IMAGE... --out DIR``: photographs with the lens distortion of a calibration removed.

Reads an OpenCV calibration file (``camera_matrix``, ``distortion_coefficients``; what ``study calibrate-images
--out`` writes as ``camera.yml``), removes the distortion of every image with OpenCV's model (``cv2.undistort``,
the same camera matrix for the result, so a straight edge in space is straight in the output) and writes
``DIR/NAME_undistorted.png`` per image (written as a whole, :class:`study.io.OutputFolder`). Prints ``{"camera", "K", "distortion", "images": [{"index", "image",
"output"}], "outputs"}``. Bad input (no such file, not a calibration file, an unreadable image, an image whose
size is not the calibration's ``image_width`` x ``image_height``) exits with status 2 and one line naming it.
"""
from __future__ import annotations

import argparse
import sys

EPILOG = """input: CAMERA.yml (OpenCV's FileStorage keys camera_matrix, distortion_coefficients, optional image_width,
  image_height) and photographs of that camera
example (the calibration that calibrate-images' example wrote, on two of its photographs):
$ study undistort cam/camera.yml left01.jpg left02.jpg --out undistorted
output: {"camera", "K", "distortion", "images": [{"index", "image", "output"}], "outputs": {"dir", "files"}}"""


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.add_argument("camera", metavar="CAMERA.yml", help="OpenCV calibration file (camera_matrix, distortion_coefficients)")
    parser.add_argument("images", nargs="+", metavar="IMAGE", help="photographs (PNG, JPEG, ...) of that camera")
    parser.add_argument("--out", metavar="DIR", required=True, help="write NAME_undistorted.png here")


def run(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from study.cli.checks import emit, read_known_camera
    from study.errors import InputError
    from study.io import OutputFolder
    from study.world.images import write_png
    from study.world.photo import read_photo

    k4, d, size = read_known_camera(args.camera, flag="CAMERA.yml", size=True)
    folder = OutputFolder(args.out, "undistort")  # checked before the work; written as a whole at the end
    K = np.array([[k4[0], 0.0, k4[2]], [0.0, k4[1], k4[3]], [0.0, 0.0, 1.0]])
    imgs = []
    for path in args.images:  # every image read and checked before anything is written
        img = read_photo(path)
        if size is not None and (img.shape[1], img.shape[0]) != size:
            raise InputError(f"{path}: {img.shape[1]}x{img.shape[0]} image, but {args.camera} calibrates "
                             f"{size[0]}x{size[1]} images")
        imgs.append(img)
    rows, files, seen = [], [], set()
    with folder as out_dir:
        for i, (path, img) in enumerate(zip(args.images, imgs)):
            stem = path.replace("\\", "/").rsplit("/", 1)[-1].rsplit(".", 1)[0]
            name = f"{stem}_undistorted.png" if stem not in seen else f"{stem}_{i + 1:02d}_undistorted.png"
            seen.add(stem)
            und = cv2.undistort(img, K, d)
            write_png(out_dir / name, und if und.ndim == 3 else np.repeat(und[..., None], 3, axis=2))
            rows.append({"index": i, "image": path.replace("\\", "/").rsplit("/", 1)[-1], "output": name})
            files.append(name)
    out = {"camera": args.camera, "K": K.tolist(), "distortion": [float(x) for x in d], "images": rows,
           "outputs": {"dir": str(folder.given), "files": files}}
    sys.stdout.write(emit(out, "undistort"))
    return 0
