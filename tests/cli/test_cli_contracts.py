"""Command-line contracts of every ``study`` sub-command, run as the installed ``study`` in subprocesses.

Good inputs are made exactly with study.geometry.camera.project_world and C1/C2, so every command's answer is checked
against the truth; hostile inputs must each give exit status 2 and ONE short line on stderr naming the
input and the problem: never a traceback, never NaN/Infinity on stdout.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.io import MANIFEST
from study.world.sampling import ViewSampling, sample_rectangle_views

A, B = 300.0, 200.0
SIZE = (768, 576)
STUDY = shutil.which("study", path=str(Path(sys.executable).parent)) or shutil.which("study")
ENV = dict(os.environ, PYOPENGL_PLATFORM="egl")
ENV.pop("STUDY_DEBUG", None)


def study(*args, cwd=None, module=False):
    cmd = [sys.executable, "-m", "study", *args] if module else [STUDY, *map(str, args)]
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=ENV, cwd=cwd, timeout=300)


def _strict_json(text):
    def bad(c):
        raise AssertionError(f"non-finite {c} in the JSON output")
    return json.loads(text, parse_constant=bad)


def _ok(p):
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    return p


def _one_line_error(p, *needles):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    assert p.stdout == "" and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.endswith("\n") and p.stderr.count("\n") == 1, p.stderr
    assert len(p.stderr) < 600, p.stderr
    for n in needles:
        assert re.search(n, p.stderr), (n, p.stderr)


# ------------------------------------------------------------------------------------------ exact inputs
R1, T1 = look_at([400.0, -2500.0, 1500.0], [0.0, 0.0, 0.0])
R2, T2 = look_at([-600.0, -2600.0, 1200.0], [0.0, 0.0, 0.0])
LINES_W = np.array([[[0, 0, 0], [100, 50, 30]], [[50, -20, 10], [50, 120, 200]], [[-100, 30, 0], [-40, 30, -90]]], float)


def _views(n=6, seed=3):
    rng = np.random.default_rng(seed)
    R, t = sample_rectangle_views(rng, n, C1, SIZE, A, B, ViewSampling(distance_mm=(2600.0, 4200.0)))
    return R, t, project_world(rectangle_corners(A, B), R, t, C1)


VR, VT, VC = _views()
VIEWS = {"image_size": list(SIZE), "views": [{"corners": c.tolist()} for c in VC]}
POSE = {"camera1": C1.as_dict(), "camera2": C2.as_dict(),
        "corners1": project_world(rectangle_corners(A, B), R1, T1, C1).tolist(),
        "corners2": project_world(rectangle_corners(A, B), R2, T2, C2).tolist()}
LINES = {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "R12": (R1 @ R2.T).tolist(),
         "lines": [{"points1": project_world(X, R1, T1, C1).tolist(),
                    # other points of the same lines in camera 2: no correspondence with camera 1's
                    "points2": project_world(X + 0.7 * (X[1] - X[0]), R2, T2, C2).tolist()} for X in LINES_W]}
SPEC = {"image_size": list(SIZE), "camera": C1.as_dict(), "rectangle": {"a": A, "b": B},
        "poses": [{"R": VR[i].tolist(), "t": VT[i].tolist()} for i in range(2)]}
FRONTO = project_world(rectangle_corners(A, B), *look_at([0.0, 0.0, 3000.0], [0.0, 0.0, 0.0], (0.0, 1.0, 0.0)), C1)


def _write(tmp_path, doc, name="in.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def _with(doc, path, value):
    """A deep copy of ``doc`` with ``doc[path...] = value`` (``value is DELETE`` removes the key)."""
    d = json.loads(json.dumps(doc))
    *head, last = path
    node = d
    for k in head:
        node = node[k]
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return d


DELETE = object()


# -------------------------------------------------------------------------------------- good round trips
def test_calibrate_output_contract(tmp_path):
    f = _write(tmp_path, VIEWS)
    res = _strict_json(_ok(study("calibrate", f, "--model", "4")).stdout)
    assert {"model", "kx", "ky", "u0", "v0", "views_used", "rejected_views"} <= set(res)
    assert np.allclose([res[k] for k in ("kx", "ky", "u0", "v0")], C1.array, rtol=1e-9)
    assert res["views_used"] == list(range(len(VC))) and res["rejected_views"] == []
    for model in ("1", "3"):
        res = _strict_json(_ok(study("calibrate", f, "--model", model)).stdout)
        assert res["kx"] == res["ky"] and res["model"] == int(model)
        res = _strict_json(_ok(study("calibrate", f, "--model", model, "--refine")).stdout)
        assert res["kx"] == res["ky"] and set(res["stderr"]) >= {"kx", "ky", "u0", "v0"}
        assert res["rms_reprojection_px"] >= 0
    res = _strict_json(_ok(study("calibrate", f, "--model", "4", "--refine")).stdout)
    assert np.allclose([res[k] for k in ("kx", "ky", "u0", "v0")], C1.array, rtol=1e-6)
    assert res["rms_reprojection_px"] < 1e-6


def test_calibrate_lists_a_fronto_parallel_view_as_rejected(tmp_path):
    f = _write(tmp_path, {"image_size": list(SIZE), "views": VIEWS["views"] + [{"corners": FRONTO.tolist()}]})
    res = _strict_json(_ok(study("calibrate", f, "--model", "4")).stdout)
    assert [r["index"] for r in res["rejected_views"]] == [len(VC)] and isinstance(res["rejected_views"][0]["reason"], str)


def test_camera_pose_round_trip(tmp_path):
    res = _strict_json(_ok(study("camera-pose", _write(tmp_path, POSE))).stdout)
    assert np.allclose(res["R1w"], R1, atol=1e-9) and np.allclose(res["R2w"], R2, atol=1e-9)
    assert np.allclose(res["R12"], R1 @ R2.T, atol=1e-9)


def test_line_pose_round_trip(tmp_path):
    res = _strict_json(_ok(study("line-pose", _write(tmp_path, LINES))).stdout)
    true = np.einsum("ij,nj->ni", R1, LINES_W[:, 1] - LINES_W[:, 0])
    true /= np.linalg.norm(true, axis=1, keepdims=True)
    assert np.allclose(res["directions_c1"], true, atol=1e-9)


@pytest.mark.render
def test_render_then_detect_within_a_tenth_of_a_pixel(tmp_path):
    """One rendered run: truth.json holds the exact projections, detect-rectangle finds them within 0.1 px,
    and nothing is written outside --out (the render cache is the repository's, never the cwd's)."""
    work = tmp_path / "cwd"
    work.mkdir()
    spec = _write(work, SPEC, "spec.json")
    p = study("render-views", spec, "--out", tmp_path / "out", cwd=work)
    if p.returncode == 2 and "render" in p.stderr.lower() and "opengl" in p.stderr.lower():
        pytest.skip(p.stderr)
    _ok(p)
    assert sorted(os.listdir(work)) == ["spec.json"]
    truth = json.loads((tmp_path / "out" / "truth.json").read_text())
    assert sorted(os.listdir(tmp_path / "out")) == [MANIFEST, "truth.json", "view_000.png", "view_001.png"]
    for i, view in enumerate(truth["views"]):
        exact = project_world(rectangle_corners(A, B), VR[i], VT[i], C1)
        assert np.allclose(view["corners"], exact, atol=1e-6)
        got = _strict_json(_ok(study("detect-rectangle", tmp_path / "out" / view["file"])).stdout)["views"][0]["corners"]
        assert np.abs(np.array(got) - exact).max() < 0.1


@pytest.mark.parametrize("number", ["1", "2"])
def test_experiment_outputs(tmp_path, number):
    import pandas as pd

    out = tmp_path / f"e{number}"
    _ok(study("experiment", number, "--observer", "analytic", "--seed", "3", "--noise-px", "0.1", "--out", out))
    s = _strict_json((out / "summary.json").read_text())
    df = pd.read_csv(out / "trajectory.csv")
    for col in ("step", "x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg", "est_distance_mm",
                "true_distance_mm"):
        assert col in df.columns
    methods = ["pose_based"] if number == "1" else ["pose_based", "position_based"]
    for part in [s] + [s[m] for m in methods if number == "2"]:
        assert isinstance(part["converged"], bool) and isinstance(part["steps"], int)
        assert np.isfinite(part["final_position_error_mm"]) and np.isfinite(part["final_orientation_error_deg"])
    for m in methods:
        d = df[df.method == m] if "method" in df.columns else df
        assert list(d.step) == list(range(len(d)))


def test_help_and_python_m():
    p = _ok(study("--help"))
    assert "calibrate" in p.stdout and "experiment" in p.stdout
    for cmd in ("calibrate", "camera-pose", "line-pose", "render-views", "detect-rectangle", "experiment"):
        assert _ok(study(cmd, "--help")).stdout.startswith("usage: study " + cmd)
    assert _ok(study("--help", module=True)).stdout == p.stdout


def test_python_m_matches_study(tmp_path):
    f = _write(tmp_path, POSE)
    assert _ok(study("camera-pose", f, module=True)).stdout == _ok(study("camera-pose", f)).stdout
    bad = _write(tmp_path, "[1]", "bad.json")
    a, b = study("camera-pose", bad, module=True), study("camera-pose", bad)
    _one_line_error(a, "bad.json")
    assert (a.returncode, a.stderr) == (b.returncode, b.stderr)


# --------------------------------------------------------------------------------------- hostile inputs
V0 = ("views", 0, "corners")
_NAN_VIEWS = json.dumps(VIEWS).replace(json.dumps(VIEWS["views"][0]["corners"][0][0]), "NaN", 1)
_INF_POSE = json.dumps(POSE).replace(json.dumps(POSE["camera1"]["kx"]), "Infinity", 1)
_NAN_R12 = json.dumps(LINES).replace(json.dumps(LINES["R12"][0][0]), "-Infinity", 1)
_NAN_SPEC = json.dumps(SPEC).replace(json.dumps(SPEC["poses"][0]["t"][2]), "NaN", 1)
_COINCIDENT = _with(_with(LINES, ("camera2",), C1.as_dict()), ("R12",), np.eye(3).tolist())
for _ln in _COINCIDENT["lines"]:
    _ln["points2"] = _ln["points1"]  # the same camera twice: the two interpretation planes coincide
_BOWTIE = [POSE["corners1"][i] for i in (0, 2, 1, 3)]
_EDGE_ON = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]

CASES = {
    # calibrate
    "cal missing file": ("calibrate", None, ["--model", "4"], "no such file"),
    "cal directory": ("calibrate", "DIR", ["--model", "4"], "is a directory"),
    "cal invalid JSON": ("calibrate", "{views: ", ["--model", "4"], "not valid JSON"),
    "cal JSON list": ("calibrate", "[1, 2]", ["--model", "4"], "expected a JSON object"),
    "cal missing views": ("calibrate", {"image_size": [768, 576]}, ["--model", "4"], "missing field 'views'"),
    "cal wrong shape": ("calibrate", _with(VIEWS, V0, [[1, 2]] * 3), ["--model", "4"], r"views\[0\]\.corners: expected shape"),
    "cal strings": ("calibrate", _with(VIEWS, V0, [["1", "2"]] * 4), ["--model", "4"], r"views\[0\]\.corners: expected numbers"),
    "cal booleans": ("calibrate", _with(VIEWS, V0, [[True, False]] * 4), ["--model", "4"], r"views\[0\]\.corners: expected numbers"),
    "cal boolean image_size": ("calibrate", _with(VIEWS, ("image_size",), [True, True]), ["--model", "1"], "image_size"),
    "cal fractional image_size": ("calibrate", _with(VIEWS, ("image_size",), [0.5, 0.5]), ["--model", "1"], "image_size: expected .*integers"),
    "cal NaN literal": ("calibrate", _NAN_VIEWS, ["--model", "4"], "non-finite"),
    "cal corner far outside image": ("calibrate", _with(VIEWS, ("image_size",), [4, 3]), ["--model", "4"], r"views\[0\]\.corners: P\d .* more than 100 image sizes outside the 4x3 image"),
    "cal huge numbers": ("calibrate", {"views": [{"corners": [[1e308, 1e308], [-1e308, 1e308], [-1e308, -1e308], [1e308, -1e308]]}] * 5},
                         ["--model", "4"], r"only 0 of 5 views usable.*beyond 1e\+07 px"),
    "cal bow-tie view": ("calibrate", _with(VIEWS, V0, [VIEWS["views"][0]["corners"][i] for i in (0, 2, 1, 3)]), ["--model", "4"], r"views\[0\]\.corners: .*not a convex quadrilateral"),
    "cal too few views": ("calibrate", {"views": VIEWS["views"][:3]}, ["--model", "4"], "in.json: .*only 3 of 3 views usable"),
    "cal fronto-parallel": ("calibrate", {"image_size": list(SIZE), "views": [{"corners": FRONTO.tolist()}] * 2}, ["--model", "1"], "in.json: .*only 0 of 2 views usable"),
    "cal principal point overflow": ("calibrate", VIEWS, ["--model", "1", "--principal-point", "1e300,1e300"], "in.json"),
    "cal 5000-digit integer": ("calibrate", '{"views": [{"corners": [[' + "9" * 5000 + ', 1], [1, 1], [1, 2], [2, 2]]}]}',
                               ["--model", "4"], r"views\[0\]\.corners: contains a non-finite"),
    "cal deeply nested JSON": ("calibrate", "[" * 100000 + "]" * 100000, ["--model", "4"], "nested too deeply"),
    "cal bad model": ("calibrate", VIEWS, ["--model", "2"], "--model"),
    "cal unknown flag": ("calibrate", VIEWS, ["--model", "4", "--bogus"], "--bogus"),
    # camera-pose
    "pose missing file": ("camera-pose", None, [], "no such file"),
    "pose directory": ("camera-pose", "DIR", [], "is a directory"),
    "pose invalid JSON": ("camera-pose", "{", [], "not valid JSON"),
    "pose JSON list": ("camera-pose", "[]", [], "expected a JSON object"),
    "pose missing key": ("camera-pose", _with(POSE, ("corners2",), DELETE), [], "missing field 'corners2'"),
    "pose wrong shape": ("camera-pose", _with(POSE, ("corners1",), POSE["corners1"][:3]), [], r"corners1: expected shape \[4, 2\]"),
    "pose string kx": ("camera-pose", _with(POSE, ("camera1", "kx"), "2500"), [], "camera1.kx: expected a number"),
    "pose boolean ky": ("camera-pose", _with(POSE, ("camera2", "ky"), True), [], "camera2.ky: expected a number"),
    "pose boolean corners": ("camera-pose", _with(POSE, ("corners1",), [[True, 1]] * 4), [], "corners1: expected numbers"),
    "pose string corners": ("camera-pose", _with(POSE, ("corners2",), [["1", "2"]] * 4), [], "corners2: expected numbers"),
    "pose Infinity literal": ("camera-pose", _INF_POSE, [], "camera1: .*finite"),
    "pose negative kx": ("camera-pose", _with(POSE, ("camera1", "kx"), -2500.0), [], "camera1: .*positive"),
    "pose bow-tie corners": ("camera-pose", _with(POSE, ("corners1",), _BOWTIE), [], "corners1: .*not a convex quadrilateral"),
    "pose coincident corners": ("camera-pose", _with(POSE, ("corners1",), [[100, 100]] * 4), [], "corners1: "),
    "pose huge corners": ("camera-pose", _with(POSE, ("corners1",), [[1e300, 1e300], [-1e300, 1e300], [-1e300, -1e300], [1e300, -1e300]]), [], "corners1"),
    "pose integer overflow": ("camera-pose", json.dumps(POSE).replace(json.dumps(POSE["corners1"][0][0]), "1" + "0" * 400, 1), [],
                              "corners1: contains a non-finite"),
    "pose camera missing ky": ("camera-pose", _with(POSE, ("camera2", "ky"), DELETE), [], "camera2: missing ky"),
    "pose unknown flag": ("camera-pose", POSE, ["--xyz"], "--xyz"),
    # line-pose
    "line missing file": ("line-pose", None, [], "no such file"),
    "line directory": ("line-pose", "DIR", [], "is a directory"),
    "line JSON list": ("line-pose", "[1]", [], "expected a JSON object"),
    "line missing key": ("line-pose", _with(LINES, ("R12",), DELETE), [], "missing field 'R12'"),
    "line R12 det -1": ("line-pose", _with(LINES, ("R12",), np.diag([1.0, 1.0, -1.0]).tolist()), [], "R12: not a rotation"),
    "line R12 not orthonormal": ("line-pose", _with(LINES, ("R12",), (1.1 * np.eye(3)).tolist()), [], "R12: not a rotation"),
    "line R12 wrong shape": ("line-pose", _with(LINES, ("R12",), np.eye(3)[:2].tolist()), [], r"R12: expected shape \[3, 3\]"),
    "line R12 booleans": ("line-pose", _with(LINES, ("R12",), np.eye(3, dtype=bool).tolist()), [], "R12: expected numbers"),
    "line R12 strings": ("line-pose", _with(LINES, ("R12",), [["1", "0", "0"], ["0", "1", "0"], ["0", "0", "1"]]), [], "R12: expected numbers"),
    "line R12 Infinity": ("line-pose", _NAN_R12, [], "R12: contains a non-finite"),
    "line points booleans": ("line-pose", _with(LINES, ("lines", 0, "points1"), [[True, False], [False, True]]), [], r"lines\[0\]\.points1: expected numbers"),
    "line wrong shape": ("line-pose", _with(LINES, ("lines", 1, "points2"), [[1, 2]] * 3), [], r"lines\[1\]\.points2: expected shape"),
    "line no lines": ("line-pose", _with(LINES, ("lines",), []), [], "lines: expected a non-empty list"),
    "line negative kx": ("line-pose", _with(LINES, ("camera2", "kx"), -1), [], "camera2: .*positive"),
    "line coincident planes": ("line-pose", _COINCIDENT, [], "line 0: the two interpretation planes"),
    "line bad min angle": ("line-pose", LINES, ["--min-plane-angle", "nan"], "--min-plane-angle"),
    # render-views
    "render missing file": ("render-views", None, ["--out", "{tmp}/o"], "no such file"),
    "render JSON list": ("render-views", "[]", ["--out", "{tmp}/o"], "expected a JSON object"),
    "render missing key": ("render-views", _with(SPEC, ("rectangle",), DELETE), ["--out", "{tmp}/o"], "missing field 'rectangle'"),
    "render negative kx": ("render-views", _with(SPEC, ("camera", "kx"), -1.0), ["--out", "{tmp}/o"], "camera: .*positive"),
    "render R det -1": ("render-views", _with(SPEC, ("poses", 0, "R"), np.diag([1.0, 1.0, -1.0]).tolist()), ["--out", "{tmp}/o"], r"poses\[0\]\.R: not a rotation"),
    "render R not orthonormal": ("render-views", _with(SPEC, ("poses", 0, "R"), (1.1 * np.eye(3)).tolist()), ["--out", "{tmp}/o"], r"poses\[0\]\.R: not a rotation"),
    "render R booleans": ("render-views", _with(SPEC, ("poses", 0, "R"), np.eye(3, dtype=bool).tolist()), ["--out", "{tmp}/o"], r"poses\[0\]\.R: expected numbers"),
    "render t strings": ("render-views", _with(SPEC, ("poses", 0, "t"), ["0", "0", "3000"]), ["--out", "{tmp}/o"], r"poses\[0\]\.t: expected numbers"),
    "render NaN literal": ("render-views", _NAN_SPEC, ["--out", "{tmp}/o"], r"poses\[0\]\.t: contains a non-finite"),
    "render outside image": ("render-views", _with(SPEC, ("poses", 0), {"R": np.eye(3).tolist(), "t": [50000.0, 0.0, 3000.0]}), ["--out", "{tmp}/o"], r"poses\[0\]: .*outside the 768x576 image"),
    "render partly outside": ("render-views", _with(SPEC, ("poses", 1), {"R": np.diag([1.0, -1, -1]).tolist(), "t": [400.0, 0.0, 3000.0]}), ["--out", "{tmp}/o"], r"poses\[1\]: .*outside the 768x576 image"),
    "render edge-on": ("render-views", _with(SPEC, ("poses", 0), {"R": _EDGE_ON, "t": [0.0, 0.0, 3000.0]}), ["--out", "{tmp}/o"], r"poses\[0\]: .*edge-on"),
    "render long value echoed": ("render-views", _with(SPEC, ("image_size",), [768, "x" * 2000]), ["--out", "{tmp}/o"], r"image_size.*\.\.\.$"),
    "render out is a file": ("render-views", SPEC, ["--out", "{tmp}/file"], "--out .*file: exists and is not a directory"),
    "render out cannot be created": ("render-views", SPEC, ["--out", "/proc/no/such/dir"], "--out /proc/no/such/dir: cannot create"),
    "render unknown flag": ("render-views", SPEC, ["--out", "{tmp}/o", "--fast"], "--fast"),
    # detect-rectangle
    "detect missing file": ("detect-rectangle", None, [], "no such file"),
    "detect directory": ("detect-rectangle", "DIR", [], "is a directory"),
    "detect empty file": ("detect-rectangle", "", [], "not a readable image"),
    "detect non-image file": ("detect-rectangle", "this is text", [], "not a readable image"),
    "detect uniform image": ("detect-rectangle", "PNG:uniform", [], "no bright quadrilateral"),
    "detect 1-pixel image": ("detect-rectangle", "PNG:tiny", [], r"expected an \(H, W, 3\) RGB image"),
    "detect rectangle leaving the image": ("detect-rectangle", "PNG:border", [], "touches the image border"),
    "detect bad colour": ("detect-rectangle", "PNG:uniform", ["--color", "nan,0,0"], "--color"),
    # experiment
    "exp 3": ("experiment", "ARGS", ["3", "--out", "{tmp}/o"], "invalid choice: 3"),
    "exp negative seed": ("experiment", "ARGS", ["1", "--seed", "-1", "--out", "{tmp}/o"], "--seed"),
    "exp NaN seed": ("experiment", "ARGS", ["1", "--seed", "nan", "--out", "{tmp}/o"], "--seed"),
    "exp negative noise": ("experiment", "ARGS", ["1", "--noise-px", "-0.5", "--out", "{tmp}/o"], "--noise-px"),
    "exp NaN noise": ("experiment", "ARGS", ["2", "--noise-px", "nan", "--out", "{tmp}/o"], "--noise-px"),
    "exp Infinity noise": ("experiment", "ARGS", ["1", "--noise-px", "inf", "--out", "{tmp}/o"], "--noise-px"),
    "exp out is a file": ("experiment", "ARGS", ["1", "--out", "{tmp}/file"], "--out .*file: exists and is not a directory"),
    "exp failing self-calibration": ("experiment", "ARGS", ["1", "--quiet", "--observer", "analytic", "--noise-px", "1e6", "--out", "{tmp}/o"],
                                     r"experiment 1 \(analytic observer, --noise-px 1e\+?0?6|experiment 1 \(analytic observer, --noise-px 1000000"),
    "exp unknown flag": ("experiment", "ARGS", ["1", "--out", "{tmp}/o", "--quick"], "--quick"),
    "no command": (None, "ARGS", [], "COMMAND"),
    "unknown command": ("frobnicate", "ARGS", [], "invalid choice"),
}


def _materialise(tmp_path, content):
    from study.world.images import write_png

    if content is None:
        return tmp_path / "missing.json"
    if content == "DIR":
        (tmp_path / "adir").mkdir()
        return tmp_path / "adir"
    if content == "PNG:uniform":
        return write_png(tmp_path / "uniform.png", np.full((120, 160, 3), 40, np.uint8))
    if content == "PNG:border":
        img = np.full((120, 160, 3), 40, np.uint8)
        img[0:70, 0:90] = 255
        return write_png(tmp_path / "border.png", img)
    if content == "PNG:tiny":
        return write_png(tmp_path / "tiny.png", np.zeros((1, 1, 3), np.uint8))
    return _write(tmp_path, content)


#: The first case of each command runs as the installed ``study`` process; the others call its ``main`` in this
#: process (the same code path, 0.6 s CPU less each), with file-descriptor capture, so that a C library's message
#: on stderr would still count as a second line.
AS_PROCESS = {next(k for k, v in CASES.items() if v[0] == c) for c in {v[0] for v in CASES.values()}}


def _in_process(argv, capfd, monkeypatch):
    from study.cli import main

    monkeypatch.delenv("STUDY_DEBUG", raising=False)
    capfd.readouterr()
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's usage errors
        rc = exc.code
    out, err = capfd.readouterr()
    return subprocess.CompletedProcess(argv, rc, out, err)


@pytest.mark.parametrize("case", list(CASES))
def test_hostile_input_exits_2_with_one_line(tmp_path, case, capfd, monkeypatch):
    cmd, content, args, msg = CASES[case]
    (tmp_path / "file").write_text("x")
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if content == "ARGS":
        argv, named = ([cmd] if cmd else []) + args, []
    else:
        path = _materialise(tmp_path, content)
        # an argument error names the flag (the message), any other error names the input file
        argv, named = [cmd, path, *args], ([] if msg.startswith("-") else [re.escape(path.name)])
    p = study(*argv) if case in AS_PROCESS else _in_process(argv, capfd, monkeypatch)
    _one_line_error(p, msg, *named)
    assert not (tmp_path / "o").exists() or not os.listdir(tmp_path / "o")


# ------------------------------------------------------------------------------------ in-process checks
def test_unexpected_exceptions_are_one_line(monkeypatch, capsys):
    """A bug is one line with status 1, an OSError one line with status 2: never a traceback."""
    import study.cli.pose
    from study.cli import main

    def boom(args):
        raise RuntimeError("something broke\nsecond line")

    monkeypatch.setattr(study.cli.pose, "run", boom)
    assert main(["camera-pose", "x.json"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: RuntimeError: something broke" in err

    def denied(args):
        raise PermissionError(13, "Permission denied", "/some/where")

    monkeypatch.setattr(study.cli.pose, "run", denied)
    assert main(["camera-pose", "x.json"]) == 2
    assert capsys.readouterr().err == "study camera-pose: error: /some/where: Permission denied\n"


def test_summary_never_holds_nan(tmp_path):
    """A quantity never estimated (NaN) is written as null, not as an invalid JSON NaN."""
    from study.experiments.visual_control import write_run as write_outputs

    write_outputs([{"step": 0, "est_distance_mm": float("nan")}],
                  {"converged": False, "steps": 0, "final_estimated_distance_mm": float("nan"),
                   "pose_based": {"x": [1.0, float("inf")]}}, tmp_path / "t.csv", tmp_path / "s.json")
    s = _strict_json((tmp_path / "s.json").read_text())
    assert s["final_estimated_distance_mm"] is None and s["pose_based"]["x"] == [1.0, None]


def test_non_finite_result_is_an_error_not_nan():
    from study.cli.checks import emit
    from study.errors import DegenerateGeometryError

    with pytest.raises(DegenerateGeometryError, match="POSE.json: the result is not finite"):
        emit({"R1w": [[float("nan")]]}, "POSE.json")


def test_as_points_refuses_booleans_and_strings():
    from study.errors import InputError
    from study.io import as_points

    assert as_points(np.eye(3), "R", (3, 3)).shape == (3, 3)
    for bad in ([[True, False]] * 4, [["1", "2"]] * 4, [[None, 1]] * 4):
        with pytest.raises(InputError, match="corners: expected numbers"):
            as_points(bad, "corners", (4, 2))


def test_quad_order_check():
    from study.cli.checks import quad_order_problem

    c = np.array(POSE["corners1"])
    assert quad_order_problem(c) is None and quad_order_problem(c[::-1]) is None  # front or back
    assert quad_order_problem(c[[0, 2, 1, 3]]) is not None
    assert quad_order_problem(np.array([[0.0, 0], [1, 1], [2, 2], [3, 3]])) is None  # collinear: the estimators say
