"""``study calibrate-images`` as the installed command, on photographs drawn through a known lens
(study.world.drawn; the truth is the drawing's camera), and its bad-input contract; ``study calibrate`` now accepts
corners outside the image."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study.geometry.camera import C1, Intrinsics, project_world, rectangle_corners
from study.io import MANIFEST
from study.world.drawn import draw_chessboard, draw_quad
from study.world.images import write_png
from study.world.sampling import ViewSampling, sample_rectangle_views

STUDY = shutil.which("study", path=str(Path(sys.executable).parent)) or shutil.which("study")
ENV = dict(os.environ)
ENV.pop("STUDY_DEBUG", None)
KM = np.array([[530.0, 0, 335.0], [0, 532.0, 236.0], [0, 0, 1]])
K4 = np.array([530.0, 532.0, 335.0, 236.0])
DIST = np.array([-0.28, 0.10, 0.0, 0.0, 0.0])
SIZE = (640, 480)


def study(*args):
    return subprocess.run([STUDY, *map(str, args)], capture_output=True, text=True, env=ENV, timeout=300)


def strict(text):
    def bad(c):
        raise AssertionError(f"non-finite {c} in the JSON output")
    return json.loads(text, parse_constant=bad)


def poses(n, seed, t_range):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        R = Rotation.from_euler("xyz", rng.uniform([-35, -35, -30], [35, 35, 30]), degrees=True).as_matrix()
        out.append((R, rng.uniform(*t_range)))
    return out


@pytest.fixture(scope="module")
def boards(tmp_path_factory):
    d = tmp_path_factory.mktemp("boards")
    paths = []
    for i, (R, t) in enumerate(poses(7, 11, ([-4.5, -3.0, 10.5], [-3.5, -2.0, 12.5]))):
        img = draw_chessboard(SIZE, R, t, KM, DIST, seed=i, jpeg=95)
        paths.append(d / f"board{i}.png")
        write_png(paths[-1], np.repeat(img[..., None], 3, axis=2))
    return paths


@pytest.fixture(scope="module")
def chess_run(boards, tmp_path_factory):
    out = tmp_path_factory.mktemp("cal")
    return out, study("calibrate-images", *boards, "--target", "chessboard", "--pattern", "9x6", "--out", out, "--progress", "--per-view")


def test_chessboards_to_camera_yml_overlays_and_residuals(boards, chess_run):
    out, p = chess_run
    assert p.returncode == 0, p.stderr
    assert p.stderr.count("\n") == len(boards) + 2 and "[7/7] board6.png: chessboard 9x6" in p.stderr
    r = strict(p.stdout)
    K = np.array([r["kx"], r["ky"], r["u0"], r["v0"]])
    assert np.all(np.abs(K[:2] / K4[:2] - 1) < 0.01) and np.all(np.abs(K[2:] - K4[2:]) < 3.0), K
    assert r["image_size"] == [640, 480] and r["images"] == [b.name for b in boards] and r["views_used"] == list(range(len(boards))) and r["rejected_views"] == []
    assert not any("not used" in w or "did not run" in w for w in r["warnings"]), r["warnings"]
    assert abs(r["distortion"][0] - DIST[0]) < 0.03 and np.allclose(r["K"], [[K[0], 0, K[2]], [0, K[1], K[3]], [0, 0, 1]])
    assert [(v["index"], v["image"]) for v in r["views"]] == list(enumerate(b.name for b in boards))
    assert r["rms_reprojection_px"] < 0.5 and all(0 < v["rms_px"] < 1 for v in r["views"])
    assert set(r["stderr"]) >= {"kx", "ky", "u0", "v0", "k1"} and r["refinement"] == "converged"
    assert all(r["ci95"][k][0] < r[k] < r["ci95"][k][1] for k in ("kx", "ky", "u0", "v0"))
    assert set(r["stderr"]) - {"kx", "ky", "u0", "v0"} == set(r["distortion_model"]["chosen"][i:i + 2]
                                                            for i in range(0, len(r["distortion_model"]["chosen"]), 2))
    assert "Bayesian information criterion" in r["distortion_model"]["why"]
    # poses: the truth's (x_c = R x_w + t, t in squares), per view with its RMS on the 54 corners
    truth = poses(7, 11, ([-4.5, -3.0, 10.5], [-3.5, -2.0, 12.5]))
    assert r["t_unit"] == "squares"
    for v, (R, t) in zip(r["views"], truth):
        # the detector's grid[0, 0] is the board corner nearest the image's top left: compare the origin-free parts
        Rv = np.array(v["R"])
        assert np.degrees(np.arccos(np.clip(abs(Rv[:, 2] @ R[:, 2]), -1, 1))) < 1.0  # the board's normal
    assert strict((out / "poses.json").read_text())["views"] == r["views"]
    fs = cv2.FileStorage(str(out / "camera.yml"), cv2.FILE_STORAGE_READ)
    assert np.allclose(fs.getNode("camera_matrix").mat(), r["K"])
    assert np.allclose(fs.getNode("distortion_coefficients").mat().ravel(), r["distortion"])
    assert (fs.getNode("image_width").real(), fs.getNode("image_height").real()) == (640, 480)
    fs.release()
    files = sorted(os.listdir(out))
    assert files == sorted(r["outputs"]["files"] + [MANIFEST]) and len([f for f in files if f.startswith("overlay_")]) == 7
    assert "poses.json" in files
    assert cv2.imread(str(out / "residuals.png")) is not None
    assert cv2.imread(str(out / "overlay_01_board0.png")).shape == (480, 640, 3)


def test_help_and_docstring_name_every_emitted_field(chess_run):
    """Every top-level field a chessboard run with --per-view and --out prints (and the rectangle's aspect) is named
    in the command's --help epilog and in its module docstring; --per-view's and --out's help name the poses."""
    from study.cli import calibrate_images as ci

    _, p = chess_run
    keys = set(strict(p.stdout)) | {"rectangle_aspect"}
    assert {"views", "outputs", "plumb_line", "distortion_model", "target", "method"} <= keys
    doc = " ".join(ci.__doc__.split())
    for k in sorted(keys):
        assert f'"{k}"' in ci.EPILOG, k
        assert f"``{k}``" in doc, k
    h = subprocess.run([STUDY, "calibrate-images", "--help"], capture_output=True, text=True, env=ENV).stdout
    h = " ".join(h.split())
    assert "poses.json (every used view's R, t" in h and "pose R (3x3) and t" in h


def test_sheets_with_the_known_distortion_of_a_camera_yml(chess_run, tmp_path):
    """White sheets of one size seen through the lens (one covered by a hand, one photo with no sheet at all),
    undistorted with the distortion a chessboard calibration wrote: no pattern, no size, the truth recovered."""
    cal, _ = chess_run
    rng = np.random.default_rng(5)
    cam = Intrinsics(*K4)
    R, t = sample_rectangle_views(rng, 7, cam, SIZE, 150.0, 105.0, ViewSampling(distance_mm=(600.0, 900.0)))
    paths = []
    for i in range(7):
        c = project_world(rectangle_corners(150.0, 105.0), R[i], t[i], cam)  # ideal corners
        occ = (c[2, 0], c[2, 1], 35.0, 60.0) if i == 3 else None
        img = draw_quad(SIZE, c, inside=225, outside=80, clutter=8, illum=0.2, occluder=occ, K=KM, dist=DIST,
                        jpeg=92, seed=i)
        paths.append(tmp_path / f"sheet{i}.png")
        write_png(paths[-1], np.repeat(img[..., None], 3, axis=2))
    write_png(tmp_path / "empty.png", np.full((480, 640, 3), 90, np.uint8))
    p = study("calibrate-images", *paths, tmp_path / "empty.png", "--target", "rectangle",
              "--known-distortion", cal / "camera.yml")
    assert p.returncode == 0, p.stderr
    r = strict(p.stdout)
    assert [(v["index"], v["image"]) for v in r["rejected_views"]] == [(7, "empty.png")] and r["rejected_views"][0]["reason"].startswith("no quadrilateral")
    assert len(r["views_used"]) == 7 and "given" in r["distortion_source"]
    assert any(w.startswith("1 of 8 photographs not used") for w in r["warnings"]), r["warnings"]
    K = np.array([r["kx"], r["ky"], r["u0"], r["v0"]])
    assert np.all(np.abs(K[:2] / K4[:2] - 1) < 0.015) and np.all(np.abs(K[2:] - K4[2:]) < 5.0), K


def _size_mismatch(tmp_path, boards):
    write_png(tmp_path / "small.png", np.zeros((240, 320, 3), np.uint8))
    return [boards[0], tmp_path / "small.png", "--target", "chessboard"]


_YML_2X2 = "%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 2\n   cols: 2\n   dt: d\n   data: [1., 0., 0., 1.]\n"
CASES = {
    "missing file": (lambda tmp, b: [tmp / "nope.png", "--target", "rectangle"], r"nope\.png: no such file"),
    "not an image": (lambda tmp, b: [(tmp / "x.png").write_text("text") and tmp / "x.png", "--target", "rectangle"],
                     r"x\.png: not a readable image"),
    "two sizes": (_size_mismatch, r"small\.png: 320x240 image, but .*board0\.png is 640x480"),
    "too few views": (lambda tmp, b: [*b[:3], "--target", "chessboard"], "only 3 of 3 views usable, model 4 needs at least 4"),
    "pattern for a sheet": (lambda tmp, b: [b[0], "--target", "rectangle", "--pattern", "9x6"], "--pattern: only for --target chessboard"),
    "bad pattern": (lambda tmp, b: [b[0], "--target", "chessboard", "--pattern", "9by6"], "--pattern"),
    "no target": (lambda tmp, b: [b[0]], "--target"),
    "principal point for model 4": (lambda tmp, b: [b[0], "--target", "rectangle", "--principal-point", "320,240"],
                                    "--principal-point: only model 1"),
    "missing camera.yml": (lambda tmp, b: [b[0], "--target", "chessboard", "--known-distortion", tmp / "c.yml"],
                           r"--known-distortion .*c\.yml: no such file"),
    "garbage camera.yml": (lambda tmp, b: [b[0], "--target", "chessboard", "--known-distortion",
                                            (tmp / "c.yml").write_text("hello") and tmp / "c.yml"],
                           r"--known-distortion .*c\.yml: not an OpenCV calibration file"),
    "camera.yml without a matrix": (lambda tmp, b: [b[0], "--target", "chessboard", "--known-distortion",
                                                     (tmp / "c.yml").write_text(_YML_2X2) and tmp / "c.yml"],
                                    r"--known-distortion .*c\.yml: 'camera_matrix' must be"),
    "both distortions": (lambda tmp, b: [b[0], "--target", "chessboard", "--known-distortion", b[0], "--distortion", "k1"],
                         "give one of them"),
    "out is a file": (lambda tmp, b: [b[0], "--target", "chessboard", "--out", (tmp / "f").write_text("x") and tmp / "f"],
                      "--out .*f: exists and is not a directory"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_exits_2_with_one_line(case, boards, tmp_path, capsys):
    """In-process through the command's entry point (the subprocess runs above cover the installed command)."""
    from study.cli.main import main

    make, msg = CASES[case]
    try:
        code = main(["calibrate-images", *map(str, make(tmp_path, boards))])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and "Traceback" not in err, err
    assert err.count("\n") == 1 and re.search(msg, err), err


def test_calibrate_accepts_corners_outside_the_image(tmp_path):
    """A corner outside the image is the exact intersection of two edges: same answer as with the true size."""
    rng = np.random.default_rng(3)
    R, t = sample_rectangle_views(rng, 6, C1, (768, 576), 300.0, 200.0, ViewSampling(distance_mm=(2600.0, 4200.0)))
    views = [{"corners": c.tolist()} for c in project_world(rectangle_corners(300.0, 200.0), R, t, C1)]
    out = {}
    for size in ([768, 576], [400, 300]):
        (tmp_path / "v.json").write_text(json.dumps({"image_size": size, "views": views}))
        p = study("calibrate", tmp_path / "v.json", "--model", "4")
        assert p.returncode == 0, p.stderr
        out[size[0]] = strict(p.stdout)
    assert out[400]["kx"] == pytest.approx(C1.kx, rel=1e-6) and out[400] == out[768]


def test_detect_rectangle_photo_finds_a_drawn_sheet_with_a_covered_corner(tmp_path):
    """detect-rectangle --photo: a JPEG of a grey sheet on clutter, uneven light, its P3 covered by a disc: the
    corners are the drawing's to 0.1 px in the stated order (P1 smallest u + v, counter-clockwise on screen), and
    the covered side is reported; a corner beyond the border is an intersection, warned about."""
    C = np.array([[100.3, 80.7], [110.9, 300.2], [420.6, 330.4], [400.1, 60.8]])
    img = draw_quad((480, 400), C, inside=200, outside=70, clutter=10, occluder=(420, 330, 40, 120), jpeg=90, seed=3)
    f = tmp_path / "sheet.jpg"
    assert cv2.imwrite(str(f), img)
    r = study("detect-rectangle", "--photo", f)
    assert r.returncode == 0, r.stderr
    doc = strict(r.stdout)
    out = doc["views"][0]
    assert doc["image_size"] == [480, 400] and out["image"] == "sheet.jpg" and out["in_image"] == [True] * 4
    assert np.max(np.linalg.norm(np.array(out["corners"]) - C, axis=1)) < 0.1
    assert out["visible_fraction"][1] < 0.95 and out["visible_fraction"][2] < 0.9
    C2 = C + [0, 80]  # P3 at v = 410, below the image
    f2 = tmp_path / "cut.png"
    assert cv2.imwrite(str(f2), draw_quad((480, 400), C2, inside=200, outside=70, clutter=10, seed=4))
    doc = strict(study("detect-rectangle", "--photo", f2).stdout)
    out = doc["views"][0]
    assert out["in_image"] == [True, True, False, True]
    assert np.max(np.linalg.norm(np.array(out["corners"]) - C2, axis=1)) < 0.15
    assert any("view 0 (cut.png): P3 lies outside the image" in w for w in doc["warnings"])
    # the rendered-image detector, without --photo, needs the P1 marker and refuses this photograph
    r = study("detect-rectangle", f)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.parametrize("args, msg", [
    (["--photo", "PNG:uniform"], "no quadrilateral"),
    (["--dark", "PNG:sheet"], "--dark: only with --photo"),
    (["--photo", "--color", "1,1,1", "PNG:sheet"], "is a grey image"),
    (["--photo", "--no-marker", "PNG:sheet"], "--no-marker: photographs have no P1 marker"),
    (["--photo", "--dark", "--color", "1,1,1", "PNG:sheet"], "--dark: not with --color"),
])
def test_detect_rectangle_photo_bad_input(tmp_path, args, msg):
    grey = {"PNG:uniform": np.full((200, 300), 128, np.uint8),
            "PNG:sheet": draw_quad((480, 400), [[100, 80], [110, 300], [420, 330], [400, 60]], seed=1)}
    argv = []
    for a in args:
        if a.startswith("PNG:"):
            assert cv2.imwrite(str(tmp_path / "x.png"), grey[a])
            a = tmp_path / "x.png"
        argv.append(a)
    r = study("detect-rectangle", *argv)
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert re.search(re.escape(msg), r.stderr), r.stderr


def test_a_refused_run_still_writes_overlays_with_the_reason(boards, tmp_path):
    """Three photographs for model 4 (four needed): exit 2 with the reason on stderr, and an overlay per image
    showing what was found with the refusal written on it (no camera.yml)."""
    out = tmp_path / "refused"
    p = study("calibrate-images", *boards[:3], "--target", "chessboard", "--out", out)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "needs at least 4" in p.stderr
    files = sorted(os.listdir(out))
    assert files == sorted([f"overlay_{i + 1:02d}_board{i}.png" for i in range(3)] + [MANIFEST])
    img = cv2.imread(str(out / files[0 if files[0] != MANIFEST else 1]))[..., ::-1]
    assert img.shape == (480, 640, 3)
    assert np.all(img[2, 320] == [230, 40, 40])  # the red frame of a view not used
