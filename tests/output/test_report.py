"""Claims list, verdict logic, report determinism and figure metadata (paper/claims.toml, study.output.claims,
study.output.report, study.output.schematics)."""
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.output.claims import (BY_CONSTRUCTION, DIFFERS, ERRATUM, INCONCLUSIVE, VERIFIED, MISSING, NOT_REPRODUCIBLE, REPRODUCED, SETTING, SHOWN,
                                 fill, judge, load_claims, parse_claim, parse_claims)
from study.errors import DegenerateGeometryError, InputError
from study.output.report import ReportInputs, build_report, fmt_value
from study.output.values import write_values

ROOT = Path(__file__).resolve().parents[2]
PAPER = (Path("/work/shared/seed/000_e0461ae09f154913.txt"))


def claim(**kw):
    base = {"id": "x", "section": "S", "location": "L", "text": "t", "paper": 1.0, "source": "a:x",
            "tolerance": {"abs": 0.1, "basis": "exact", "reason": "r"}, "evidence": ["results/tables/t.csv"]}
    base.update(kw)
    return parse_claim({k: v for k, v in base.items() if v is not None}, 0)


def vals(v, note=""):
    return {"a:x": {"value": v, "note": note}}


# ------------------------------------------------------------------------------------------ verdicts
def test_reproduced_within_abs_and_rel_tolerance():
    assert judge(claim(), vals(1.09)).verdict == REPRODUCED
    assert judge(claim(), vals(0.91)).verdict == REPRODUCED
    j = judge(claim(), vals(1.11, "why it moved"))
    assert j.verdict == DIFFERS and j.note == "why it moved"
    rel = claim(paper=2000.0, tolerance={"rel": 0.01, "basis": "exact", "reason": "r"})
    assert judge(rel, vals(2019.0)).verdict == REPRODUCED
    assert judge(rel, vals(2021.0)).verdict == DIFFERS


def test_differs_note_prefers_the_claims_explanation():
    c = claim(explanation="a printing slip in the paper")
    j = judge(c, vals(5.0, "value note"))
    assert j.verdict == DIFFERS and j.note == "a printing slip in the paper"
    assert judge(claim(), vals(5.0)).note == "no explanation recorded"


def test_missing_value_is_never_reproduced():
    for values in ({}, {"a:other": {"value": 1.0, "note": ""}}, vals(None)):
        j = judge(claim(), values)
        assert j.verdict == MISSING and j.reproduced is None and "a:x" in j.note


def test_not_reproducible_is_kept_even_with_a_value():
    c = claim(source=None, tolerance=None, evidence=None, paper="UP6 robot", kind="not reproducible", why="hardware")
    assert judge(c, {}).verdict == NOT_REPRODUCIBLE and judge(c, {}).note == "hardware"
    c2 = claim(kind="not reproducible", why="no paper value")
    j = judge(c2, vals(7.0, "ours"))
    assert j.verdict == NOT_REPRODUCIBLE and j.reproduced == 7.0


def test_verified_errata_and_an_element_without_a_standard_deviation():
    """A noise-free check of the derivation is "verified" when it holds and "differs" when it does not; an erratum or
    departure keeps its verdict whatever the value (and is never a difference); in a list of standard deviations, ""
    leaves an element with its fixed tolerance alone."""
    v = claim(kind="verified", paper=0.0, tolerance={"abs": 1e-9, "basis": "exact", "reason": "rounding"})
    assert judge(v, vals(1e-12)).verdict == VERIFIED and judge(v, vals(1e-3)).verdict == DIFFERS
    e = claim(kind="erratum", why="(41) as printed sends the tool to the base; we use (I - R) T", tolerance=None)
    j = judge(e, vals(380.0))
    assert j.verdict == ERRATUM and j.reproduced == 380.0 and "(41)" in j.note
    with pytest.raises(InputError, match="why"):
        claim(kind="erratum", tolerance=None)
    two = claim(source=["a:x", "a:y"], paper=[1.0, 1.0],
                tolerance={"abs": 0.1, "sd": ["a:sd", ""], "k": 1, "basis": "sd", "reason": "1 sd of the runs"})
    w = {"a:x": {"value": 1.4}, "a:y": {"value": 1.05}, "a:sd": {"value": 0.5}}
    assert judge(two, w).verdict == REPRODUCED  # element 0 within its 1 sd = 0.5
    w["a:y"] = {"value": 1.4}
    assert judge(two, w).verdict == DIFFERS  # element 1 has no sd: its fixed 0.1 alone
    with pytest.raises(InputError, match="sd"):
        claim(tolerance={"abs": 0.1, "sd": ["", ""], "basis": "sd", "reason": "1 sd of the runs"})


def test_a_one_sided_test_that_neither_supports_nor_rejects_is_inconclusive():
    c = claim(paper=0.6875, compare="at_least", range=[0.0, 1.0], inconclusive=0.3125,
              tolerance={"abs": 0, "basis": "test", "reason": "one-sided sign test at 5 % over 32 runs"})
    assert judge(c, vals(0.75)).verdict == REPRODUCED
    assert judge(c, vals(0.5)).verdict == INCONCLUSIVE
    assert judge(c, vals(0.25)).verdict == DIFFERS  # the opposite test rejects the claim
    p = claim(source=["a:x", "a:y"], paper=[0.05, 0.05], compare="at_most", inconclusive=[0.95, 0.95],
              tolerance={"abs": 0, "basis": "binomial", "reason": "one-sided exact sign test at 5 %"})
    assert judge(p, {"a:x": {"value": 0.01}, "a:y": {"value": 0.5}}).verdict == INCONCLUSIVE
    assert judge(p, {"a:x": {"value": 0.97}, "a:y": {"value": 0.5}}).verdict == DIFFERS
    with pytest.raises(InputError, match="one-sided"):
        claim(inconclusive=0.5)  # a two-sided threshold cannot be inconclusive


def test_settings_by_construction_and_beyond():
    s = claim(kind="setting", paper=25.0, tolerance={"abs": 0, "basis": "exact", "reason": "setting"})
    assert judge(s, vals(25.0)).verdict == SETTING
    assert judge(s, vals(20.0)).verdict == DIFFERS  # a departure from the paper's setting is a difference
    b = claim(kind="by construction", why="arithmetic: 50 / (5 + 5)", tolerance=None)
    j = judge(b, vals(5.0))
    assert j.verdict == BY_CONSTRUCTION and j.reproduced == 5.0 and "arithmetic" in j.note
    assert judge(b, {}).verdict == MISSING
    shown = claim(kind="beyond", paper="no paper value", tolerance=None)
    assert judge(shown, vals(21)).verdict == SHOWN
    beyond = claim(kind="beyond")
    assert judge(beyond, vals(1.05)).verdict == REPRODUCED and judge(beyond, vals(1.5)).verdict == DIFFERS


def test_multi_source_claims_judge_every_element():
    c = claim(source=["a:x", "a:y"], paper=[2.0, 1.0], compare="at_most",
              tolerance={"abs": [0.0, 0.5], "basis": "exact", "reason": "r"}, context=["a:z"])
    v = {"a:x": {"value": 1.5, "note": "n"}, "a:y": {"value": 1.4, "note": "n"}, "a:z": {"value": 3, "note": ""}}
    j = judge(c, v)
    assert j.verdict == REPRODUCED and j.reproduced == [1.5, 1.4] and "z = 3" in j.note
    v["a:y"]["value"] = 1.6  # 1.6 > 1.0 + 0.5
    assert judge(c, v).verdict == DIFFERS
    del v["a:y"]
    assert judge(c, v).verdict == MISSING
    per = claim(source=["a:x", "a:y"], paper=[1.0, 1.0], compare=["at_most", "at_least"],
                tolerance={"abs": 0, "basis": "exact", "reason": "r"})
    assert judge(per, {"a:x": {"value": 0.5}, "a:y": {"value": 1.5}}).verdict == REPRODUCED
    assert judge(per, {"a:x": {"value": 1.5}, "a:y": {"value": 1.5}}).verdict == DIFFERS
    with pytest.raises(InputError, match="2 paper values"):
        claim(source=["a:x", "a:y"], paper=1.0)
    with pytest.raises(InputError, match="one per element"):
        claim(source=["a:x", "a:y"], paper=[1.0, 2.0], tolerance={"abs": [1, 2, 3], "basis": "exact", "reason": "r"})


def test_placeholders_are_filled_from_the_values():
    v = {"a:x": {"value": 0.01234, "note": ""}, "a:l": {"value": [1.5, -2.25]}}
    assert fill("{a:x|pct} and {a:x|.3f}; {a:l[1]|abs,.1f}; {a:l}; {a:none}", v) == "1.2 % and 0.012; 2.2; [1.5, -2.25]; —"
    c = claim(explanation="it is {a:x|.2g}")
    assert judge(c, vals(5.0)).note == "it is 5"


def test_lists_bools_strings_and_bounds():
    c = claim(paper=[0.3, 0.5, 0.5], tolerance={"abs": 0, "basis": "exact", "reason": "setting"})
    assert judge(c, vals([0.3, 0.5, 0.5])).verdict == REPRODUCED
    assert judge(c, vals([0.3, 0.5, 0.6])).verdict == DIFFERS
    j = judge(c, vals([[0.3, 0, 0], [0, 0.5, 0], [0, 0, 0.5]]))
    assert j.verdict == DIFFERS and "shape" in j.note
    b = claim(paper=True, tolerance=None)
    assert judge(b, vals(True)).verdict == REPRODUCED
    assert judge(b, vals(False)).verdict == DIFFERS
    assert judge(b, vals(1)).verdict == DIFFERS  # 1 is not True here
    s = claim(paper="Similar", tolerance=None)
    assert judge(s, vals(" similar ")).verdict == REPRODUCED
    bound = claim(paper=25.0, compare="at_most", tolerance={"abs": 0, "basis": "exact", "reason": "bound"})
    assert judge(bound, vals(3.0)).verdict == REPRODUCED
    assert judge(bound, vals(25.5)).verdict == DIFFERS
    low = claim(paper=2.0, compare="at_least", tolerance={"abs": 0, "basis": "exact", "reason": "bound"})
    assert judge(low, vals(2.0)).verdict == REPRODUCED and judge(low, vals(1.9)).verdict == DIFFERS
    assert judge(claim(), vals("1.0")).verdict == DIFFERS  # a string is not a number


def test_comparative_claims_use_the_baseline_value():
    c = claim(paper="more robust", baseline="a:y", compare="at_least", tolerance={"abs": 0, "basis": "exact", "reason": "r"})
    both = {"a:x": {"value": 0.9, "note": ""}, "a:y": {"value": 0.5, "note": ""}}
    j = judge(c, both)
    assert j.verdict == REPRODUCED and j.baseline_value == 0.5 and "0.9 ≥ 0.5" in j.note
    both["a:y"]["value"] = 0.95
    assert judge(c, both).verdict == DIFFERS
    assert judge(c, {"a:x": {"value": 0.9, "note": ""}}).verdict == MISSING
    sim = claim(paper="similar", baseline="a:y", tolerance={"abs": 1.0, "basis": "exact", "reason": "r"})
    assert judge(sim, {"a:x": {"value": 1.9, "note": ""}, "a:y": {"value": 1.2, "note": ""}}).verdict == REPRODUCED
    assert judge(sim, {"a:x": {"value": 2.3, "note": ""}, "a:y": {"value": 1.2, "note": ""}}).verdict == DIFFERS
    with pytest.raises(InputError, match="baseline"):
        claim(baseline="nocolon")


def test_tolerance_from_a_standard_deviation_value():
    c = claim(paper=367.4, tolerance={"abs": 10, "sd": "a:sd", "k": 3, "basis": "exact", "reason": "3 sd of the views' bound"})
    vals_ = {"a:x": {"value": 385.0, "note": ""}, "a:sd": {"value": 6.0, "note": ""}}
    j = judge(c, vals_)  # |385 - 367.4| = 17.6 <= max(10, 18)
    assert j.verdict == REPRODUCED and "3 sd = 18" in j.note and j.claim.tolerance.abs == 10
    vals_["a:sd"]["value"] = 2.0  # max(10, 6) = 10 < 17.6
    assert judge(c, vals_).verdict == DIFFERS
    del vals_["a:sd"]
    j = judge(c, vals_)  # the fixed 10 alone: 17.6 > 10
    assert j.verdict == DIFFERS and "fixed tolerance alone" in j.note
    only_sd = claim(paper=367.4, tolerance={"sd": "a:sd", "basis": "exact", "reason": "r"})
    assert judge(only_sd, vals_).verdict == MISSING
    with pytest.raises(InputError, match="tolerance.sd"):
        claim(tolerance={"abs": 1, "sd": "nocolon", "basis": "exact", "reason": "r"})


@pytest.mark.parametrize("bad, msg", [
    ({"id": None}, "missing 'id'"),
    ({"paper": None}, "missing 'paper'"),
    ({"source": None}, "give a 'source'"),
    ({"source": "nocolon"}, "AREA:VALUE_ID"),
    ({"tolerance": None}, "needs a 'tolerance'"),
    ({"tolerance": {"abs": 0.1}}, "reason"),
    ({"tolerance": {"abs": -1, "basis": "exact", "reason": "r"}}, "non-negative"),
    ({"kind": "reproduced"}, "kind"),
    ({"kind": "not reproducible"}, "needs a 'why'"),
    ({"verdict": "reproduced"}, "unknown key"),
    ({"evidence": None}, "evidence"),
    ({"evidence": ["paper/x.md"]}, "evidence"),
    ({"range": [1, 0]}, "range"),
    ({"compare": "about"}, "compare"),
    ({"colour": "red"}, "unknown key"),
    ({"paper": {"a": 1}}, "paper"),
    ({"location": None}, "missing 'location'"),
    ({"tolerance": {"abs": 0.1, "reason": "r"}}, "give a 'basis'"),
    ({"tolerance": {"abs": 0.1, "reason": "r", "basis": "guess"}}, "basis: expected one of"),
    ({"tolerance": {"abs": 0.1, "reason": "r", "basis": "sd"}}, "basis 'sd' needs"),
    ({"tolerance": {"abs": 0.1, "reason": "ours", "basis": "threshold"}}, "where the number comes from"),
    ({"kind": "by construction", "why": "w", "power": "p"}, "power: only a claim judged"),
    ({"power": 3}, "power: expected a string"),
])
def test_malformed_claims_are_named(bad, msg):
    with pytest.raises(InputError, match=re.escape(msg)):
        claim(**bad)


def test_duplicate_ids_and_empty_files_are_rejected(tmp_path):
    one = {"id": "x", "section": "S", "location": "L", "text": "t", "paper": True, "source": "a:x",
           "evidence": "results/values/a.json"}
    with pytest.raises(InputError, match="used twice"):
        parse_claims({"claim": [one, dict(one)]})
    with pytest.raises(InputError, match=r"\[\[claim\]\]"):
        parse_claims({})
    (tmp_path / "c.toml").write_text("[[claim]\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_claims(tmp_path / "c.toml")


# ---------------------------------------------------------------------------- the real claims.toml
def test_claims_toml_is_well_formed_and_covers_the_worked_example():
    claims = load_claims(ROOT / "paper/claims.toml")  # validates every entry, unique ids
    assert len(claims) >= 75
    by_source = {s: c for c in claims for s in c.source}
    printed = {"a1": 0.0224, "a2": 0.0676, "a3": -0.0039, "b1": 0.0238, "b2": 0.0670, "b3": -0.0003,
               "Lx": 2.2518, "Ly": -0.8048, "L12x": 0.8688, "L12y": -0.3105, "L12z": 0.3858}
    # one sentence, one claim: each printed value is one element of its sentence's claim, to its printed digits
    for name, value in printed.items():
        c = by_source[f"sensitivity:{name}"]
        i = c.source.index(f"sensitivity:{name}")
        assert c.paper[i] == value and c.tolerance.part("abs", i) == pytest.approx(5e-5), name
    assert {by_source[f"sensitivity:{n}"].id for n in printed} == {"vi_a_temporaries", "vi_a_Lx_Ly", "vi_a_L12"}
    # (59)'s values: the range over the admissible k (issue 15) must hold the printed value; one sentence, one claim
    dl = by_source["sensitivity:dLx_k_lo"]
    assert dl.source == ("sensitivity:dLx_k_lo", "sensitivity:dLx_k_hi", "sensitivity:dLy_k_lo", "sensitivity:dLy_k_hi")
    assert dl.paper == [0.3064, 0.3064, -0.1053, -0.1053] and dl.tolerance.abs == pytest.approx(5e-5)
    assert dl.compare == ("at_most", "at_least", "at_most", "at_least")
    # the one sentence of the maximum errors: (57)'s range over k and the exact maxima, one claim, one verdict
    m = next(c for c in claims if c.id == "vi_a_max_errors")
    for i, (name, value) in enumerate({"dL12x": 0.0180, "dL12y": -0.0048, "dL12z": -0.0445}.items()):
        assert m.source[2 * i: 2 * i + 2] == (f"sensitivity:{name}_k_lo", f"sensitivity:{name}_k_hi")
        assert m.paper[2 * i: 2 * i + 2] == [value, value] and m.compare[2 * i: 2 * i + 2] == ("at_most", "at_least")
        assert m.source[6 + i] == f"claims:eq59_exact_max_{name}" and m.paper[6 + i] == abs(value)
        assert m.compare[6 + i] == "at_most"
    assert all(by_source[s] is m for s in m.source)  # no other claim judges these numbers
    assert m.tolerance.abs == pytest.approx(5e-5)
    # the printed calibration results: one sentence, one setting (our cameras' planted truth, read from the scenes)
    planted = by_source["derived:calibration_planted_intrinsics"]
    assert planted.kind == "setting" and planted.id == "vi_a_intrinsics"
    assert planted.paper == pytest.approx([x for K in (C1, C2) for x in (K.kx, K.ky, K.u0, K.v0)])
    assert all(f"{k} = {v:g}" in planted.text for cam, K in (("1", C1), ("2", C2))
               for k, v in ((f"kx{cam}", K.kx), (f"ky{cam}", K.ky), (f"u0{cam}", K.u0), (f"v0{cam}", K.v0)))
    prec = next(c for c in claims if c.id == "vi_a_precision")
    assert "quite satisfactory" in prec.text and prec.kind == "measured"
    assert by_source["derived:exp1_k_theta"].paper == 0.4 and by_source["derived:exp1_k_theta"].kind == "setting"
    assert by_source["derived:exp1_Kp"].paper == [0.3, 0.5, 0.5]
    assert by_source["claims:eq58_exact_dL"].paper == [0.001, 0.001]
    assert all(c.why for c in claims if c.fixed)
    # each paper statement once: no source judges two of the paper's statements (k_s, which (42) and VII-A
    # contradict, is judged once, as VII-A's setting; (42)'s range is an erratum that shows the value)
    from collections import Counter
    twice = {s for s, n in Counter(s for c in claims if c.kind != "beyond" and not c.fixed
                                   for s in c.source).items() if n > 1}
    assert not twice, f"sources counted twice: {sorted(twice)}"
    assert {c.id for c in claims if c.kind == "erratum"} >= {"v_eq41_printed", "v_k_s_range", "v_stop_rule"}
    # every claim names its evidence, and a difference has a one-line reason or an explanation
    assert all(c.evidence for c in claims if c.source and not c.fixed)
    assert all(c.section == "Beyond the paper" for c in claims if c.kind == "beyond")


def test_claims_name_existing_evidence_and_the_report_text_resolves():
    """The evidence files exist in the committed results (the ledger's own tables may not be regenerated yet), and,
    once every claim has its value, every placeholder of paper/report.toml names an existing value."""
    from study.output.report import load_report_text, parse_evidence
    from study.output.values import read_values

    claims = load_claims(ROOT / "paper/claims.toml")
    for c in claims:
        for ev in c.evidence:
            path, _ = parse_evidence(ev)
            stem = Path(path).stem
            if stem.startswith("claims") and not (ROOT / path).exists():
                continue  # the ledger's own study, regenerated by make reproduce
            assert (ROOT / path).exists(), f"{c.id}: evidence {path} does not exist"
    values = read_values(ROOT / "results/values")
    from study.output.claims import judge_all

    if any(j.verdict == MISSING for j in judge_all(claims, values)):
        pytest.skip("results/values are incomplete (ledger results not regenerated yet): make reproduce")
    text = load_report_text(ROOT / "paper/report.toml")
    for h in text["headlines"]:
        for key in re.findall(r"\{([a-z0-9_]+:[A-Za-z0-9_.\-]+?)(?:\[\d+\])?(?:\|[^}]*)?\}", h):
            area = key.split(":")[0]
            if (ROOT / "results/values" / f"{area}.json").exists():
                assert key in values, f"headline placeholder {key} has no value"


@pytest.mark.skipif(not PAPER.exists(), reason="paper text not available")
def test_every_printed_number_of_the_worked_example_is_in_the_paper_text():
    """The paper values were copied from the paper: each printed digit string occurs in its text."""
    text = PAPER.read_text(encoding="utf-8")
    start = text.index("The precision in calibrating the intrinsic parameters")
    para = text[start:start + 1500]
    found = [float(x) for x in re.findall(r"=[\s$]*(-?\d+\.\d+)", para)]
    claims = load_claims(ROOT / "paper/claims.toml")
    listed = [p for c in claims for p in (c.paper if isinstance(c.paper, list) else [c.paper]) if isinstance(p, float)]
    for x in found:
        # a number judged in a claim, or a printed principal point quoted in the claim that judges it (vi_a_precision)
        assert any(abs(x - p) < 1e-12 for p in listed) or any(f"= {x:g}" in c.text for c in claims if c.id == "vi_a_precision"), \
            f"{x} of Sec. VI-A is not listed in claims.toml"
    assert len(found) >= 24  # 8 intrinsics + 16 worked-example numbers


# -------------------------------------------------------------------------------- report building
def make_tree(root: Path) -> ReportInputs:
    (root / "paper").mkdir(parents=True)
    shutil.copy(ROOT / "paper/figures.toml", root / "paper/figures.toml")
    (root / "paper/claims.toml").write_text(
        '[[claim]]\nid = "k"\nsection = "VI-A"\nlocation = "p"\ntext = "kx = 2499.9"\npaper = 2499.9\n'
        'unit = "px"\nsource = "calibration:c1_kx"\ntolerance = { rel = 0.01, reason = "r", basis = "exact" }\n'
        'evidence = ["results/tables/t.csv?quantity=a1"]\n'
        '[[claim]]\nid = "m"\nsection = "VI-A"\nlocation = "p"\ntext = "five"\nreading = "our reading"\npaper = 5\n'
        'source = "sensitivity:vib_gain"\ntolerance = { abs = 0, reason = "r", basis = "exact" }\nevidence = ["results/tables/t.csv"]\n'
        '[[claim]]\nid = "h"\nsection = "VII"\nlocation = "p"\ntext = "UP6"\npaper = "UP6"\n'
        'kind = "not reproducible"\nwhy = "hardware"\n'
        '[[claim]]\nid = "b"\nsection = "Beyond the paper"\nlocation = "p"\ntext = "ours"\npaper = 1.0\n'
        'kind = "beyond"\nsource = "calibration:extra"\ntolerance = { abs = 0, reason = "r", basis = "exact" }\ncompare = "at_least"\n'
        'evidence = ["results/values/calibration.json"]\n', encoding="utf-8")
    (root / "requirements.lock").write_text("# Python 3.11\nnumpy==2.4.6 \\\n    --hash=sha256:00\n", encoding="utf-8")
    write_values("calibration", {"c1_kx": {"value": 2501.2, "note": "closed form | 20 views"}, "extra": 3},
                 root / "results/values")
    (root / "results/tables").mkdir(parents=True)
    (root / "results/tables/t.csv").write_text("quantity,paper,reproduced,seed\na1,0.0224,0.02237123,11\n"
                                               "a2,0.0676,0.0676,12\n")
    (root / "scenes").mkdir()
    (root / "scenes/s.toml").write_text('kind = "x"\nseed = 7\n[views]\nnoise_seed = 9\n')
    return ReportInputs(root=root)


def test_report_is_deterministic_and_computes_verdicts(tmp_path):
    inp = make_tree(tmp_path / "a")
    text = build_report(inp)
    assert text == build_report(inp)
    inp2 = make_tree(tmp_path / "b")  # same contents elsewhere: same bytes (no absolute paths)
    assert build_report(inp2) == text
    assert str(tmp_path) not in text
    row = next(line for line in text.splitlines() if "`k`" in line and line.startswith("| <a id"))
    assert "2501.2 px" in row and "| reproduced |" in row and "| ±1 % (exact) |" in row
    assert "| +0.95 tol |" in row  # (25.0 - 1.3) / 25.0 tolerances inside
    details = text[text.index('<details id="details-k">'):]
    details = details[:details.index("</details>")]
    assert "closed form | 20 views" in details and "(basis: exact)" in details
    assert "[t.csv](../results/tables/t.csv)" in details and "quantity=a1" in details
    row = next(line for line in text.splitlines() if "`m`" in line and line.startswith("| <a id"))
    assert "**missing**" in row and "](#details-m)" in row
    assert "**Read as:** our reading" in text[text.index('<details id="details-m">'):]
    toc = text[text.index("**Contents**"):text.index("## Verdicts")]
    assert "- [Claims](#claims)" in toc and "  - [VI-A](#vi-a)" in toc and "  - [VII](#vii)" in toc
    assert "| reproduced | 1 |" in text and "| missing | 1 |" in text and "| not reproducible in simulation | 1 |" in text
    assert "| **total** | **3** |" in text  # the beyond row is not counted with the paper's statements
    assert "Beyond the paper (not counted above): 1 additions of ours; 1 meet our threshold" in text
    assert "| VI-A | 1 | 0 | 0 | 0 | 0 | 0 | 0 | 1 | 0 | 2 |" in text and "| VII | 0 | 0 | 0 | 0 | 0 | 0 | 0 | 0 | 1 | 1 |" in text
    assert "`calibration:extra`" in text and "holds" in text  # the beyond row, judged against its threshold
    assert "| `scenes/s.toml` | `seed` | 7 |" in text and "views.noise_seed" in text
    assert "| `results/tables/t.csv` | `seed column` | 11, 12 |" in text
    assert "### Fig. 9." in text and "no <code>results/figures/fig9*.png</code>" in text
    assert "0.022371" in text  # table cells rounded to 5 significant digits
    tables = text[text.index("## Tables behind the claims"):text.index("## Seeds")]
    assert "| a1 |" in tables and "| a2 |" in tables  # the whole small table (claim m names it unfiltered)
    assert "numpy 2.4.6" in text and "Python 3.11" in text and "not recorded" in text
    (tmp_path / "a/results/runtime.json").write_text('{"reproduce_seconds": 300, "date": "2026-01-02", '
                                                     '"machine": {"cores": 2}}', encoding="utf-8")
    text2 = build_report(inp)
    assert "took 300 s" in text2 and "cores: 2" in text2 and text2 == build_report(inp)


def test_tables_show_only_the_rows_the_claims_use(tmp_path):
    from study.output.report import select_rows

    head, body = ["a", "b"], [["1", "x"], ["2.0", "y"], ["3", "x"]]
    assert select_rows(head, body, [("a", "2")]) == [1] and select_rows(head, body, [("b", "x")]) == [0, 2]
    assert select_rows(head, body, [("b", "x"), ("a", "3")]) == [2] and select_rows(head, body, [("c", "1")]) == []
    inp = make_tree(tmp_path)
    doc = (tmp_path / "paper/claims.toml").read_text().replace('evidence = ["results/tables/t.csv"]\n', "")
    (tmp_path / "paper/claims.toml").write_text(doc.replace('source = "sensitivity:vib_gain"', 'source = "sensitivity:vib_gain"\n'
                                                              'evidence = ["results/values/sensitivity.json"]'))
    text = build_report(inp)
    tables = text[text.index("## Tables behind the claims"):text.index("## Seeds")]
    assert "| a1 |" in tables and "| a2 |" not in tables and "the 1 rows the claims use" in tables


def test_report_links_figures_relative_to_the_report(tmp_path):
    inp = make_tree(tmp_path)
    figdir = tmp_path / "results/figures"
    figdir.mkdir(parents=True)
    for stem in ("fig1_parallels", "fig10_other", "calibration_accuracy"):
        (figdir / f"{stem}.png").write_bytes(b"png")
    text = build_report(inp)
    fig1 = text[text.index("### Fig. 1."):text.index("### Fig. 2.")]
    assert 'src="../results/figures/fig1_parallels.png"' in fig1 and "fig10_other" not in fig1
    tail = text[text.index("## Further figures"):]
    assert "fig10_other" in tail and "calibration_accuracy" in tail
    assert "**no caption**" in tail  # the tree's figures.toml captions none of these


def test_every_committed_figure_has_a_caption():
    from study.output.report import load_paper_figures

    figures, captions = load_paper_figures(ROOT / "paper/figures.toml")
    numbered = {f.number for f in figures}
    for png in sorted((ROOT / "results/figures").glob("*.png")):
        m = re.match(r"^fig(\d+)(?![0-9])", png.stem)
        assert (m and int(m.group(1)) in numbered) or png.stem in captions, f"{png.name} has no caption"


def test_report_script_error_is_one_line(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, str(ROOT / "scripts/report.py"), "--root", str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "claims" in r.stderr and "Traceback" not in r.stderr


def test_fmt_value():
    assert fmt_value(0.02237123) == "0.0223712" and fmt_value(25.0) == "25" and fmt_value(True) == "true"
    assert fmt_value([0.3, 1]) == "[0.3, 1]" and fmt_value(None) == "—" and fmt_value(1e-5) == "1e-05"


# --------------------------------------------------------------------------------------- schematics
def test_vanishing_points_are_the_images_of_the_world_directions():
    from study.geometry.calibration import vanishing_points

    R, t = look_at([1200.0, -900.0, 2500.0], [30.0, -20.0, 0.0], up=(0.0, 1.0, 0.0))
    uv = project_world(rectangle_corners(300.0, 200.0), R, t, C1)
    vh, vv = vanishing_points(uv)
    for d, vp in ((R[:, 0], vh), (R[:, 1], vv)):  # image of the direction n (resp. o): K d / d_z
        assert vp == pytest.approx([C1.kx * d[0] / d[2] + C1.u0, C1.ky * d[1] / d[2] + C1.v0], rel=1e-9)
    R0, t0 = look_at([0.0, 0.0, 3000.0], [0.0, 0.0, 0.0], up=(0.0, 1.0, 0.0))  # fronto-parallel
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        vanishing_points(project_world(rectangle_corners(300.0, 200.0), R0, t0, C1))


def test_figure_bytes_are_reproducible_without_timestamps(tmp_path):
    from study.output.figures import save_figure
    from study.world.specs import load_spec
    from study.geometry.camera import Camera
    from study.output.schematics import fig1_parallels

    seq = load_spec(ROOT / "scenes/calibration_c1.toml")
    R, t = seq.sample(3)
    outs = []
    for k in range(2):
        cam = Camera("C1", seq.camera, R[0], t[0], seq.image_size)
        outs.append(save_figure(fig1_parallels(cam, seq.corners_w), tmp_path / f"f{k}"))
    for a, b in zip(*outs):
        assert a.read_bytes() == b.read_bytes(), a.suffix
    pdf = outs[0][1].read_bytes()
    png = outs[0][0].read_bytes()
    assert b"CreationDate" not in pdf and b"ModDate" not in pdf and b"Producer" not in pdf
    assert b"tIME" not in png and b"Software" not in png


# ----------------------------------------------------------------------------- derived run facts
def test_trajectory_facts_against_a_hand_made_run():
    import pandas as pd

    from study.output.derived import trajectory_facts

    nan = float("nan")
    true = [100.0, 75.0, 50.0, 30.0, 20.0, 10.0, 5.0, 2.0, 1.0]
    est = [nan, nan, 70.0, 40.0, 26.0, 12.0, 5.5, 2.2, 1.1]  # errors 20, 10, 6, 2, 0.5, 0.2, 0.1
    df = pd.DataFrame({"step": range(9), "method": "pose_based",
                       "phase": ["constant"] * 3 + ["pid"] * 6,
                       "step_mm": [25, 25, 25, 20, 10, 10, 5, 3, 1],
                       "true_distance_mm": true, "est_distance_mm": est, "raw_distance_mm": est})
    f = trajectory_facts(df, "pose_based")
    assert f["max_step_mm"] == 25 and f["constant_steps"] == 3 and f["moves_before_distance"] == 2
    # 7 estimates: first ceil(14/3) = 5 (median of 20, 10, 6, 2, 0.5 = 6), last 2 (median of 0.2, 0.1 = 0.15)
    assert f["distance_abs_err_early_mm"] == pytest.approx(6.0) and f["distance_abs_err_end_mm"] == pytest.approx(0.15)
    # relative: 20/50, 10/30, 6/20, 2/10, 0.5/5 (median 0.3) against 0.2/2, 0.1/1 (median 0.1)
    assert f["distance_rel_err_early"] == pytest.approx(0.3) and f["distance_rel_err_end"] == pytest.approx(0.1)
    assert f["end_more_precise"] is True
    df2 = df.copy()
    df2.loc[7:, "est_distance_mm"] = [2.0 * 1.5, 1.0 * 1.5]  # 50 % off at the end: the absolute error still shrinks
    g = trajectory_facts(df2, "pose_based")
    assert g["distance_abs_err_end_mm"] < g["distance_abs_err_early_mm"] and g["end_more_precise"] is False
    with pytest.raises(InputError, match="no rows for method"):
        trajectory_facts(df, "position_based")
    with pytest.raises(InputError, match="missing column"):
        trajectory_facts(df.drop(columns="phase"), "pose_based")


def test_readme_states_the_verdict_counts_the_generator_produces():
    """README.md's counts are the report's, once every value exists (a branch whose ledger results were not
    regenerated yet has missing values: then the counts are not final and the check is skipped)."""
    from collections import Counter

    from study.output.claims import judge_all
    from study.output.values import read_values

    js = judge_all(load_claims(ROOT / "paper/claims.toml"), read_values(ROOT / "results/values"))
    if any(j.verdict == MISSING for j in js):
        pytest.skip("results/values are incomplete: regenerate with make reproduce")
    paper = [j for j in js if j.claim.kind != "beyond"]
    n = Counter(j.verdict for j in paper)
    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    want = (f"judges {len(paper)} statements of the paper, each once (one sentence, one claim): "
            f"{n[REPRODUCED]} reproduced, {n[VERIFIED]} verified (exact, noise-free checks of the derivation), "
            f"{n[DIFFERS]} differ, {n[INCONCLUSIVE]} are inconclusive (a one-sided test that neither supports nor rejects), "
            f"{n[SETTING]} are settings the reproduction uses, "
            f"{n[BY_CONSTRUCTION]} hold{'s' if n[BY_CONSTRUCTION] == 1 else ''} by construction, "
            f"{n[ERRATUM]} {'is an erratum or departure' if n[ERRATUM] == 1 else 'are errata or departures'}, "
            f"{n[NOT_REPRODUCIBLE]} are not reproducible in simulation")
    assert want in readme, f"README.md should say: {want}"
    assert f"{len(js) - len(paper)} additions of ours" in readme


def test_sweep_facts_against_hand_made_tables(tmp_path):
    """The slope of the line-pose error, the 1R2 ratio and the cross-ratio exponents from tables built from known
    laws (error = 1.3 sigma; err = 0.02 sigma r_de / r^2 as (69) predicts)."""
    import pandas as pd

    from study.output.derived import sweep_values

    s = np.array([0.1, 0.2, 0.5, 1.0, 2.0])
    pd.DataFrame({"sigma_px": s, "median_deg": 1.3 * s}).to_csv(tmp_path / "pose_line_direction_noise.csv", index=False)
    pd.DataFrame({"lines_per_group": [2, 10], "sigma_px": 0.5, "method": "paper",
                  "R12_median_deg": [2.0, 1.5]}).to_csv(tmp_path / "pose_relative_rotation.csv", index=False)
    rng = np.random.default_rng(1)
    r = rng.uniform(2, 20, 40)
    rde = rng.uniform(30, 200, 40)
    sig = rng.choice([0.01, 0.1], 40)
    mc = 0.02 * sig * rde / r**2
    pd.DataFrame({"failed": 0, "pred67_rms_rel": 0.01, "mc_rms_rel": mc, "sigma_px": sig, "r_px": r, "r_prev_px": r,
                  "r_de_px": rde, "mc_over_pred69": 1.0}).to_csv(tmp_path / "sensitivity_linearization_cross_ratio.csv",
                                                                  index=False)
    v = sweep_values(tmp_path)
    assert v["line_error_noise_slope"]["value"] == pytest.approx(1.0, abs=1e-4)
    assert v["R12_more_lines_ratio"]["value"] == pytest.approx(0.75)
    assert v["cr_error_exponents"]["value"] == pytest.approx([1.0, 2.0], abs=1e-3)
    assert np.isnan(v["eq69_break_r_over_rde"]["value"])  # the ratio is 1 everywhere: (69) never breaks
    assert v["cr_error_exponent_b_se"]["value"] == pytest.approx(0.0, abs=1e-6)  # an exact law: no residual
    assert v["cr_error_exponents_all"]["value"] == pytest.approx([1.0, 2.0], abs=1e-3)


def test_step_limit_sign_test_from_a_hand_made_control_table(tmp_path):
    """The one-sided exact sign test against binomial sums done by hand: 6 seeds past the target only without the
    limit and 2 only with it: P(X >= 6 | 8, 1/2) = (28 + 8 + 1) / 256."""
    import pandas as pd

    from study.output.derived import sign_test_p, sweep_values

    assert sign_test_p(6, 2) == pytest.approx(37 / 256) and sign_test_p(0, 0) == 1.0 and sign_test_p(1, 0) == 0.5
    free = [True] * 7 + [False] * 3 + [False] * 22
    lim = [False] * 6 + [True] + [True, True] + [False] * 23
    rows = [{"cell": c, "experiment": 2, "method": "pose_based", "seed": s, "step_past_target": p}
            for c, flags in (("no_step_limit", free), ("nominal", lim)) for s, p in enumerate(flags)]
    pd.DataFrame(rows).to_csv(tmp_path / "claims_control.csv", index=False)
    v = sweep_values(tmp_path)
    assert v["exp2_step_limit_sign_test_p"]["value"] == pytest.approx(37 / 256, abs=1e-4)
    assert "exp1_step_limit_sign_test_p" not in v


def test_margins_in_tolerance_units_signed_inside_positive():
    from study.output.claims import margins, worst_margin

    v = {"a:x": {"value": 1.06}, "a:y": {"value": [0.5, 3.0]}, "a:sd": {"value": 0.02}}
    m = margins(claim(), v)  # paper 1.0 +- 0.1: 0.06 off = 0.4 tolerances inside
    assert [(round(x.value, 9), x.unit) for x in m] == [(0.4, "tol")] and m[0].text() == "+0.40 tol"
    out = margins(claim(), {"a:x": {"value": 1.15}})[0]
    assert out.value == pytest.approx(-0.5) and out.text() == "-0.50 tol"  # half a tolerance outside
    bound = claim(paper=2.0, compare="at_least", tolerance={"abs": 0, "basis": "threshold", "reason": "a bare bound here"})
    assert margins(bound, {"a:x": {"value": 3.0}})[0].text() == "+50 % of ref"  # a bare bound: fraction of the reference
    assert margins(bound, {"a:x": {"value": 2.0}})[0].text() == "0"
    sd = claim(paper=1.0, tolerance={"abs": 0.01, "sd": "a:sd", "k": 3, "basis": "sd", "reason": "3 sd of the runs"})
    assert margins(sd, v)[0].value == pytest.approx((0.06 - 0.06) / 0.06)  # 3 sd = 0.06 > 0.01, right on the edge
    lst = claim(source="a:y", paper=[0.4, 3.0], tolerance={"abs": [0.2, 1.0], "basis": "exact", "reason": "r"})
    worst = worst_margin(lst, v)
    assert worst.element == 0 and worst.value == pytest.approx(0.5)  # 0.1 of 0.2 beats 0 of 1.0
    assert margins(claim(paper=True, tolerance=None), {"a:x": {"value": True}}) == []
    assert margins(claim(kind="by construction", why="w"), v) == []


def test_the_real_report_has_contents_short_cells_and_every_claims_details():
    from study.output.report import MAX_CELL, build_report

    text = build_report(ReportInputs(root=ROOT))
    assert "**Contents**" in text and "- [Claims](#claims)" in text and "- [Beyond the paper](#beyond-the-paper)" in text
    rows = [line for line in text.splitlines() if line.startswith('| <a id="claim-')]
    ids = [c.id for c in load_claims(ROOT / "paper/claims.toml")]
    assert len(rows) == len(ids)
    for line in rows:
        cells = re.split(r"(?<!\\)\|", line.strip().strip("|"))
        assert len(cells) == 7, line[:80]
        assert max(len(c.strip()) for c in cells) <= MAX_CELL, line[:80]
    for cid in ids:
        anchor = "details-" + re.sub(r"[^a-z0-9]+", "-", cid.lower()).strip("-")
        assert f'<details id="{anchor}">' in text and f"](#{anchor})" in text, cid


def test_readme_10000_seed_figures_are_the_committed_tables():
    """The README's 10,000-seed acceptance rates are those of results/tables/robustness_10k.csv (`make
    robustness-10k`), in both places it states them."""
    import pandas as pd

    path = ROOT / "results/tables/robustness_10k.csv"
    if not path.exists():
        pytest.skip("results/tables/robustness_10k.csv is not committed yet: run `make robustness-10k` (~5 min)")
    df = pd.read_csv(path)
    assert set(df.seeds) == {10000} and sorted(df.method) == ["pose_based", "position_based"]
    assert (df.experiment == 2).all() and (df.axis == "noise").all() and (df.level == 0.2).all()

    def short(x: float) -> str:
        return f"{x:.4f}".rstrip("0").rstrip(".")

    pose = short(float(df[df.method == "pose_based"].accept_frac.iloc[0]))
    pos = short(float(df[df.method == "position_based"].accept_frac.iloc[0]))
    readme = " ".join((ROOT / "README.md").read_text(encoding="utf-8").split())
    assert f"10,000 seeds per cell confirm it: {pose} against {pos}" in readme
    assert f"reaches the target in {pose} of the runs, the position-based one in {pos}" in readme
    assert "results/tables/robustness_10k.csv" in readme and "make robustness-10k" in readme


def test_stochastic_claims_are_judged_on_seeded_distributions_not_on_one_rendered_run():
    """Issue 15: a single rendered run (the experiments' own values, the facts of their trajectory tables) is an
    illustration; no judged claim takes it as its reproduced value or baseline, and the sentences of VII-B and VIII
    on similar effectiveness and robustness are the paper's claims (no "beyond" copy of them)."""
    import re

    claims = load_claims(ROOT / "paper/claims.toml")
    one_run = re.compile(r"^(experiments:exp[12]_|derived:exp[12]_(pose_based|position_based)_|derived:exp2_R12|"
                         r"derived:exp2_cross_ratio|calibration:c[12]_(kx|ky|u0|v0)(_refined)?$|"
                         r"claims:box_one_view_rendered)")
    judged = [c for c in claims if c.kind in ("measured", "beyond") and c.tolerance is not None]
    bad = {c.id: [s for s in c.source + c.baseline if one_run.match(s)] for c in judged}
    assert not {k: v for k, v in bad.items() if v}, "claims judged on one rendered run"
    ids = {c.id for c in claims}
    assert not ids & {"beyond_similar_success", "beyond_noise_robust", "beyond_intrinsic_robust", "c1_u0", "c2_u0",
                      "c2_v0", "c1_v0"}
    by_id = {c.id: c for c in claims}
    assert by_id["vii_b_similar"].kind == "measured" and by_id["vii_b_similar"].tolerance.basis == "binomial"
    # the point-correspondence comparison is by construction (iv_b_no_point_matching): context, not judged again
    assert by_id["viii_line_matching_robust"].kind == "measured" and len(by_id["viii_line_matching_robust"].source) == 2
    assert by_id["v_stop_rule"].kind == "erratum" and by_id["vii_a_gain_tuning"].kind == "not reproducible"
    # the single trials of the refinement and of the rendered box are now distributions (median / p90, 32+ seeds)
    assert all(s.startswith("evidence:") and s.endswith("_ml_median") for s in by_id["beyond_refined_c1"].source)
    assert by_id["beyond_box_rendered"].source == ("claims:box_rendered_k_err_pct_p90", "claims:box_rendered_pp_err_px_p90")
    # no bound is a loop parameter or the library's guard: the smoothness bound and the 'correlated' band are measured
    smooth = by_id["vii_a_orientation_smooth"].tolerance
    assert smooth.basis == "threshold" and smooth.sd == "claims:exp1_pose_based_ori_median" and "theta_tol" not in smooth.reason
    assert by_id["vii_b_correlated_equations"].source[0] == "claims:correlated_lines_frac"
    # one sentence, one claim: the numbers of VI-A's maximum errors are judged by vi_a_max_errors alone
    assert not ids & {"vi_a_dL12x", "vi_a_dL12y", "vi_a_dL12z"}
    texts = [c.text for c in claims if c.kind != "beyond"]
    for phrase in ("The maximum errors in a line pose", "If the errors in feature points are limited to 0.1 pixel",
                   "will reach the maximum values", "With the Hough transform"):
        assert sum(phrase in t for t in texts) == 1, phrase
    # every claim of ledger-a's part says where its tolerance comes from
    mine = re.compile(r"^(vii_|viii_(no_|line_|r12_)|c[12]_|vi_a_(precision|dL|Lx|max_|case2|feature|kx_ky)|vi_b_(rough|main)|v_stop)")
    assert all(c.tolerance.basis for c in claims if mine.match(c.id) and c.tolerance is not None)


def test_derived_settings_and_binomial_errors_from_hand_made_specs_and_sweeps(tmp_path):
    """The Exp. 2 set-up, the filter and the stop rule read from a spec; the standard error of the difference of two
    acceptance fractions of the robustness table, computed by hand (pooled, one success and one failure added)."""
    import pandas as pd

    from study.output.derived import sweep_values, trajectory_values

    spec = tmp_path / "e.toml"
    spec.write_text('[tool]\nkind = "bar"\n[control]\nlow_pass_alpha = 0.5\nfilter_moved = true\n'
                    'reach_px = 1.0\nr_zero_px = 0.5\n', encoding="utf-8")
    none = tmp_path / "n.toml"
    none.write_text('[control]\nlow_pass_alpha = 1.0\nreach_px = inf\nr_zero_px = 0.5\n', encoding="utf-8")
    v = trajectory_values(tmp_path, {1: none, 2: spec})
    assert v["exp2_tool_kind"]["value"] == "bar" and "exp1_tool_kind" not in v
    assert v["exp2_distance_filter"]["value"] == "low-pass" and v["exp1_distance_filter"]["value"] == "none"
    assert v["exp1_stop_rule"]["value"] == "both moved image distances zero"
    assert v["exp2_stop_rule"]["value"] != v["exp1_stop_rule"]["value"]
    rows = [{"experiment": 2, "axis": "noise", "level": 0.2, "method": m, "accept_frac": f, "seeds": 50}
            for m, f in (("pose_based", 0.8), ("position_based", 1.0))]
    pd.DataFrame(rows).to_csv(tmp_path / "robustness.csv", index=False)
    s = sweep_values(tmp_path)
    p = (40 + 50 + 1) / 102
    assert s["robust_noise_0p2px_accept_diff_se"]["value"] == pytest.approx(np.sqrt(p * (1 - p) * (2 / 50)), abs=1e-4)
    assert s["robust_noise_0p2px_pose_based_accept_frac"]["value"] == 0.8
