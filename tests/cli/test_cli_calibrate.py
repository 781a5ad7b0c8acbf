"""``study calibrate``: the output contract and every error path (exit 2, one stderr line, no traceback)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from study.geometry.camera import C1, Intrinsics, look_at, project_world, rectangle_corners
from study.cli import main
from study.world.sampling import ViewSampling, sample_rectangle_views

A, B = 300.0, 200.0
SIZE = (768, 576)
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _corners(n, K=C1, seed=31, noise=0.0):
    rng = np.random.default_rng(seed)
    R, t = sample_rectangle_views(rng, n, K, SIZE, A, B, ViewSampling(distance_mm=(2600.0, 4200.0)))
    return project_world(rectangle_corners(A, B), R, t, K) + rng.normal(0, noise, (n, 4, 2))


def _write(tmp_path, doc, name="views.json"):
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return str(p)


def _doc(corners, size=SIZE):
    d = {"views": [{"corners": c.tolist()} for c in corners]}
    if size is not None:
        d["image_size"] = list(size)
    return d


def _run(argv, capsys):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_model4_output_contract(tmp_path, capsys):
    path = _write(tmp_path, _doc(_corners(6)))
    rc, out, err = _run(["calibrate", path, "--model", "4"], capsys)
    assert rc == 0 and err == ""
    res = json.loads(out)
    assert res["model"] == 4 and res["views_used"] == list(range(6)) and res["rejected_views"] == []
    assert np.allclose([res[k] for k in ("kx", "ky", "u0", "v0")], C1.array, rtol=1e-9)


def test_model1_uses_image_centre_and_says_so(tmp_path, capsys):
    K = Intrinsics(2400.0, 2400.0, 383.5, 287.5)
    path = _write(tmp_path, _doc(_corners(3, K)))
    rc, out, _ = _run(["calibrate", path, "--model", "1"], capsys)
    res = json.loads(out)
    assert rc == 0 and res["kx"] == res["ky"] == pytest.approx(2400.0, rel=1e-9)
    assert (res["u0"], res["v0"]) == (383.5, 287.5) and "image centre" in res["principal_point"]
    rc, out, _ = _run(["calibrate", path, "--model", "1", "--principal-point", "383.5,287.5"], capsys)
    assert rc == 0 and "given" in json.loads(out)["principal_point"]


def test_rejected_views_are_listed(tmp_path, capsys):
    R, t = look_at([0.0, 0.0, 3000.0], [0.0, 0.0, 0.0], (0.0, 1.0, 0.0))
    fronto = project_world(rectangle_corners(A, B), R, t, C1)
    K = Intrinsics(2400.0, 2400.0, 367.4, 285.2)
    path = _write(tmp_path, _doc(np.concatenate([_corners(3, K), fronto[None]])))
    rc, out, _ = _run(["calibrate", path, "--model", "3"], capsys)
    res = json.loads(out)
    assert rc == 0 and res["views_used"] == [0, 1, 2]
    assert [r["index"] for r in res["rejected_views"]] == [3] and "both groups" in res["rejected_views"][0]["reason"]


def test_refine_adds_stderr_and_reprojection_error(tmp_path, capsys):
    path = _write(tmp_path, _doc(_corners(10, noise=0.2)))
    rc, out, _ = _run(["calibrate", path, "--model", "4", "--refine"], capsys)
    res = json.loads(out)
    assert rc == 0 and set(res["stderr"]) == {"kx", "ky", "u0", "v0"}
    assert 0 < res["rms_reprojection_px"] < res["initial_rms_reprojection_px"]
    assert all(v > 0 for v in res["stderr"].values())
    assert res["closed_form"]["kx"] != res["kx"]


GOOD = _doc(_corners(5))
_fronto = project_world(rectangle_corners(A, B), *look_at([0.0, 0.0, 3000.0], [0.0, 0.0, 0.0], (0.0, 1.0, 0.0)), C1)


@pytest.mark.parametrize("content, args, msg", [
    (None, ["--model", "4"], "no such file"),
    ("{not json", ["--model", "4"], "not valid JSON"),
    ("[1, 2]", ["--model", "4"], "expected a JSON object"),
    ({"image_size": [768, 576]}, ["--model", "4"], "missing field 'views'"),
    ({"views": []}, ["--model", "4"], "'views' must be a non-empty list"),
    ({"views": [{"corner": [[0, 0]] * 4}]}, ["--model", "4"], r"views\[0\]: missing field 'corners'"),
    ({"views": [{"corners": [[0, 0]] * 3}]}, ["--model", "4"], r"views\[0\].corners: expected shape \[4, 2\], got \[3, 2\]"),
    ('{"views": [{"corners": [[NaN, 0], [1, 0], [1, 1], [0, 1]]}]}', ["--model", "4"], "non-finite"),
    ({"views": [{"corners": [["a", 0], [1, 0], [1, 1], [0, 1]]}]}, ["--model", "4"], "expected numbers"),
    ({**GOOD, "image_size": [768]}, ["--model", "4"], r"image_size: expected \[W, H\], two positive integers"),
    ({**GOOD, "image_size": [-768, 576]}, ["--model", "4"], r"image_size: expected \[W, H\], two positive integers"),
    ({"views": GOOD["views"][:3]}, ["--model", "4"], "only 3 of 3 views usable, model 4 needs at least 4"),
    ({"views": GOOD["views"][:1] * 5}, ["--model", "4"], r"only 1 of 5 views usable.*duplicate of view 0"),
    (_doc([_fronto] * 2), ["--model", "1"], "only 0 of 2 views usable"),
    ({"views": GOOD["views"]}, ["--model", "1"], "model 1 needs 'image_size'"),
    (GOOD, ["--model", "1", "--principal-point", "1;2"], "--principal-point: expected two finite numbers"),
    (GOOD, ["--model", "1", "--principal-point", "1,nan"], "--principal-point: expected two finite numbers"),
    (GOOD, ["--model", "4", "--principal-point", "1,2"], "only model 1 takes a known principal point"),
    ({"views": GOOD["views"][:4]}, ["--model", "4", "--refine", "--noise-px", "0.01"], None),  # succeeds: 3 dof
    # a minimal set without a noise: the error bars at the assumed 0.5 px show kx undetermined (issue 18, item 3)
    ({"views": GOOD["views"][:4]}, ["--model", "4", "--refine"], "do not determine kx"),
    ({"views": GOOD["views"][:1]}, ["--model", "1", "--principal-point", "367.4,285.2", "--refine"], "no redundancy"),
])
def test_error_paths_exit_2_with_one_line(tmp_path, capsys, content, args, msg):
    path = str(tmp_path / "missing.json") if content is None else _write(tmp_path, content)
    rc, out, err = _run(["calibrate", path, *args], capsys)
    if msg is None:
        assert rc == 0 and json.loads(out)["model"] == 4
        return
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("study calibrate: error: ") and "Traceback" not in err
    assert msg in err or __import__("re").search(msg, err), err


@pytest.mark.parametrize("args", [["--model", "2"], []])
def test_argument_errors_exit_2(tmp_path, capsys, args):
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", _write(tmp_path, GOOD), *args])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and "Traceback" not in err


def test_real_process(tmp_path):
    good = _write(tmp_path, GOOD)
    bad = _write(tmp_path, {"views": GOOD["views"][:2]}, "bad.json")
    ok = subprocess.run([sys.executable, "-m", "study", "calibrate", good, "--model", "4"], capture_output=True,
                        text=True, cwd=ROOT)
    assert ok.returncode == 0 and json.loads(ok.stdout)["kx"] == pytest.approx(C1.kx, rel=1e-9)
    fail = subprocess.run([sys.executable, "-m", "study", "calibrate", bad, "--model", "3"], capture_output=True,
                          text=True, cwd=ROOT)
    assert fail.returncode == 2 and fail.stdout == "" and fail.stderr.count("\n") == 1
    assert "only 2 of 2 views usable" in fail.stderr and "Traceback" not in fail.stderr
