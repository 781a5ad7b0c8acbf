"""CI accuracy regression for the pose/sensitivity area: recompute the reduced seeded run of
scripts/reference_pose.py and compare with the committed results/reference/pose.json."""
import json
from pathlib import Path

import pytest

from study.experiments.pose import reference_metrics

REF = Path(__file__).resolve().parents[2] / "results" / "reference" / "pose.json"


def test_pose_reference_metrics_within_tolerance():
    ref = json.loads(REF.read_text())
    metrics, _ = reference_metrics(Path(__file__).resolve().parents[2] / "scenes" / "pose_two_cameras.toml")
    assert set(metrics) == set(ref["metrics"])
    for name, want in ref["metrics"].items():
        tol = ref["tolerances"][name]
        got = metrics[name]
        if "abs" in tol:
            assert got == pytest.approx(want, abs=tol["abs"]), name
        else:
            assert got == pytest.approx(want, rel=tol["rel"]), name
