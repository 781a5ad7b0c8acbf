"""One version, written once (pyproject.toml), read from the package metadata everywhere it is stated."""
from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import tomllib
from pathlib import Path

import study

ROOT = Path(__file__).resolve().parents[1]


def test_version_is_the_metadata_and_pyproject():
    want = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]
    assert study.__version__ == importlib.metadata.version("study") == want
    out = subprocess.run([sys.executable, "-m", "study", "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"study {want}"


def test_the_changelog_and_citation_state_this_version():
    v = study.__version__
    assert f"## [{v}]" in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert f"version: {v}" in cff and "doi: 10.1109/TSMCB.2006.874134" in cff


def test_camera_yml_names_the_version(tmp_path):
    from study import Intrinsics, read_camera_yml, write_camera_yml

    path = write_camera_yml(tmp_path / "camera.yml", Intrinsics(800.0, 801.0, 320.0, 240.0))
    assert read_camera_yml(path).version == study.__version__
    assert f'study_version: "{study.__version__}"' in path.read_text() or f"study_version: {study.__version__}" in path.read_text()


def test_licence_is_stated_once_and_shipped():
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert importlib.metadata.metadata("study")["License-Expression"] == "MIT"
