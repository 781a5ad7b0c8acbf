"""Files a user can trust, at the command line (issue 17 item 6, issue 18 items 9, 10, 13, 14): every ``--out`` is
one mechanism (study.io.OutputFolder): a rerun replaces the old set, two concurrent runs never mix, a link is
followed, the user's own files are never replaced; and bad numbers (tiny or subnormal focal lengths, duplicate
JSON keys) are bad input: exit 2 with one line, never an internal error."""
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

from study.cli import main
from study.errors import InputError
from study.geometry.camera import C1, FOCAL_RANGE_PX, Intrinsics, look_at, project_world, rectangle_corners
from study.io import MANIFEST
from study.world.drawn import draw_chessboard
from study.world.images import write_png

STUDY = shutil.which("study", path=str(Path(sys.executable).parent)) or shutil.which("study")
ENV = dict(os.environ, PYOPENGL_PLATFORM="egl")
ENV.pop("STUDY_DEBUG", None)
KM = np.array([[530.0, 0, 335.0], [0, 532.0, 236.0], [0, 0, 1]])
DIST = np.array([-0.28, 0.10, 0.0, 0.0, 0.0])
R1, T1 = look_at([600.0, -700.0, 2600.0], [0.0, 0.0, 0.0], up=(0.0, 1.0, 0.0))
SPEC = {"image_size": [768, 576], "camera": C1.as_dict(), "rectangle": {"a": 300.0, "b": 200.0},
        "poses": [{"R": R1.tolist(), "t": T1.tolist()}]}


def _main(argv, capsys):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _one_line(rc, err, *needles):
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err and "internal error" not in err, (rc, err)
    for n in needles:
        assert n in err, err


def _doc(tmp_path, doc, name="in.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


# ------------------------------------------------------------------------------------------- calibrate-images
@pytest.fixture(scope="module")
def boards(tmp_path_factory):
    d = tmp_path_factory.mktemp("boards")
    rng = np.random.default_rng(11)
    paths = []
    for i in range(7):
        R = Rotation.from_euler("xyz", rng.uniform([-35, -35, -30], [35, 35, 30]), degrees=True).as_matrix()
        t = rng.uniform([-4.5, -3.0, 10.5], [-3.5, -2.0, 12.5])
        img = draw_chessboard((640, 480), R, t, KM, DIST, seed=i, jpeg=95)
        paths.append(d / f"b{i}.png")
        write_png(paths[-1], np.repeat(img[..., None], 3, axis=2))
    return paths


def _calibrate_images(paths, out):
    return subprocess.Popen([STUDY, "calibrate-images", *map(str, paths), "--target", "chessboard", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)


def _the_set(out):
    fs = cv2.FileStorage(str(out / "camera.yml"), cv2.FILE_STORAGE_READ)
    K = fs.getNode("camera_matrix").mat()
    fs.release()
    overlays = sorted(f.split("_", 2)[2].rsplit(".", 1)[0] for f in os.listdir(out) if f.startswith("overlay_"))
    return K, overlays


def test_calibrate_images_concurrent_runs_never_mix_and_a_rerun_replaces(boards, tmp_path):
    out = tmp_path / "cam"
    runs = {"a": boards[:5], "b": boards[2:]}
    procs = {k: _calibrate_images(v, out) for k, v in runs.items()}  # two runs at once into one folder
    res = {}
    for k, p in procs.items():
        so, se = p.communicate(timeout=600)
        assert p.returncode == 0, se
        res[k] = json.loads(so)
    K, overlays = _the_set(out)
    winner = [k for k in runs if overlays == sorted(b.stem for b in runs[k])]
    assert len(winner) == 1, overlays  # the overlays of exactly one run ...
    r = res[winner[0]]
    assert np.allclose(K, r["K"], rtol=1e-12)  # ... and its camera.yml, not the other's
    assert not np.allclose(res["a"]["K"], res["b"]["K"], rtol=1e-9)  # (the two answers differ: the check can fail)
    assert sorted(os.listdir(out)) == sorted(r["outputs"]["files"] + [MANIFEST])
    assert sorted(os.listdir(tmp_path)) == ["cam"]
    p = _calibrate_images(boards[:4] + boards[5:6], out)  # a rerun with other photographs
    so, se = p.communicate(timeout=600)
    assert p.returncode == 0, se
    K, overlays = _the_set(out)
    assert overlays == ["b0", "b1", "b2", "b3", "b5"] and np.allclose(K, json.loads(so)["K"], rtol=1e-12)
    assert sorted(os.listdir(tmp_path)) == ["cam"]


def test_calibrate_images_refuses_a_folder_of_the_users_files_before_the_work(boards, tmp_path):
    out = tmp_path / "cam"
    out.mkdir()
    (out / "camera.yml").write_text("my own calibration")  # named like an output, not written by study
    p = subprocess.run([STUDY, "calibrate-images", *map(str, boards[:4]), "--target", "chessboard", "--out", str(out)],
                       capture_output=True, text=True, env=ENV, timeout=600)
    _one_line(p.returncode, p.stderr, f"--out {out}: holds 'camera.yml', not written by study")
    assert os.listdir(out) == ["camera.yml"] and (out / "camera.yml").read_text() == "my own calibration"


# -------------------------------------------------------------------------------------------- render-views
def test_render_views_refuses_the_users_view_000(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "view_000.png").write_bytes(b"the user's own picture")
    rc, _, err = _main(["render-views", _doc(tmp_path, SPEC), "--out", out], capsys)
    _one_line(rc, err, "holds 'view_000.png', not written by study")
    assert os.listdir(out) == ["view_000.png"] and (out / "view_000.png").read_bytes() == b"the user's own picture"
    assert sorted(os.listdir(tmp_path)) == ["in.json", "o"]


def test_render_views_into_the_current_folder_is_bad_input(tmp_path, capsys, monkeypatch):
    spec = _doc(tmp_path, SPEC)
    work = tmp_path / "empty"
    work.mkdir()
    monkeypatch.chdir(work)
    rc, _, err = _main(["render-views", spec, "--out", "."], capsys)
    _one_line(rc, err, "--out .: is the current folder")
    assert os.listdir(work) == []


@pytest.mark.render
def test_render_views_through_a_symlink_writes_the_target_and_keeps_the_link(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "link").symlink_to("real")
    for n in (2, 1):  # a rerun through the link replaces the set
        spec = _doc(tmp_path, dict(SPEC, poses=SPEC["poses"] * n))
        p = subprocess.run([STUDY, "render-views", str(spec), "--out", str(tmp_path / "link")], capture_output=True,
                           text=True, env=ENV, timeout=600)
        if p.returncode == 2 and "opengl" in p.stderr.lower():
            pytest.skip(p.stderr)
        assert p.returncode == 0, p.stderr
    assert (tmp_path / "link").is_symlink() and sorted(os.listdir(tmp_path)) == ["in.json", "link", "real"]
    assert sorted(os.listdir(real)) == [MANIFEST, "truth.json", "view_000.png"]
    truth = json.loads((real / "truth.json").read_text())
    want = project_world(rectangle_corners(300.0, 200.0), R1, T1, C1)
    assert np.abs(np.array(truth["views"][0]["corners"]) - want).max() < 1e-9


def test_experiment_refuses_a_folder_of_the_users_files_before_the_run(tmp_path, capsys):
    out = tmp_path / "e"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    rc, _, err = _main(["experiment", "1", "--observer", "analytic", "--quiet", "--out", out], capsys)
    _one_line(rc, err, "holds 'summary.json', not written by study")
    assert os.listdir(out) == ["summary.json"]


# ----------------------------------------------------------------------------------------- focal lengths
CORNERS = project_world(rectangle_corners(300.0, 200.0), R1, T1, C1).tolist()


def _cam(kx=C1.kx, ky=C1.ky):
    return {"kx": kx, "ky": ky, "u0": C1.u0, "v0": C1.v0}


@pytest.mark.parametrize("cmd, doc, where", [
    ("camera-pose", {"camera1": _cam(ky=5e-324), "corners1": CORNERS}, "camera1: ky"),
    ("camera-pose", {"camera1": _cam(kx=0.5), "corners1": CORNERS}, "camera1: kx"),
    ("line-pose", {"camera1": _cam(kx=1e-20), "camera2": _cam(), "R12": np.eye(3).tolist(),
                   "lines": [{"points1": [[52, 247], [221, 194]], "points2": [[400, 242], [566, 186]]}]}, "camera1: kx"),
    ("plane-pose", {"camera1": _cam(), "camera2": _cam(ky=1e30), "R12": np.eye(3).tolist(),
                    "points1": [[100, 100], [300, 120], [150, 300]], "points2": [[420, 110], [610, 150], [470, 320]]},
     "camera2: ky"),
    ("render-views", dict(SPEC, camera=_cam(kx=2e-308)), "camera: kx"),
])
def test_implausible_focal_lengths_are_bad_input(tmp_path, capsys, cmd, doc, where):
    extra = ["--out", tmp_path / "o"] if cmd == "render-views" else []
    rc, out, err = _main([cmd, _doc(tmp_path, doc), *extra], capsys)
    _one_line(rc, err, where, "focal length", f"between {FOCAL_RANGE_PX[0]:g} and {FOCAL_RANGE_PX[1]:g}")
    assert out == "" and sorted(os.listdir(tmp_path)) == ["in.json"]


def test_the_focal_range_bounds_are_inclusive_and_a_camera_yml_is_checked_too(tmp_path, boards):
    lo, hi = FOCAL_RANGE_PX
    assert Intrinsics.from_mapping(_cam(kx=lo, ky=hi)).kx == lo
    for bad in (np.nextafter(lo, 0), np.nextafter(hi, np.inf), 5e-324, -1.0):
        with pytest.raises(InputError, match="focal length"):
            Intrinsics.from_mapping(_cam(kx=bad))
    yml = tmp_path / "cam.yml"
    fs = cv2.FileStorage(str(yml), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.array([[1e-20, 0, 320], [0, 1e-20, 240], [0, 0, 1.0]]))
    fs.write("distortion_coefficients", np.zeros((5, 1)))
    fs.release()
    p = subprocess.run([STUDY, "calibrate-images", *map(str, boards[:4]), "--target", "chessboard",
                        "--known-distortion", str(yml)], capture_output=True, text=True, env=ENV, timeout=600)
    _one_line(p.returncode, p.stderr, "camera_matrix: kx = 1e-20", "focal length")


# ------------------------------------------------------------------------------------------ duplicate keys
@pytest.mark.parametrize("cmd, text, key", [
    ("calibrate", '{"views": [{"corners": [[1,2],[3,4],[5,6],[7,8]]}], "views": []}', "views"),
    ("camera-pose", '{"camera1": {"kx": 2500, "ky": 2400, "u0": 380, "v0": 290, "kx": 1}, "corners1": []}', "kx"),
    ("line-pose", '{"camera1": {}, "camera2": {}, "R12": [], "lines": [], "lines": []}', "lines"),
    ("render-views", '{"image_size": [64, 48], "image_size": [768, 576]}', "image_size"),
])
def test_duplicate_keys_are_refused_by_every_json_command(tmp_path, capsys, cmd, text, key):
    extra = {"calibrate": ["--model", "4"], "render-views": ["--out", tmp_path / "o"]}.get(cmd, [])
    rc, out, err = _main([cmd, _doc(tmp_path, text), *extra], capsys)
    _one_line(rc, err, f"duplicate key '{key}'", "in.json")
    assert out == "" and sorted(os.listdir(tmp_path)) == ["in.json"]
