"""``study undistort CAMERA.yml IMAGE... --out DIR``: against cv2.undistort directly, straight lines come out
straight, and the bad-input contract (exit 2, one line)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study.world.drawn import chessboard_truth, draw_chessboard
from study.world.images import read_png, write_png

STUDY = shutil.which("study", path=str(Path(sys.executable).parent)) or shutil.which("study")
ENV = {k: v for k, v in os.environ.items() if k != "STUDY_DEBUG"}
KM = np.array([[530.0, 0, 335.0], [0, 532.0, 236.0], [0, 0, 1]])
DIST = np.array([-0.28, 0.10, 0.001, -0.0005, 0.0])
SIZE = (640, 480)


def study(*args):
    return subprocess.run([STUDY, *map(str, args)], capture_output=True, text=True, env=ENV, timeout=300)


def write_camera(path, K=KM, d=DIST, size=SIZE):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", size[0])
    fs.write("image_height", size[1])
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", d.reshape(5, 1))
    fs.release()


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("und")
    R = Rotation.from_euler("xyz", [20, -15, 10], degrees=True).as_matrix()
    t = np.array([-4.0, -2.5, 11.0])
    img = draw_chessboard(SIZE, R, t, KM, DIST, seed=1)
    write_png(d / "board.png", np.repeat(img[..., None], 3, axis=2))
    write_camera(d / "camera.yml")
    return d, R, t


def test_same_pixels_as_cv2_undistort_and_straight_rows(scene, tmp_path):
    d, R, t = scene
    p = study("undistort", d / "camera.yml", d / "board.png", "--out", tmp_path / "o")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["images"] == [{"index": 0, "image": "board.png", "output": "board_undistorted.png"}]  # as every command
    got = read_png(tmp_path / "o" / "board_undistorted.png")
    src = read_png(d / "board.png")
    want = cv2.undistort(src, KM, DIST)
    assert got.shape == want.shape and np.array_equal(got, want)
    # the corners' ideal (lens-free) positions are where the undistorted image has its corners
    ok, c = cv2.findChessboardCorners(got[..., 0], (9, 6))
    assert ok
    c = cv2.cornerSubPix(got[..., 0], c, (5, 5), (-1, -1), (3, 30, 0.001)).reshape(-1, 2)
    ideal = chessboard_truth(R, t, KM, None).reshape(-1, 2)
    err = np.min(np.linalg.norm(c[:, None] - ideal[None], axis=-1), axis=1)
    assert np.median(err) < 0.3 and err.max() < 1.0


@pytest.mark.parametrize("case,msg", [
    ("nofile", "no such file"), ("notcal", "not an OpenCV calibration file"), ("size", "calibrates 640x480"),
    ("badimg", "board.txt"), ("noout", "--out")])
def test_bad_input_exits_2_with_one_line(scene, tmp_path, case, msg):
    d, _, _ = scene
    cam, img, extra = d / "camera.yml", d / "board.png", ["--out", tmp_path / "o"]
    if case == "nofile":
        cam = tmp_path / "missing.yml"
    elif case == "notcal":
        cam = tmp_path / "bad.yml"
        cam.write_text("hello: [1, 2\n")
    elif case == "size":
        img = tmp_path / "small.png"
        write_png(img, np.zeros((240, 320, 3), np.uint8))
    elif case == "badimg":
        img = tmp_path / "board.txt"
        img.write_text("not an image")
    elif case == "noout":
        extra = []
    p = study("undistort", cam, img, *extra)
    assert p.returncode == 2 and p.stdout == "", p.stderr
    assert p.stderr.count("\n") == 1 and msg in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
