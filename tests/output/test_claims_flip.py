"""Every verdict "reproduced" (and "verified", "setting") of paper/claims.toml could have failed: moving the reproduced value
just outside the stated tolerance turns it into "differs" (study.output.claims.flipped_values), and a tolerance
that admits every possible value is an error."""
from pathlib import Path

import pytest

from study.errors import InputError
from study.output.claims import DIFFERS, PASSING as PASSING_VERDICTS, REPRODUCED, flipped_values, judge, load_claims, parse_claim
from study.output.values import read_values

ROOT = Path(__file__).resolve().parents[2]
CLAIMS = load_claims(ROOT / "paper/claims.toml")
VALUES = read_values(ROOT / "results/values")
JUDGED = [(c, judge(c, VALUES)) for c in CLAIMS]
PASSING = [c for c, j in JUDGED if j.verdict in PASSING_VERDICTS]


def test_there_are_passing_claims_to_flip():
    assert len(PASSING) >= 20  # the committed results judge most statements


@pytest.mark.parametrize("claim", PASSING, ids=[c.id for c in PASSING])
def test_every_passing_verdict_flips_just_outside_its_tolerance(claim):
    flips = flipped_values(claim, VALUES)
    assert flips, claim.id
    for what, values in flips:
        j = judge(claim, values)
        assert j.verdict == DIFFERS, f"{claim.id}: {what} still gives {j.verdict}"


def _c(**kw):
    base = {"id": "x", "section": "S", "location": "L", "text": "t", "paper": 0.0, "source": "a:x",
            "tolerance": {"abs": 0.0, "basis": "exact", "reason": "r"}, "evidence": ["results/values/a.json"]}
    base.update(kw)
    return parse_claim({k: v for k, v in base.items() if v is not None}, 0)


def test_flips_cover_every_compare_mode_bools_lists_and_baselines():
    v = {"a:x": {"value": 1.0, "note": ""}, "a:y": {"value": 2.0, "note": ""}}
    for c in (_c(paper=1.0, tolerance={"abs": 0.1, "basis": "exact", "reason": "r"}),
              _c(paper=1.0, compare="at_most", tolerance={"rel": 0.5, "basis": "exact", "reason": "r"}),
              _c(paper=1.0, compare="at_least", range=[0.0, 2.0]),
              _c(paper="similar", baseline="a:y", tolerance={"abs": 1.0, "basis": "exact", "reason": "r"})):
        assert judge(c, v).verdict == REPRODUCED
        assert all(judge(c, w).verdict == DIFFERS for _, w in flipped_values(c, v))
    b = _c(paper=True, tolerance=None)
    assert [judge(b, w).verdict for _, w in flipped_values(b, {"a:x": {"value": True}})] == [DIFFERS]
    lst = _c(source=["a:x", "a:y"], paper=[1.0, 2.0], tolerance={"abs": [0.0, 0.5], "basis": "exact", "reason": "r"})
    flips = flipped_values(lst, v)
    assert len(flips) == 2 and all(judge(lst, w).verdict == DIFFERS for _, w in flips)
    nested = _c(paper=[0.3, 0.5, 0.5])
    flips = flipped_values(nested, {"a:x": {"value": [0.3, 0.5, 0.5]}})
    assert len(flips) == 3 and all(judge(nested, w).verdict == DIFFERS for _, w in flips)


def test_a_tolerance_that_admits_every_possible_value_is_an_error():
    frac = _c(paper=0.0, compare="at_least", range=[0.0, 1.0])  # any fraction is >= 0
    with pytest.raises(InputError, match="cannot fail"):
        flipped_values(frac, {"a:x": {"value": 0.5}})
    wide = _c(paper=0.5, tolerance={"abs": 0.6, "basis": "exact", "reason": "r"}, range=[0.0, 1.0])  # [-0.1, 1.1] covers [0, 1]
    with pytest.raises(InputError, match="cannot fail"):
        flipped_values(wide, {"a:x": {"value": 0.5}})
    zero = _c(paper=0.0, tolerance={"abs": 1e-9, "basis": "exact", "reason": "r"}, range=[0.0, 1.0])  # an error: only upward
    assert all(judge(zero, w).verdict == DIFFERS for _, w in flipped_values(zero, {"a:x": {"value": 0.0}}))
