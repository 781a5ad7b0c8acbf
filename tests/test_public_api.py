"""``import study`` re-exports what a user needs, lazily, with NumPy-style docstrings on every function."""
from __future__ import annotations

import ast
import inspect
import subprocess
import sys

import pytest

import study

FUNCTIONS = ["calibrate", "refine", "cramer_rao_bound", "rotation_from_parallels", "rotation_from_rectangle",
             "relative_rotation", "line_direction", "plane_normal", "cuboid_rotation", "cross_ratio_distance",
             "detect_rectangle",
             # the assessed pipelines of the command line, the camera file, synthetic views
             "assess_calibration", "assess_camera_pose", "assess_line_pose", "assess_plane_pose", "assess_cuboid_pose",
             "calibrate_images", "read_camera_yml", "write_camera_yml", "synthetic_views"]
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
    sections = ["Parameters\n----------", "Returns\n-------", "Examples\n--------"]
    if not name.endswith(("camera_yml", "synthetic_views")):  # the paper's methods cite it
        sections.append("References\n----------")
    for section in sections:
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


@pytest.mark.parametrize("name", FUNCTIONS + ["Intrinsics", "Camera"])
def test_docstring_examples_run(name):
    """Every public function and type shows an example, and it runs: doctest of its docstring."""
    import doctest

    obj = getattr(study, name)
    tests = [t for t in doctest.DocTestFinder(recurse=False).find(obj, name) if t.examples]
    assert tests, f"study.{name}: no example in its docstring"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    res = runner.summarize(verbose=False)
    assert res.failed == 0, f"study.{name}: {res.failed} of {res.attempted} examples failed"


def test_the_version_comes_from_the_metadata_on_first_use():
    code = "import study; print('__version__' in vars(study), study.__version__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", __import__("importlib.metadata").metadata.version("study")]
