"""CI accuracy regression of the visual-control experiments against results/reference/experiments.json."""
import json
from pathlib import Path

import pytest

from study.experiments.robustness import reference_metrics

REF = Path(__file__).resolve().parents[2] / "results" / "reference" / "experiments.json"


def test_reference_metrics_within_tolerance():
    ref = json.loads(REF.read_text())
    got = reference_metrics(tuple(ref["seeds"]))
    assert set(got) == set(ref["metrics"])
    for k, v in ref["metrics"].items():
        tol = ref["tolerances"][k]
        if "abs" in tol:
            assert got[k] == pytest.approx(v, abs=tol["abs"]), k
        else:
            assert got[k] == pytest.approx(v, rel=tol["rel"]), k
