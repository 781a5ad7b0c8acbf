"""Installed outside the repository, every sub-command works (the scene specs ship as package data), and the
command writes nothing outside ``--out``."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.io import MANIFEST

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A regular (non-editable) install of the package into a fresh folder, as ``pip install .`` makes it."""
    target = tmp_path_factory.mktemp("site")
    build = tmp_path_factory.mktemp("src")
    for item in ("pyproject.toml", "README.md", "LICENSE", "study", "scenes"):
        src = ROOT / item
        (shutil.copytree if src.is_dir() else shutil.copy2)(src, build / item)
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                        "--target", str(target), str(build)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    return target


def _run(installed: Path, cwd: Path, *args) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(installed), PYOPENGL_PLATFORM=os.environ.get("PYOPENGL_PLATFORM", "egl"))
    return subprocess.run([sys.executable, "-m", "study", *map(str, args)], cwd=cwd, env=env, capture_output=True,
                          text=True)


def test_the_installed_package_is_not_the_checkout(installed, tmp_path):
    p = subprocess.run([sys.executable, "-c", "import study, study.world.specs as s; print(study.__file__); "
                        "print(s.scenes_dir())"], cwd=tmp_path, env=dict(os.environ, PYTHONPATH=str(installed)),
                       capture_output=True, text=True, check=True)
    mod, scenes = p.stdout.split()
    assert Path(mod).is_relative_to(installed) and Path(scenes) == installed / "study" / "scenes"
    assert sorted(f.name for f in Path(scenes).glob("*.toml")) == sorted(f.name for f in (ROOT / "scenes").glob("*.toml"))


def test_every_subcommand_works_outside_the_checkout(installed, tmp_path):
    work = tmp_path / "elsewhere"
    work.mkdir()
    R, t = [], []
    for eye in ([900.0, -700.0, 2600.0], [-800.0, -900.0, 2500.0], [700.0, 900.0, 2700.0], [-900.0, 600.0, 2400.0],
                [300.0, -1100.0, 2600.0], [-1000.0, -200.0, 2500.0]):
        Ri, ti = look_at(eye, [0.0, 0.0, 0.0], up=(0.3, 1.0, 0.0))
        R.append(Ri)
        t.append(ti)
    uv = project_world(rectangle_corners(300.0, 200.0), np.array(R), np.array(t), C1)
    (work / "views.json").write_text(json.dumps({"image_size": [768, 576], "views": [{"corners": c.tolist()} for c in uv]}))
    p = _run(installed, work, "calibrate", "views.json", "--model", "4")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["kx"] == pytest.approx(C1.kx, rel=1e-6)
    R2, t2 = look_at([500.0, -900.0, 2600.0], [0.0, 0.0, 0.0], up=(0.0, 1.0, 0.0))
    c2 = project_world(rectangle_corners(300.0, 200.0), R2, t2, C2)
    (work / "pose.json").write_text(json.dumps({"camera1": C1.as_dict(), "camera2": C2.as_dict(),
                                                "corners1": uv[0].tolist(), "corners2": c2.tolist()}))
    p = _run(installed, work, "camera-pose", "pose.json")
    assert p.returncode == 0, p.stderr
    assert np.allclose(json.loads(p.stdout)["R12"], R[0] @ R2.T, atol=1e-9)
    ends = np.array([[-100.0, 50.0, 0.0], [120.0, -60.0, 40.0]])
    (work / "lines.json").write_text(json.dumps({"camera1": C1.as_dict(), "camera2": C2.as_dict(),
                                                 "R12": (R[0] @ R2.T).tolist(),
                                                 "lines": [{"points1": project_world(ends, R[0], t[0], C1).tolist(),
                                                            "points2": project_world(ends, R2, t2, C2).tolist()}]}))
    p = _run(installed, work, "line-pose", "lines.json")
    assert p.returncode == 0, p.stderr
    d = R[0] @ (ends[1] - ends[0])
    assert np.allclose(json.loads(p.stdout)["directions_c1"][0], d / np.linalg.norm(d), atol=1e-9)
    p = _run(installed, work, "experiment", "1", "--observer", "analytic", "--out", tmp_path / "e1")
    assert p.returncode == 0, p.stderr
    assert json.loads((tmp_path / "e1" / "summary.json").read_text())["experiment"] == 1
    assert sorted(os.listdir(work)) == ["lines.json", "pose.json", "views.json"]


@pytest.mark.render
def test_render_views_writes_nothing_outside_out(installed, tmp_path):
    work = tmp_path / "elsewhere"
    work.mkdir()
    R, t = look_at([600.0, -700.0, 2600.0], [0.0, 0.0, 0.0], up=(0.0, 1.0, 0.0))
    (work / "spec.json").write_text(json.dumps({"image_size": [768, 576], "camera": C1.as_dict(),
                                                "rectangle": {"a": 300.0, "b": 200.0},
                                                "poses": [{"R": R.tolist(), "t": t.tolist()}]}))
    cache = ROOT / "results" / "cache"
    before = sorted(p.relative_to(ROOT) for p in cache.rglob("*")) if cache.exists() else []
    p = _run(installed, work, "render-views", "spec.json", "--out", tmp_path / "out")
    if p.returncode == 2 and "opengl" in p.stderr.lower():
        pytest.skip(p.stderr)
    assert p.returncode == 0, p.stderr
    assert sorted(os.listdir(tmp_path / "out")) == [MANIFEST, "truth.json", "view_000.png"]
    assert sorted(os.listdir(work)) == ["spec.json"]
    after = sorted(p.relative_to(ROOT) for p in cache.rglob("*")) if cache.exists() else []
    assert after == before
    p = _run(installed, work, "detect-rectangle", tmp_path / "out" / "view_000.png")
    assert p.returncode == 0, p.stderr
    exact = project_world(rectangle_corners(300.0, 200.0), R, t, C1)
    assert np.abs(np.array(json.loads(p.stdout)["views"][0]["corners"]) - exact).max() < 0.1


def test_one_version_from_the_metadata_and_the_schema_ships(installed, tmp_path):
    """``study --version``, ``study.__version__`` and the installed metadata all say pyproject.toml's version; the
    output schema is package data."""
    import tomllib

    want = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]
    p = _run(installed, tmp_path, "--version")
    assert p.returncode == 0 and p.stdout.strip() == f"study {want}", p.stdout
    code = ("import importlib.metadata as m, study, pathlib; print(m.version('study'), study.__version__, "
            "(pathlib.Path(study.__file__).parent / 'schemas' / 'output.schema.json').is_file())")
    env = dict(os.environ, PYTHONPATH=str(installed))
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == [want, want, "True"]
