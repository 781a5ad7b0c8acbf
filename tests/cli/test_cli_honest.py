"""The honest command line (issue 11): error bars and warnings in every answer, degenerate inputs found and not
used, the contract holes closed, and the conventions of the field's tools. Run as the installed ``study`` in
subprocesses (the in-process ``main`` where that is enough); answers are checked against the exact truth."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from study.cli import main
from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.io import MANIFEST
from study.world.sampling import ViewSampling, sample_rectangle_views

A, B = 300.0, 200.0
STUDY = shutil.which("study", path=str(Path(sys.executable).parent)) or shutil.which("study")
ENV = dict(os.environ, PYOPENGL_PLATFORM="egl")
ENV.pop("STUDY_DEBUG", None)


def study(*args, stdin=None, cwd=None):
    return subprocess.run([STUDY, *map(str, args)], capture_output=True, text=True, env=ENV, input=stdin, cwd=cwd,
                          timeout=300)


def _views(n=12, sigma=0.2, seed=3):
    rng = np.random.default_rng(seed)
    R, t = sample_rectangle_views(rng, n, C1, (768, 576), A, B, ViewSampling(distance_mm=(2600.0, 4200.0),
                                                                           roll_deg=(-180.0, 180.0)))
    return R, t, project_world(rectangle_corners(A, B), R, t, C1) + rng.normal(0, sigma, (n, 4, 2))


def _doc(c, size=(768, 576)):
    d = {"views": [{"corners": x.tolist()} for x in c]}
    if size:
        d["image_size"] = list(size)
    return d


def _write(tmp_path, doc, name="in.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def _run(argv, capsys):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def _one_line_error(p):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    assert p.stdout == "" and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr


# --------------------------------------------------------------------------------------------- calibrate
def test_calibrate_prints_error_bars_poses_and_warnings(tmp_path, capsys):
    R, t, c = _views()
    rc, out, err = _run(["calibrate", _write(tmp_path, _doc(c)), "--model", "4", "--per-view"], capsys)
    res = json.loads(out)
    assert rc == 0 and err == ""
    assert np.allclose(res["K"], [[res["kx"], 0, res["u0"]], [0, res["ky"], res["v0"]], [0, 0, 1]])
    for j, k in enumerate(("kx", "ky", "u0", "v0")):
        lo, hi = res["ci95"][k]
        assert lo <= C1.array[j] <= hi and res["stderr"][k] > 0
    assert res["principal_point_fixed"] is False and res["warnings"] == [] and "aspect_ratio" not in res
    assert res["rectangle_aspect"] == pytest.approx(B / A, rel=0.02)
    assert [v["index"] for v in res["views"]] == res["views_used"] == list(range(len(c)))
    assert all(v["rms_px"] >= 0 for v in res["views"])
    assert "half-side a" in res["t_unit"]
    for v, Rv, tv in zip(res["views"], R, t):
        assert np.degrees(np.arccos(np.clip((np.trace(np.array(v["R"]) @ Rv.T) - 1) / 2, -1, 1))) < 3.0
        assert np.linalg.norm(np.array(v["t"]) - tv / A) < 0.02 * np.linalg.norm(tv / A)
    rc, out, _ = _run(["calibrate", _write(tmp_path, _doc(c)), "--model", "1"], capsys)
    res = json.loads(out)
    assert res["principal_point_fixed"] is True and res["stderr"]["u0"] is None and res["ci95"]["v0"] is None
    assert res["stderr"]["kx"] > 0 and any("image centre" in w for w in res["warnings"])


def test_duplicated_views_keep_the_error_bars(tmp_path, capsys):
    _, _, c = _views(20)
    one = json.loads(_run(["calibrate", _write(tmp_path, _doc(c)), "--model", "4", "--refine"], capsys)[1])
    many = json.loads(_run(["calibrate", _write(tmp_path, _doc(np.concatenate([c] * 50)), "m.json"), "--model", "4",
                            "--refine"], capsys)[1])
    assert many["stderr"] == pytest.approx(one["stderr"], rel=1e-6)
    assert many["views_refined"] == list(range(20)) and len(many["rejected_views"]) == 20 * 49
    assert not set(many["views_refined"]) & {r["index"] for r in many["rejected_views"]}
    twice = json.loads(_run(["calibrate", _write(tmp_path, _doc(np.concatenate([c[:1]] * 2)), "t.json"), "--model",
                             "1", "--principal-point", f"{C1.u0},{C1.v0}"], capsys)[1])
    assert twice["stderr"]["kx"] > 0 and twice["noise_source"].startswith("assumed (0.5 px)") and twice["warnings"]


def test_calibrate_reads_stdin_and_noise(capsys):
    _, _, c = _views()
    p = study("calibrate", "-", "--model", "4", "--noise-px", "0.2", stdin=json.dumps(_doc(c)))
    res = json.loads(p.stdout)
    assert p.returncode == 0 and res["noise_px"] == 0.2 and res["noise_source"] == "given"


# ------------------------------------------------------------------------------------------------ poses
R1, T1 = look_at([400.0, -2500.0, 1500.0], [0, 0, 0])
R2, T2 = look_at([-600.0, -2600.0, 1200.0], [0, 0, 0])
X = rectangle_corners(A, B)
POSE = {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "corners1": project_world(X, R1, T1, C1).tolist(),
        "corners2": project_world(X, R2, T2, C2).tolist()}


def test_camera_pose_error_bars_one_camera_and_order_checks(tmp_path, capsys):
    rc, out, _ = _run(["camera-pose", _write(tmp_path, POSE), "--noise-px", "0.2"], capsys)
    res = json.loads(out)
    assert rc == 0 and np.allclose(res["R12"], R1 @ R2.T, atol=1e-9) and 0 < res["R12_std_deg"] < res["R12_bound95_deg"]
    assert res["noise_px"] == 0.2 and res["warnings"] == []
    one = {"camera1": C1.as_dict(), "corners1": POSE["corners1"], "rectangle": {"a": A, "b": B}}
    rc, out, _ = _run(["camera-pose", _write(tmp_path, one, "one.json")], capsys)
    res = json.loads(out)
    assert rc == 0 and np.allclose(res["R1w"], R1, atol=1e-9) and np.allclose(res["t1_mm"], T1, atol=1e-6)
    assert "R12" not in res and res["t1_stderr_mm"][2] > 0 and "assumed" in res["noise_source"]
    for edit, msg in ((lambda d: d.update(corners2=d["corners2"][::-1]), "reversed"),
                      (lambda d: d.update(corners2=d["corners2"][1:] + d["corners2"][:1]), "shifted by one corner"),
                      (lambda d: d.update(colour=[1, 0, 0]), "unknown key 'colour'")):
        d = json.loads(json.dumps(POSE))
        edit(d)
        rc, out, err = _run(["camera-pose", _write(tmp_path, d, "bad.json")], capsys)
        assert rc == 2 and out == "" and msg in err and err.count("\n") == 1


def test_line_pose_answers_line_by_line(tmp_path, capsys):
    LW = np.array([[[0, 0, 0], [100, 50, 30]], [[50, -20, 10], [50, 120, 200]], [[-100, 30, 0], [-40, 30, -90]]], float)
    lines = [{"points1": project_world(x, R1, T1, C1).tolist(), "points2": project_world(x + 0.7 * (x[1] - x[0]), R2, T2, C2).tolist()}
             for x in LW]
    lines[1]["points2"][0] = [1e308, 1e308]
    doc = {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "R12": (R1 @ R2.T).tolist(), "lines": lines}
    rc, out, _ = _run(["line-pose", _write(tmp_path, doc), "--noise-px", "0.1"], capsys)
    res = json.loads(out)
    assert rc == 0 and res["directions_c1"][1] is None and res["status"][0] == res["status"][2] == "ok"
    for i in (0, 2):
        d = R1 @ (LW[i, 1] - LW[i, 0])
        assert np.allclose(res["directions_c1"][i], d / np.linalg.norm(d), atol=1e-9)
    assert res["std_deg"][0] > 0 and res["bound95_deg"][2] > res["std_deg"][2]


def test_plane_and_cuboid_pose_from_the_command_line(tmp_path, capsys):
    Rb = look_at([1.0, 2.0, 3.0], [0, 0, 0])[0].T  # a cuboid's axes (columns) in the world
    ctr = np.array([0.0, 0.0, 100.0])
    P = ctr + np.array([[0, 0, 0], [200, 0, 0], [0, 150, 0], [200, 150, 0]]) @ Rb.T
    doc = {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "R12": (R1 @ R2.T).tolist(),
           "points1": project_world(P, R1, T1, C1).tolist(), "points2": project_world(P, R2, T2, C2).tolist()}
    rc, out, _ = _run(["plane-pose", _write(tmp_path, doc), "--noise-px", "0.1"], capsys)
    res = json.loads(out)
    assert rc == 0 and np.allclose(res["normal_c1"], R1 @ Rb[:, 2], atol=1e-9) and res["std_deg"] > 0
    assert res["points_used"] == [0, 1, 2, 3] and res["points_dropped"] == []
    # a point given twice (point 4 = point 0): its segment is left out with a warning, the rest answers (issue 18)
    doc["points1"].append(doc["points1"][0])
    doc["points2"].append(doc["points2"][0])
    rc, out, _ = _run(["plane-pose", _write(tmp_path, doc, "p5.json"), "--noise-px", "0.1"], capsys)
    res = json.loads(out)
    assert rc == 0 and np.allclose(res["normal_c1"], R1 @ Rb[:, 2], atol=1e-9) and res["points_used"] == [0, 1, 2, 3]
    assert [d["index"] for d in res["points_dropped"]] == [4] and any("point 4" in w for w in res["warnings"])
    edges = []
    for k, L in enumerate((200.0, 150.0, 100.0)):
        e = np.stack([ctr, ctr + L * Rb[:, k]])
        edges.append({"points1": project_world(e, R1, T1, C1).tolist(),
                      "points2": project_world(e[0] + np.array([[0.2], [0.9]]) * (e[1] - e[0]), R2, T2, C2).tolist()})
    doc = {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "R12": (R1 @ R2.T).tolist(), "edges": edges}
    rc, out, _ = _run(["cuboid-pose", _write(tmp_path, doc, "c.json"), "--noise-px", "0.1"], capsys)
    res = json.loads(out)
    assert rc == 0 and np.allclose(res["R_c1"], R1 @ Rb, atol=1e-9) and 0 < res["std_deg"] < res["bound95_deg"]


# ------------------------------------------------------------------------------------------- contract holes
@pytest.mark.parametrize("depth", [40, 400, 900])
@pytest.mark.parametrize("cmd", ["calibrate", "camera-pose", "line-pose", "render-views"])
def test_any_nesting_depth_exits_2(tmp_path, capsys, depth, cmd):
    doc = '{"views": ' + "[" * depth + "]" * depth + "}"
    extra = {"calibrate": ["--model", "4"], "render-views": ["--out", tmp_path / "o"]}.get(cmd, [])
    rc, out, err = _run([cmd, _write(tmp_path, doc), *extra], capsys)
    assert rc == 2 and out == "" and err.count("\n") == 1 and "nested too deeply" in err, err


@pytest.mark.parametrize("argv", [["render-views", "SPEC", "--out", ""], ["experiment", "1", "--out", ""]])
def test_empty_out_is_refused(tmp_path, argv):
    spec = _write(tmp_path, SPEC)
    p = study(*[spec if a == "SPEC" else a for a in argv], cwd=tmp_path)
    _one_line_error(p)
    assert "--out" in p.stderr and sorted(os.listdir(tmp_path)) == ["in.json"]


def test_odd_file_names_stay_on_one_line(tmp_path):
    p = study("calibrate", tmp_path / "a\nb.json", "--model", "4")
    _one_line_error(p)
    assert "a\\nb.json: no such file" in p.stderr


def test_version_and_help_with_schema():
    from study import __version__

    assert study("--version").stdout.strip() == f"study {__version__}"
    for cmd in ("calibrate", "camera-pose", "line-pose", "plane-pose", "cuboid-pose", "render-views",
                "detect-rectangle", "experiment"):
        h = study(cmd, "--help").stdout
        assert h.startswith(f"usage: study {cmd}") and "input:" in h and "output:" in h, cmd
        assert f"$ study {cmd}" in h, cmd  # examples that run as printed: tests/cli/test_help_examples.py
        if cmd not in ("detect-rectangle", "experiment"):
            assert "<<'EOF'\n{" in h, cmd


def test_render_spec_reading(tmp_path):
    from study.errors import InputError
    from study.world.views import parse_views_spec

    spec = {"image_size": [768.0, 576], "camera": C1.as_dict(), "rectangle": {"a": A, "b": B},
            "poses": [{"R": R1.tolist(), "t": T1.tolist()}]}
    assert parse_views_spec(spec)["image_size"] == (768, 576)  # read as calibrate reads it
    for edit, msg in ((lambda d: d.update(colour=[1, 0, 0]), "unknown key 'colour'"),
                      (lambda d: d["rectangle"].update(colour=1), r"rectangle: unknown key 'colour'"),
                      (lambda d: d["poses"][0].update(t=[0.0, 0.0, 60000.0], R=np.diag([1.0, -1, -1]).tolist()),
                       "far clip plane"),
                      (lambda d: d.update(image_size=[768.5, 576]), "two positive integers")):
        d = json.loads(json.dumps(spec))
        edit(d)
        with pytest.raises(InputError, match=msg):
            parse_views_spec(d)


def test_sixteen_bit_images_are_read_to_scale(tmp_path):
    from PIL import Image

    from study.world.images import read_png

    g = (np.arange(64 * 80).reshape(64, 80) * 12).astype(np.uint16)
    Image.fromarray(g).save(tmp_path / "g16.png")
    img = read_png(tmp_path / "g16.png")
    assert img.shape == (64, 80, 3) and np.array_equal(img[..., 0], np.rint(g / 257.0).astype(np.uint8))


def test_experiment_spec_progress_and_json(tmp_path):
    from study.world.specs import spec_path

    p = study("experiment", "--spec", spec_path("experiment1"), "--observer", "analytic", "--seed", "3", "--out",
              tmp_path / "e")
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert res["experiment"] == 1 and isinstance(res["converged"], bool) and "summary.json" in res["files"]
    assert p.stderr.startswith("study experiment 1:") and p.stderr.count("\n") >= 2
    assert json.loads((tmp_path / "e" / "summary.json").read_text())["steps"] == res["steps"]


# -------------------------------------------------------------------------------------------- rendering
SPEC = {"image_size": [768, 576], "camera": C1.as_dict(), "rectangle": {"a": A, "b": B},
        "poses": [{"R": R1.tolist(), "t": T1.tolist()}]}


def _render_or_skip(p):
    if p.returncode == 2 and "opengl" in p.stderr.lower():
        pytest.skip(p.stderr)
    return p


@pytest.mark.render
def test_render_views_replaces_out_exactly_and_flags_back_faces(tmp_path):
    out = tmp_path / "o"
    many = dict(SPEC, poses=SPEC["poses"] * 3)
    p = _render_or_skip(study("render-views", _write(tmp_path, many, "s3.json"), "--out", out))
    assert p.returncode == 0 and sorted(os.listdir(out)) == [MANIFEST, "truth.json", "view_000.png", "view_001.png", "view_002.png"]
    d = subprocess.run([STUDY, "detect-rectangle", "-"], input=(out / "view_000.png").read_bytes(), capture_output=True,
                       env=ENV, timeout=600)
    got = np.array(json.loads(d.stdout)["views"][0]["corners"])
    assert d.returncode == 0 and np.abs(got - project_world(X, R1, T1, C1)).max() < 0.1
    back = dict(SPEC, poses=[{"R": np.eye(3).tolist(), "t": [0.0, 0.0, 4000.0]}])
    p = study("render-views", _write(tmp_path, back, "s1.json"), "--out", out)
    res = json.loads(p.stdout)
    assert p.returncode == 0 and sorted(os.listdir(out)) == [MANIFEST, "truth.json", "view_000.png"]
    assert [v["front_facing"] for v in res["views"]] == [False] and "back" in res["warnings"][0]
    assert json.loads((out / "truth.json").read_text())["views"][0]["front_facing"] is False
    (out / "notes.txt").write_text("mine")
    _one_line_error(study("render-views", _write(tmp_path, back, "s1.json"), "--out", out))
    assert (out / "notes.txt").exists() and not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


# SIGINT and SIGTERM at every state of a run: tests/cli/test_cli_signals.py (they wait for a state, not a time)


def test_minimal_sets_and_the_noise_floor_in_calibrate(tmp_path, capsys):
    """Issue 18: a minimal set without --noise-px gets error bars from the assumed 0.5 px (said in noise_source and
    a warning), and exact views report the documented 0.01 px floor, refined or not."""
    R, t, c = _views(4, sigma=0.1, seed=9)
    rc, out, err = _run(["calibrate", _write(tmp_path, _doc(c), "m.json"), "--model", "4"], capsys)
    res = json.loads(out)
    assert rc == 0 and res["noise_source"].startswith("assumed (0.5 px)") and res["noise_px"] == 0.5
    assert res["stderr"]["kx"] > 0 and any("assumed to be 0.5 px" in w for w in res["warnings"])
    lo, hi = res["ci95"]["kx"]
    assert lo <= C1.kx <= hi
    given = json.loads(_run(["calibrate", _write(tmp_path, _doc(c), "m.json"), "--model", "4", "--noise-px", "0.5"],
                            capsys)[1])
    assert given["stderr"] == pytest.approx(res["stderr"])
    R, t, exact = _views(8, sigma=0.0, seed=6)
    for extra in ([], ["--refine"]):
        rc, out, _ = _run(["calibrate", _write(tmp_path, _doc(exact), "e.json"), "--model", "4", *extra], capsys)
        res = json.loads(out)
        assert rc == 0 and res["noise_px"] == 0.01 and "floored at 0.01 px" in res["noise_source"]
        assert res["kx"] == pytest.approx(C1.kx, rel=1e-6) and res["stderr"]["kx"] > 0
