"""Foundation pieces: atomic writes, JSON input validation, value files, the CLI's error contract,
and the seeded calibration-view sampler."""
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from study.geometry.camera import C1, rectangle_corners
from study.errors import InputError
from study.io import as_points, atomic_write, read_json, write_csv, write_json
from study.world.sampling import ViewSampling, sample_rectangle_views
from study.world.specs import load_spec
from study.output.values import read_values, write_values

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_atomic_write_leaves_no_partial_file(tmp_path, monkeypatch):
    target = tmp_path / "t.json"
    write_json(target, {"a": 1})
    with pytest.raises(ValueError):
        write_json(target, {"a": float("nan")})  # refused before anything replaces the old file
    assert json.loads(target.read_text()) == {"a": 1}

    def crash(tmp):
        with open(tmp, "w") as f:
            f.write('{"a": 2, "trunc')
        raise RuntimeError("crashed mid-write")

    with pytest.raises(RuntimeError):
        atomic_write(target, crash)
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["t.json"]


def test_atomic_write_gives_ordinary_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        write_json(tmp_path / "p.json", {"a": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "p.json").stat().st_mode & 0o777 == 0o644


def test_write_csv_is_byte_stable(tmp_path):
    df = pd.DataFrame({"x": [0.1, 1 / 3], "n": [1, 2]})
    write_csv(tmp_path / "a.csv", df)
    write_csv(tmp_path / "b.csv", df)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert (tmp_path / "a.csv").read_text().splitlines()[1] == "0.1,1"


def test_read_json_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_json(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(InputError, match="bad.json: not valid JSON"):
        read_json(bad)


def test_as_points_validation():
    assert as_points([[1, 2]] * 4, "corners", (4, 2)).shape == (4, 2)
    with pytest.raises(InputError, match=r"corners: expected shape \[4, 2\], got \[3, 2\]"):
        as_points([[1, 2]] * 3, "corners", (4, 2))
    with pytest.raises(InputError, match="non-finite"):
        as_points([[1, float("inf")]] * 4, "corners", (4, 2))
    with pytest.raises(InputError, match="expected numbers"):
        as_points([["a", 2]] * 4, "corners", (4, 2))


def test_values_merge(tmp_path):
    write_values("area", {"x": 1.5}, tmp_path)
    write_values("area", {"y": {"value": 2, "note": "n"}}, tmp_path)
    assert read_values(tmp_path) == {"area:x": {"value": 1.5, "note": ""}, "area:y": {"value": 2, "note": "n"}}


def test_cli_unknown_command_is_one_line_exit_2():
    r = subprocess.run([sys.executable, "-m", "study", "no-such-command"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_sampled_views_are_valid_and_seeded():
    spec = load_spec(os.path.join(ROOT, "scenes", "calibration_c1.toml"))
    R, t = spec.sample()
    R2, t2 = spec.sample()
    assert np.array_equal(R, R2) and np.array_equal(t, t2)  # same seed, same scene
    assert R.shape == (spec.views.count, 3, 3)
    assert np.allclose(np.einsum("nij,nkj->nik", R, R), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R), 1.0)
    uv = spec.project(R, t)
    W, H = spec.image_size
    m = spec.views.margin_px
    assert np.all((uv[..., 0] >= m) & (uv[..., 0] <= W - 1 - m) & (uv[..., 1] >= m) & (uv[..., 1] <= H - 1 - m))
    # tilt: the angle between the optical axis (third row of R) and the rectangle normal, within the spec
    cam_z_world = R[:, 2, :]
    tilt = np.degrees(np.arccos(np.abs(cam_z_world[:, 2])))
    lo, hi = spec.views.tilt_deg
    assert np.all(tilt > lo - 2.5) and np.all(tilt < hi + 2.5)  # aim jitter adds at most ~2 degrees
    # distance of the camera centre from the rectangle centre
    eye = -np.einsum("nji,nj->ni", R, t)
    d = np.linalg.norm(eye, axis=1)
    assert np.all(d >= spec.views.distance_mm[0] - 1e-9) and np.all(d <= spec.views.distance_mm[1] + 1e-9)


def test_sampler_refuses_impossible_geometry():
    s = ViewSampling(count=3, distance_mm=(100.0, 100.0))
    with pytest.raises(InputError, match="could not place"):
        sample_rectangle_views(np.random.default_rng(0), 3, C1, (768, 576), 300.0, 200.0, s)


def test_load_spec_errors(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('kind = "nope"\n')
    with pytest.raises(InputError, match="unknown or missing kind"):
        load_spec(p)
    with pytest.raises(InputError, match="no such scene spec"):
        load_spec(tmp_path / "missing.toml")
    p.write_text('kind = "calibration_sequence"\nseed = 1\n[rectangle]\na = -1.0\nb = 2.0\n')
    with pytest.raises(InputError, match="must be positive"):
        load_spec(p)
