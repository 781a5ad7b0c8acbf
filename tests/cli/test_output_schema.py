"""Every command's output validates against the one schema (study/schemas/output.schema.json) in its variants (the
--help examples are validated in test_help_examples.py), the shared concepts agree across commands, and the
validator itself rejects what the schema forbids."""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from study.cli.main import COMMANDS, main
from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.world.sampling import synthetic_views


def _run(argv, capsys) -> str:
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return out


@pytest.fixture(scope="module")
def views_file(tmp_path_factory):
    v = synthetic_views(C1, 8, seed=5, noise_px=0.2)
    doc = v.as_input()
    for i, w in enumerate(doc["views"]):
        w["image"] = f"photo_{i}.png"
    f = tmp_path_factory.mktemp("s") / "views.json"
    f.write_text(json.dumps(doc))
    return f


def test_the_schema_has_every_command():
    from importlib.resources import files

    schema = json.loads(files("study").joinpath("schemas", "output.schema.json").read_text())
    assert set(COMMANDS) <= set(schema["$defs"])


@pytest.mark.parametrize("args", [["--model", "4"], ["--model", "4", "--per-view"], ["--model", "1"],
                                  ["--model", "3", "--refine", "--per-view"],
                                  ["--model", "4", "--refine", "--distortion", "k1", "--noise-px", "0.2"]])
def test_calibrate_variants(views_file, capsys, check_output, args):
    res = check_output("calibrate", _run(["calibrate", views_file, *args], capsys))
    if "--per-view" in args:
        assert res["views"] and all(v["image"] == f"photo_{v['index']}.png" for v in res["views"])
    else:
        assert "views" not in res
    if args[1] == "1":  # fixed principal point: null, never 0.0
        assert res["stderr"]["u0"] is None and res["ci95"]["v0"] is None and res["stderr"]["kx"] > 0


def test_calibrate_model_1_and_calibrate_images_model_1_agree_on_fixed_parameters(views_file, capsys, check_output):
    """A fixed parameter is null in both calibration commands (OpenCV's photographs for calibrate-images)."""
    from study.experiments.real_study import image_dir

    a = check_output("calibrate", _run(["calibrate", views_file, "--model", "1"], capsys))
    photos = sorted(image_dir().glob("left0[1-5].jpg"))
    b = check_output("calibrate-images", _run(["calibrate-images", *photos, "--target", "chessboard", "--model", "1",
                                               "--per-view"], capsys))
    for r in (a, b):
        assert r["stderr"]["u0"] is None and r["stderr"]["v0"] is None and r["ci95"]["u0"] is None
        assert r["stderr"]["kx"] > 0 and r["ci95"]["kx"][0] < r["kx"] < r["ci95"]["kx"][1]
        assert r["noise_source"] == "estimated from the residuals" and r["noise_px"] > 0
    assert b["images"] == [p.name for p in photos]
    assert all(b["images"][v["index"]] == v["image"] for v in b["views"] + b["rejected_views"])
    assert sorted([v["index"] for v in b["views"]]) == b["views_used"]


def test_pose_commands(tmp_path, capsys, check_output):
    R1, t1 = look_at([600.0, -900.0, 2600.0], [0.0, 0.0, 0.0], up=(0.3, 1.0, 0.0))
    R2, t2 = look_at([-700.0, -800.0, 2500.0], [0.0, 0.0, 0.0], up=(-0.2, 1.0, 0.0))
    P = rectangle_corners(300.0, 200.0)
    pose = {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "rectangle": {"a": 300.0, "b": 200.0},
            "corners1": project_world(P, R1, t1, C1).tolist(), "corners2": project_world(P, R2, t2, C2).tolist()}
    f = tmp_path / "pose.json"
    f.write_text(json.dumps(pose))
    res = check_output("camera-pose", _run(["camera-pose", f, "--noise-px", "0.1"], capsys))
    assert {"R2w", "t2_mm", "R12", "R12_bound95_deg"} <= set(res)
    assert np.allclose(res["R12"], R1 @ R2.T, atol=1e-6)
    ends = np.array([[[-100.0, 50.0, 0.0], [120.0, -60.0, 40.0]], [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    lines = {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "R12": (R1 @ R2.T).tolist(),
             "lines": [{"points1": project_world(e, R1, t1, C1).tolist(), "points2": project_world(e, R2, t2, C2).tolist()}
                       for e in ends]}
    f.write_text(json.dumps(lines))
    res = check_output("line-pose", _run(["line-pose", f], capsys))
    assert res["status"][0] == "ok" and res["status"][1] != "ok" and res["directions_c1"][1] is None


def test_detect_rectangle_with_a_rejected_image(tmp_path, capsys, check_output):
    """Many images, one without a rectangle: one object, the miss listed under rejected_views by its index."""
    from study.world.drawn import draw_quad

    import cv2

    C = [[100.3, 80.7], [110.9, 300.2], [420.6, 330.4], [400.1, 60.8]]
    assert cv2.imwrite(str(tmp_path / "a.png"), draw_quad((480, 400), C, inside=200, outside=70, seed=1))
    assert cv2.imwrite(str(tmp_path / "blank.png"), np.full((400, 480), 90, np.uint8))
    res = check_output("detect-rectangle", _run(["detect-rectangle", "--photo", tmp_path / "a.png",
                                                 tmp_path / "blank.png"], capsys))
    assert [(v["index"], v["image"]) for v in res["views"]] == [(0, "a.png")]
    assert [(v["index"], v["image"]) for v in res["rejected_views"]] == [(1, "blank.png")]
    assert res["image_size"] == [480, 400] and np.abs(np.array(res["views"][0]["corners"]) - C).max() < 0.2


@pytest.mark.parametrize("edit, message", [
    (lambda r: r.update(per_view_rms_px=[0.1]), "'per_view_rms_px' is not in the schema"),
    (lambda r: r["stderr"].update(u0="x"), "stderr.u0: expected number/null"),
    (lambda r: r.pop("warnings"), "missing 'warnings'"),
    (lambda r: r["rejected_views"].append({"image": "a.png", "reason": "r"}), "missing 'index'"),
    (lambda r: r.update(views_used=["a.png"]), "views_used[0]: expected integer"),
    (lambda r: r["K"].pop(), "K: 2 items < 3"),
])
def test_the_validator_rejects_what_the_schema_forbids(views_file, capsys, check_output, edit, message):
    good = _run(["calibrate", views_file, "--model", "4"], capsys)
    check_output("calibrate", good)
    bad = copy.deepcopy(json.loads(good))
    edit(bad)
    with pytest.raises(AssertionError, match=__import__("re").escape(message)):
        check_output("calibrate", json.dumps(bad) + "\n")


def test_json_indent_is_for_people(views_file, capsys, check_output):
    one = _run(["calibrate", views_file, "--model", "4"], capsys)
    many = _run(["calibrate", views_file, "--model", "4", "--json-indent", "2"], capsys)
    assert one.count("\n") == 1 and many.count("\n") > 20 and json.loads(one) == json.loads(many)
    check_output("calibrate", many, compact=False)
    with pytest.raises(SystemExit) as e:
        main(["calibrate", str(views_file), "--model", "4", "--json-indent", "-1"])
    assert e.value.code == 2 and "--json-indent" in capsys.readouterr().err
