"""The scripts in examples/ run and give the right answers: each against an independent truth (the synthetic camera,
the renderer's ground truth, OpenCV's own calibration of the same photographs, the command line's run)."""
from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run(name: str, cwd: Path, *args) -> str:
    env = dict(os.environ, PYOPENGL_PLATFORM=os.environ.get("PYOPENGL_PLATFORM", "egl"), MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "Traceback" not in p.stderr
    return p.stdout


def values(text: str) -> dict[str, float]:
    return {k: float(v) for k, v in re.findall(r"^(kx|ky|u0|v0) = +([-\d.]+)", text, re.M)}


def test_every_example_has_a_test():
    tested = set(re.findall(r'run\("([a-z_]+\.py)"', Path(__file__).read_text()))
    assert tested == {p.name for p in EXAMPLES.glob("*.py")}


def test_the_library_script_is_20_lines_calibrates_with_error_bars_and_writes_camera_yml(tmp_path):
    src = (EXAMPLES / "calibrate_library.py").read_text()
    assert len(src.splitlines()) <= 20
    imported = {a.name.split(".")[0] for n in ast.walk(ast.parse(src)) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(ast.parse(src)) if isinstance(n, ast.ImportFrom)}
    assert imported <= {"sys", "pathlib", "study"}, imported  # no scipy, no hand-built poses
    out = run("calibrate_library.py", tmp_path, tmp_path)
    truth = {"kx": 800.0, "ky": 790.0, "u0": 322.0, "v0": 241.0}
    for k, lo, hi in re.findall(r"^(\w+) = .*\(95 %: ([-\d.]+) \.\. ([-\d.]+);", out, re.M):
        assert float(lo) < truth[k] < float(hi), (k, lo, hi)
    fs = cv2.FileStorage(str(tmp_path / "camera.yml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    assert (fs.getNode("image_width").real(), fs.getNode("image_height").real()) == (640, 480)
    fs.release()
    got = values(out)
    assert np.allclose(K, [[got["kx"], 0, got["u0"]], [0, got["ky"], got["v0"]], [0, 0, 1]], atol=0.01)
    assert np.allclose([K[0, 0], K[1, 1]], [800.0, 790.0], rtol=0.01) and np.allclose(K[:2, 2], [322, 241], atol=5)


@pytest.mark.render
def test_calibrate_from_rendered_views(tmp_path):
    out = run("calibrate_rendered.py", tmp_path, tmp_path / "views")
    got = values(out)
    assert abs(got["kx"] / 2499.9 - 1) < 0.005 and abs(got["ky"] / 2364.1 - 1) < 0.005
    assert abs(got["u0"] - 367.4) < 3 and abs(got["v0"] - 285.2) < 3
    truth = json.loads((tmp_path / "views" / "truth.json").read_text())
    assert len(truth["views"]) == 8 and truth["camera"]["kx"] == 2499.9


def test_calibrate_from_photographs_agrees_with_opencv(tmp_path):
    """Against OpenCV's metric calibration (calibrateCamera with the board's geometry) of the same photographs."""
    from study.experiments.real_study import image_dir

    out = run("calibrate_photographs.py", tmp_path, tmp_path)
    got = values(out)
    obj, img = [], []
    grid = np.zeros((54, 3), np.float32)
    grid[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2)
    for f in sorted(image_dir().glob("left*.jpg")):
        g = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        ok, c = cv2.findChessboardCorners(g, (9, 6))
        if ok:
            c = cv2.cornerSubPix(g, c, (11, 11), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3))
            obj.append(grid)
            img.append(c)
    _, K, _, _, _ = cv2.calibrateCamera(obj, img, (640, 480), None, None)
    assert abs(got["kx"] / K[0, 0] - 1) < 0.01 and abs(got["ky"] / K[1, 1] - 1) < 0.01
    assert abs(got["u0"] - K[0, 2]) < 20 and abs(got["v0"] - K[1, 2]) < 20
    from study import read_camera_yml

    cam = read_camera_yml(tmp_path / "camera.yml")
    assert cam.image_size == (640, 480) and cam.distortion[0] < -0.1  # barrel distortion


def test_pose_of_a_line_a_plane_and_a_cuboid():
    out = run("pose_line_plane_cuboid.py", ROOT)
    found = re.findall(r"^(\w+): ([\d.]+) deg from the truth \(95 % bound ([\d.]+)\)", out, re.M)
    assert [f[0] for f in found] == ["R12", "line", "plane", "cuboid"]
    for what, err, bound in found:
        assert float(err) <= 1.5 * float(bound) and float(bound) < 5.0, (what, err, bound)


def test_the_experiment_script_is_the_command_line_run(tmp_path):
    lib, cli = tmp_path / "lib", tmp_path / "cli"
    lib.mkdir()
    run("experiment.py", tmp_path, lib)
    p = subprocess.run([sys.executable, "-m", "study", "experiment", "1", "--observer", "analytic", "--seed", "3",
                        "--noise-px", "0.1", "--quiet", "--out", str(cli)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert (lib / "summary.json").read_bytes() == (cli / "summary.json").read_bytes()
    assert (lib / "trajectory.csv").read_bytes() == (cli / "trajectory.csv").read_bytes()
    s = json.loads((lib / "summary.json").read_text())
    assert s["converged"] is True and s["final_position_error_mm"] < 5 and s["final_orientation_error_deg"] < 2
