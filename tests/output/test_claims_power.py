"""The ledger's power, not only its judge: every numeric "reproduced" or "verified" verdict of paper/claims.toml (the paper's
statements and our additions) turns into "differs" when its reproduced value is moved by a plausible defect
(study.output.claims.defect_values: the larger of 10 % of the value and 3 of the claim's own standard deviations, or
one unit for a count), or the claim says in its ``power`` why it survives (a one-sided bound met with a margin, an
exact check, printed digits coarser than the defect, a tolerance that is the spread the runs can resolve), and then it
does survive. tests/output/test_claims_flip.py checks the comparison itself (just outside the tolerance)."""
from pathlib import Path

import pytest

from study.errors import InputError
from study.output.claims import (DEFECT_REL, DIFFERS, REPRODUCED, VERIFIED, _flatten, _is_number, defect_values, judge,
                                 load_claims, parse_claim)
from study.output.values import read_values

ROOT = Path(__file__).resolve().parents[2]
CLAIMS = load_claims(ROOT / "paper/claims.toml")
VALUES = read_values(ROOT / "results/values")
NUMERIC = [c for c in CLAIMS
           if (j := judge(c, VALUES)).verdict in (REPRODUCED, VERIFIED) and any(_is_number(x) for x in _flatten(j.reproduced))]


def test_there_are_numeric_reproduced_claims():
    assert len(NUMERIC) >= 30
    assert {"vi_a_temporaries", "vi_a_L12", "beyond_refined_c1"} <= {c.id for c in NUMERIC}


@pytest.mark.parametrize("claim", NUMERIC, ids=[c.id for c in NUMERIC])
def test_a_plausible_defect_flips_the_verdict_or_the_claim_says_why_not(claim):
    what, moved = defect_values(claim, VALUES)
    verdict = judge(claim, moved).verdict
    if claim.power:
        # the stated reason must be true: the verdict does survive (else the tolerance is tight and the note stale)
        assert verdict in (REPRODUCED, VERIFIED), f"{claim.id}: {what} flips to {verdict}; drop its 'power' note"
        return
    assert verdict == DIFFERS, (f"{claim.id}: {what} still gives {verdict}: tighten the tolerance or say why in "
                                f"'power'")


def _c(**kw):
    base = {"id": "x", "section": "S", "location": "L", "text": "t", "paper": 1.0, "source": "a:x",
            "tolerance": {"abs": 0.05, "basis": "threshold", "reason": "our threshold for the test"},
            "evidence": ["results/values/a.json"]}
    base.update(kw)
    return parse_claim({k: v for k, v in base.items() if v is not None}, 0)


def test_defects_are_ten_percent_three_sd_or_one_unit_and_move_towards_failing():
    v = {"a:x": {"value": 2.0}, "a:sd": {"value": 0.5}, "a:y": {"value": [1.0, 4.0]}}
    val = lambda w, k="a:x": w[k]["value"]  # noqa: E731
    assert val(defect_values(_c(paper=2.0), v)[1]) == pytest.approx(2.0 * (1 + DEFECT_REL))  # within: away, up
    assert val(defect_values(_c(paper=3.0), v)[1]) == pytest.approx(1.8)  # below the reference: further down
    assert val(defect_values(_c(paper=2.5, compare="at_most"), v)[1]) == pytest.approx(2.2)
    assert val(defect_values(_c(paper=1.0, compare="at_least"), v)[1]) == pytest.approx(1.8)
    sd = _c(paper=2.0, tolerance={"abs": 0.0, "sd": "a:sd", "basis": "sd", "reason": "3 sd of the runs"})
    assert val(defect_values(sd, v)[1]) == pytest.approx(3.5)  # 3 sd = 1.5 > 10 % = 0.2
    count = _c(paper=2, tolerance={"abs": 0, "basis": "count", "reason": "count"})
    assert val(defect_values(count, {"a:x": {"value": 2}})[1]) == 3
    frac = _c(paper=1.0, range=[0.0, 1.0])
    assert val(defect_values(frac, {"a:x": {"value": 1.0}})[1]) == pytest.approx(0.9)  # kept inside the range
    lst = _c(source="a:y", paper=[1.0, 4.0], tolerance={"abs": [0.0, 0.0], "basis": "exact", "reason": "r"})
    assert val(defect_values(lst, v)[1], "a:y") == pytest.approx([1.1, 4.4])
    with pytest.raises(InputError, match="no numeric element"):
        defect_values(_c(paper=True, tolerance=None), {"a:x": {"value": True}})


def test_a_tight_claim_flips_and_a_loose_one_survives():
    v = {"a:x": {"value": 1.0}}
    tight = _c(paper=1.0, tolerance={"abs": 0.05, "basis": "threshold", "reason": "our threshold for the test"})
    loose = _c(paper=1.0, tolerance={"rel": 0.5, "basis": "threshold", "reason": "our threshold for the test"})
    assert judge(tight, defect_values(tight, v)[1]).verdict == DIFFERS
    assert judge(loose, defect_values(loose, v)[1]).verdict == REPRODUCED


def test_power_notes_name_their_category():
    ok = _c(power="one-sided, with a margin: 30 % found where 10 % is asked")
    assert ok.power.startswith("one-sided")
    for bad in ("because", "guess: it is fine", "exact check:"):
        with pytest.raises(InputError, match="CATEGORY"):
            _c(power=bad)
