"""``import study`` re-exports what a user needs, lazily, with NumPy-style docstrings on every function."""
from __future__ import annotations

import ast
import inspect
import subprocess
import sys

import pytest

import study

FUNCTIONS = ["calibrate", "refine", "cramer_rao_bound", "rotation_from_parallels", "relative_rotation",
             "line_direction", "plane_normal", "cuboid_rotation", "cross_ratio_distance", "detect_rectangle"]
TYPES = ["Intrinsics", "Camera", "StudyError", "InputError", "DegenerateGeometryError", "FeatureError", "RenderError"]


@pytest.mark.parametrize("name", FUNCTIONS + TYPES)
def test_exported_and_the_same_object_as_its_module(name):
    obj = getattr(study, name)
    assert name in study.__all__
    module = sys.modules[obj.__module__]
    assert getattr(module, name) is obj


@pytest.mark.parametrize("name", FUNCTIONS)
def test_numpy_style_docstring(name):
    doc = inspect.getdoc(getattr(study, name))
    for section in ("Parameters\n----------", "Returns\n-------", "References\n----------"):
        assert section in doc, f"study.{name}: docstring lacks {section.splitlines()[0]}"
    params = [p for p in inspect.signature(getattr(study, name)).parameters if p not in ("args", "kwargs")]
    documented = doc.split("Parameters\n----------", 1)[1].split("Returns\n-------", 1)[0]
    for p in params:
        assert p in documented, f"study.{name}: parameter {p!r} is not documented"


def test_import_is_lazy():
    """``import study`` loads no estimator, renderer or plotting module (the CLI's start-up stays fast)."""
    code = ("import sys, study; heavy = [m for m in sys.modules if m.startswith(('study.', 'numpy', 'scipy', "
            "'matplotlib', 'pyrender'))]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert sorted(ast.literal_eval(out)) == ["study.errors", "study.signals"]  # signals: the command's first line, no numpy


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'calibrat'"):
        study.calibrat  # noqa: B018


def test_py_typed_marker_ships():
    from pathlib import Path

    assert (Path(study.__file__).parent / "py.typed").is_file()
