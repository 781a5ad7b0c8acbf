"""CI accuracy regression of the render area against results/reference/render.json."""
import json
import os
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

REF = Path("results/reference/render.json")
pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def recomputed():
    from study.experiments.render import reference_metrics

    return reference_metrics(**{k: v for k, v in json.loads(REF.read_text())["seeds"].items()
                                if k in ("calib_spec", "rig_spec")})


def test_reference_file_is_complete():
    ref = json.loads(REF.read_text())
    assert set(ref["metrics"]) == set(ref["tolerances"])
    assert ref["metrics"]["corner_rms_px"] <= 0.1


@pytest.mark.parametrize("name", sorted(json.loads(REF.read_text())["metrics"]) if REF.exists() else [])
def test_metric_within_tolerance(recomputed, name):
    ref = json.loads(REF.read_text())
    metrics, tol = recomputed
    assert tol[name] == ref["tolerances"][name]
    t = ref["tolerances"][name]
    want = ref["metrics"][name]
    if "abs" in t:
        assert metrics[name] == pytest.approx(want, abs=t["abs"])
    else:
        assert metrics[name] == pytest.approx(want, rel=t["rel"])
