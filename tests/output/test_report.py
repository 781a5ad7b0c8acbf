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
from study.output.claims import (DIFFERS, MISSING, NOT_REPRODUCIBLE, REPRODUCED, judge, load_claims, parse_claim,
                          parse_claims)
from study.errors import DegenerateGeometryError, InputError
from study.output.report import ReportInputs, build_report, fmt_value
from study.output.values import write_values

ROOT = Path(__file__).resolve().parents[2]
PAPER = (Path("/work/shared/seed/000_e0461ae09f154913.txt"))


def claim(**kw):
    base = {"id": "x", "section": "S", "location": "L", "text": "t", "paper": 1.0, "source": "a:x",
            "tolerance": {"abs": 0.1, "reason": "r"}}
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
    rel = claim(paper=2000.0, tolerance={"rel": 0.01, "reason": "r"})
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
    c = claim(source=None, tolerance=None, paper="UP6 robot", verdict=NOT_REPRODUCIBLE, why="hardware")
    assert judge(c, {}).verdict == NOT_REPRODUCIBLE and judge(c, {}).note == "hardware"
    c2 = claim(verdict=NOT_REPRODUCIBLE, why="no paper value")
    j = judge(c2, vals(7.0, "ours"))
    assert j.verdict == NOT_REPRODUCIBLE and j.reproduced == 7.0


def test_lists_bools_strings_and_bounds():
    c = claim(paper=[0.3, 0.5, 0.5], tolerance={"abs": 0, "reason": "setting"})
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
    bound = claim(paper=25.0, compare="at_most", tolerance={"abs": 0, "reason": "bound"})
    assert judge(bound, vals(3.0)).verdict == REPRODUCED
    assert judge(bound, vals(25.5)).verdict == DIFFERS
    low = claim(paper=2.0, compare="at_least", tolerance={"abs": 0, "reason": "bound"})
    assert judge(low, vals(2.0)).verdict == REPRODUCED and judge(low, vals(1.9)).verdict == DIFFERS
    assert judge(claim(), vals("1.0")).verdict == DIFFERS  # a string is not a number


def test_comparative_claims_use_the_baseline_value():
    c = claim(paper="more robust", baseline="a:y", compare="at_least", tolerance={"abs": 0, "reason": "r"})
    both = {"a:x": {"value": 0.9, "note": ""}, "a:y": {"value": 0.5, "note": ""}}
    j = judge(c, both)
    assert j.verdict == REPRODUCED and j.baseline_value == 0.5 and "0.9 ≥ 0.5" in j.note
    both["a:y"]["value"] = 0.95
    assert judge(c, both).verdict == DIFFERS
    assert judge(c, {"a:x": {"value": 0.9, "note": ""}}).verdict == MISSING
    sim = claim(paper="similar", baseline="a:y", tolerance={"abs": 1.0, "reason": "r"})
    assert judge(sim, {"a:x": {"value": 1.9, "note": ""}, "a:y": {"value": 1.2, "note": ""}}).verdict == REPRODUCED
    assert judge(sim, {"a:x": {"value": 2.3, "note": ""}, "a:y": {"value": 1.2, "note": ""}}).verdict == DIFFERS
    with pytest.raises(InputError, match="baseline"):
        claim(baseline="nocolon")


def test_tolerance_from_a_standard_deviation_value():
    c = claim(paper=367.4, tolerance={"abs": 10, "sd": "a:sd", "k": 3, "reason": "3 sd of the views' bound"})
    vals_ = {"a:x": {"value": 385.0, "note": ""}, "a:sd": {"value": 6.0, "note": ""}}
    j = judge(c, vals_)  # |385 - 367.4| = 17.6 <= max(10, 18)
    assert j.verdict == REPRODUCED and "3 sd = 18" in j.note and j.claim.tolerance.abs == 10
    vals_["a:sd"]["value"] = 2.0  # max(10, 6) = 10 < 17.6
    assert judge(c, vals_).verdict == DIFFERS
    del vals_["a:sd"]
    j = judge(c, vals_)  # the fixed 10 alone: 17.6 > 10
    assert j.verdict == DIFFERS and "fixed tolerance alone" in j.note
    only_sd = claim(paper=367.4, tolerance={"sd": "a:sd", "reason": "r"})
    assert judge(only_sd, vals_).verdict == MISSING
    with pytest.raises(InputError, match="tolerance.sd"):
        claim(tolerance={"abs": 1, "sd": "nocolon", "reason": "r"})


@pytest.mark.parametrize("bad, msg", [
    ({"id": None}, "missing 'id'"),
    ({"paper": None}, "missing 'paper'"),
    ({"source": None}, "give a 'source'"),
    ({"source": "nocolon"}, "AREA:VALUE_ID"),
    ({"tolerance": None}, "needs a 'tolerance'"),
    ({"tolerance": {"abs": 0.1}}, "reason"),
    ({"tolerance": {"abs": -1, "reason": "r"}}, "non-negative"),
    ({"verdict": "reproduced"}, "only"),
    ({"verdict": NOT_REPRODUCIBLE}, "needs a 'why'"),
    ({"compare": "about"}, "compare"),
    ({"colour": "red"}, "unknown key"),
    ({"paper": {"a": 1}}, "paper"),
    ({"location": None}, "missing 'location'"),
])
def test_malformed_claims_are_named(bad, msg):
    with pytest.raises(InputError, match=re.escape(msg)):
        claim(**bad)


def test_duplicate_ids_and_empty_files_are_rejected(tmp_path):
    one = {"id": "x", "section": "S", "location": "L", "text": "t", "paper": True, "source": "a:x"}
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
    assert len(claims) >= 50
    by_source = {c.source: c for c in claims if c.source}
    printed = {"a1": 0.0224, "a2": 0.0676, "a3": -0.0039, "b1": 0.0238, "b2": 0.0670, "b3": -0.0003,
               "Lx": 2.2518, "Ly": -0.8048, "L12x": 0.8688, "L12y": -0.3105, "L12z": 0.3858, "dLx": 0.3064,
               "dLy": -0.1053, "dL12x": 0.0180, "dL12y": -0.0048, "dL12z": -0.0445}
    for name, value in printed.items():
        c = by_source[f"sensitivity:{name}"]
        assert c.paper == value and c.tolerance.abs == pytest.approx(5e-5), name
    for cam, truth in (("c1", C1), ("c2", C2)):
        for k, v in truth.as_dict().items():
            assert by_source[f"calibration:{cam}_{k}"].paper == pytest.approx(v)
    assert by_source["experiments:k_theta"].paper == 0.4
    assert by_source["experiments:Kp"].paper == [0.3, 0.5, 0.5]
    assert by_source["sensitivity:eq58_dL"].paper == 0.001
    assert by_source["sensitivity:vib_gain"].paper == 5
    assert all(c.why for c in claims if c.verdict == NOT_REPRODUCIBLE)


@pytest.mark.skipif(not PAPER.exists(), reason="paper text not available")
def test_every_printed_number_of_the_worked_example_is_in_the_paper_text():
    """The paper values were copied from the paper: each printed digit string occurs in its text."""
    text = PAPER.read_text(encoding="utf-8")
    start = text.index("The precision in calibrating the intrinsic parameters")
    para = text[start:start + 1500]
    found = [float(x) for x in re.findall(r"=[\s$]*(-?\d+\.\d+)", para)]
    claims = load_claims(ROOT / "paper/claims.toml")
    listed = [c.paper for c in claims if isinstance(c.paper, float)]
    for x in found:
        assert any(abs(x - p) < 1e-12 for p in listed), f"{x} of Sec. VI-A is not listed in claims.toml"
    assert len(found) >= 24  # 8 intrinsics + 16 worked-example numbers


# -------------------------------------------------------------------------------- report building
def make_tree(root: Path) -> ReportInputs:
    (root / "paper").mkdir(parents=True)
    shutil.copy(ROOT / "paper/figures.toml", root / "paper/figures.toml")
    (root / "paper/claims.toml").write_text(
        '[[claim]]\nid = "k"\nsection = "VI-A"\nlocation = "p"\ntext = "kx = 2499.9"\npaper = 2499.9\n'
        'unit = "px"\nsource = "calibration:c1_kx"\ntolerance = { rel = 0.01, reason = "r" }\n'
        '[[claim]]\nid = "m"\nsection = "VI-A"\nlocation = "p"\ntext = "five"\nreading = "our reading"\npaper = 5\n'
        'source = "sensitivity:vib_gain"\ntolerance = { abs = 0, reason = "r" }\n'
        '[[claim]]\nid = "h"\nsection = "VII"\nlocation = "p"\ntext = "UP6"\npaper = "UP6"\n'
        'verdict = "not reproducible in simulation"\nwhy = "hardware"\n', encoding="utf-8")
    write_values("calibration", {"c1_kx": {"value": 2501.2, "note": "closed form | 20 views"}, "extra": 3},
                 root / "results/values")
    (root / "results/tables").mkdir(parents=True)
    (root / "results/tables/t.csv").write_text("quantity,paper,reproduced\na1,0.0224,0.02237123\n")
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
    row = next(line for line in text.splitlines() if line.startswith("| `k` |"))
    assert "2501.2 px" in row and "| reproduced |" in row and "closed form \\| 20 views" in row
    row = next(line for line in text.splitlines() if line.startswith("| `m` |"))
    assert "**missing**" in row and "*read as: our reading*" in row
    assert "| reproduced | 1 |" in text and "| missing | 1 |" in text and "| not reproducible in simulation | 1 |" in text
    assert "| VI-A | 1 | 0 | 1 | 0 |" in text and "| VII | 0 | 0 | 0 | 1 |" in text  # counts per section
    assert "`calibration:extra`" in text  # a value no claim uses is listed
    assert "| `scenes/s.toml` | `seed` | 7 |" in text and "views.noise_seed" in text
    assert "### Fig. 9." in text and "no <code>results/figures/fig9*.png</code>" in text
    assert "0.022371" in text  # table cells rounded to 5 significant digits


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


def test_report_script_error_is_one_line(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, str(ROOT / "scripts/report.py"), "--root", str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=60)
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
    assert f["end_more_precise"] is True
    with pytest.raises(InputError, match="no rows for method"):
        trajectory_facts(df, "position_based")
    with pytest.raises(InputError, match="missing column"):
        trajectory_facts(df.drop(columns="phase"), "pose_based")
