"""CI accuracy regression: the reduced calibration study reproduces results/reference/calibration.json."""
import json
import os

import pytest

from study.experiments.calibration import reference_metrics
from study.world.specs import load_spec

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_reduced_calibration_study_matches_reference():
    with open(os.path.join(ROOT, "results", "reference", "calibration.json")) as f:
        ref = json.load(f)
    c1 = load_spec(os.path.join(ROOT, "scenes", "calibration_c1.toml"))
    c1sq = load_spec(os.path.join(ROOT, "scenes", "calibration_c1_square.toml"))
    got = reference_metrics(c1, c1sq)
    assert set(got) == set(ref["metrics"])
    for k, want in ref["metrics"].items():
        tol = ref["tolerances"][k]
        assert got[k] == pytest.approx(want, rel=tol.get("rel", 0), abs=tol.get("abs", 0)), k
    # the bound is a bound: the refinement cannot beat it by much, the closed form is above it
    assert got["cf4_rms_rel_kx"] > got["crb4_rms_rel_kx"]
