"""make verify (study/output/verify.py): the committed results against a rerun, on a copy of the real results."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from study.errors import InputError
from study.output.claims import REPRODUCED, flipped_values, judge, load_claims
from study.output.values import read_values
from study.output.verify import (BEYOND, MISSING, SAME, WITHIN, Change, Rule, Spec, Tol, compare_text, load_spec,
                                 summary_line, verify)

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "verify.py"


def _git(d: Path, *args: str) -> None:
    subprocess.run(["git", "-C", str(d), "-c", "user.name=t", "-c", "user.email=t@t", *args], check=True,
                   capture_output=True)


@pytest.fixture(scope="module")
def committed_repo(tmp_path_factory) -> Path:
    """A git repository holding a copy of the real committed results, the report, the claims and the spec."""
    d = tmp_path_factory.mktemp("repo")
    for sub in ("results/tables", "results/values", "results/reference"):
        shutil.copytree(ROOT / sub, d / sub)
    (d / "results/figures").mkdir(parents=True)
    for png in sorted((ROOT / "results/figures").glob("*.png"))[:6]:
        shutil.copy(png, d / "results/figures" / png.name)
    (d / "paper").mkdir()
    for f in ("paper/REPORT.md", "paper/claims.toml", "results/verify.toml"):
        shutil.copy(ROOT / f, d / f)
    _git(d, "init", "-q")
    _git(d, "add", "-A")
    _git(d, "commit", "-q", "-m", "results")
    return d


@pytest.fixture
def repo(committed_repo: Path, tmp_path: Path) -> Path:
    """A fresh clone of the committed results for one test to change."""
    d = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(committed_repo), str(d)], check=True)
    return d


def _status(v, path: str) -> str:
    return next(f.status for f in v.files if f.path == path)


def test_unchanged_results_reproduce(repo: Path):
    v = verify(repo)
    assert v.ok and not v.verdicts
    assert all(f.status == SAME for f in v.files)
    assert len(v.files) > 40
    assert summary_line(v).endswith(": reproduced")


def test_rounding_level_changes_are_within_tolerance(repo: Path):
    """Every number of a table moved by 1e-11 relative (what another CPU does) passes, and is reported as moved."""
    path = repo / "results/tables/calibration_accuracy.csv"
    lines = path.read_text().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        cells = []
        for c in line.split(","):
            try:
                x = float(c)
                cells.append(c if x == int(x) else f"{x * (1 + 1e-11):.15g}")
            except ValueError:
                cells.append(c)
        out.append(",".join(cells))
    path.write_text("\n".join(out) + "\n")
    v = verify(repo)
    assert _status(v, "results/tables/calibration_accuracy.csv") == WITHIN
    assert v.ok


def test_a_value_moved_by_ten_percent_fails_and_is_named(repo: Path):
    path = repo / "results/values/calibration.json"
    d = json.loads(path.read_text())
    key = next(k for k, e in d.items() if isinstance(e.get("value"), float) and e["value"] != 0)
    d[key]["value"] *= 1.10
    path.write_text(json.dumps(d, indent=2))
    r = subprocess.run([sys.executable, str(SCRIPT), "--root", str(repo)],
                       capture_output=True, text=True)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "results/values/calibration.json: MOVED BEYOND TOLERANCE" in r.stdout
    assert key in r.stdout
    assert "NOT reproduced" in r.stdout.splitlines()[-1]


def test_a_table_cell_moved_by_ten_percent_fails_naming_column_and_row(repo: Path):
    path = repo / "results/tables/pose_relative_rotation.csv"
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    row = lines[3].split(",")
    col = next(i for i, c in enumerate(row) if _isfloat(c) and float(c) != 0 and float(c) != int(float(c)))
    row[col] = repr(float(row[col]) * 1.1)
    lines[3] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    v = verify(repo)
    f = next(f for f in v.files if f.path == "results/tables/pose_relative_rotation.csv")
    assert f.status == BEYOND and not v.ok
    assert f"column {head[col]}, row 3" in f.line()


def _isfloat(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def test_a_verdict_that_changes_is_reported(repo: Path):
    """A reproduced claim's value moved just outside its tolerance: the verdict change is named."""
    claims = load_claims(repo / "paper/claims.toml")
    values = read_values(repo / "results/values")
    claim = next(c for c in claims if judge(c, values).verdict == REPRODUCED and c.source
                 and flipped_values(c, values))
    _, moved = flipped_values(claim, values)[0]
    by_area: dict[str, dict] = {}
    for key, entry in moved.items():
        area, vid = key.split(":", 1)
        by_area.setdefault(area, {})[vid] = entry
    for area, entries in by_area.items():
        (repo / "results/values" / f"{area}.json").write_text(json.dumps(entries, indent=2, sort_keys=True))
    v = verify(repo)
    assert (claim.id, REPRODUCED, "differs") in v.verdicts
    assert not v.ok


def test_report_numbers_may_round_the_other_way_but_not_move(repo: Path):
    ch = Change()
    compare_text("error 0.57 mm in 21 steps", "error 0.58 mm in 21 steps", "line 1", ch)
    assert ch.differs and not ch.n_beyond  # one unit of the last printed digit
    ch = Change()
    compare_text("error 0.57 mm in 21 steps", "error 0.63 mm in 21 steps", "line 1", ch)
    assert ch.n_beyond == 1
    ch = Change()
    compare_text("53 reproduced", "53 reproduce d", "line 1", ch)
    assert ch.n_beyond == 1 and "text changed" in ch.beyond[0]
    report = repo / "paper/REPORT.md"
    text = report.read_text()
    report.write_text(text.replace("reproduced", "not reproduced", 1))
    v = verify(repo)
    assert _status(v, "paper/REPORT.md") == BEYOND


def test_figures_are_compared_by_pixels(repo: Path):
    png = sorted((repo / "results/figures").glob("*.png"))[0]
    rel = str(png.relative_to(repo))
    img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    one = img.copy()
    one[0, 0] = 255 - one[0, 0]
    cv2.imwrite(str(png), one)
    assert _status(verify(repo), rel) == WITHIN
    block = img.copy()
    h, w = block.shape[:2]
    block[: h // 5, : w // 5] = 255 - block[: h // 5, : w // 5]
    cv2.imwrite(str(png), block)
    assert _status(verify(repo), rel) == BEYOND


def test_a_result_not_produced_fails(repo: Path):
    (repo / "results/tables/robustness.csv").unlink()
    v = verify(repo)
    assert _status(v, "results/tables/robustness.csv") == MISSING and not v.ok


def test_rules_set_the_tolerance_of_chaotic_columns():
    spec = Spec(Tol(1e-8, 1e-9, "default"), (
        Rule(("results/tables/exp*_trajectory.csv",), ("position_error_mm",), Tol(0.0, 0.25, "CI reference")),))
    assert spec.tol("results/tables/exp1_trajectory.csv", "position_error_mm").abs == 0.25
    assert spec.tol("results/tables/exp1_trajectory.csv", "x_mm").rel == 1e-8
    assert spec.tol("results/tables/robustness.csv", "position_error_mm").rel == 1e-8


def test_the_committed_spec_is_valid_and_every_tolerance_has_a_reason():
    spec = load_spec(ROOT / "results/verify.toml")
    assert spec.default.rel <= 1e-6 and spec.default.reason
    assert all(r.tol.reason for r in spec.rules)


@pytest.mark.parametrize("figures, match", [
    ("fraction = 'a lot'", "fraction"), ("fraction = 1.5", "fraction"), ("fraction = -0.1", "fraction"),
    ("fraction = nan", "fraction"), ("fraction = true", "fraction"), ("levels = 2.5", "levels"),
    ("levels = -1", "levels"), ("levels = 300", "levels"), ("levels = 'eight'", "levels"),
    ("files = 3", "figures.files"), ("files = {'a.png' = 0.1}", "a.png"),
    ("files = {'a.png' = {fraction = 2, reason = 'r'}}", "a.png"),
    ("files = {'a.png' = {fraction = 0.1, reason = 'r', level = 3}}", "unknown keys"),
])
def test_a_malformed_figure_tolerance_is_one_line_naming_it(tmp_path: Path, figures: str, match: str):
    p = tmp_path / "verify.toml"
    p.write_text(f"[default]\nrel = 1e-8\nreason = 'r'\n[figures]\nreason = 'x'\n{figures}\n")
    with pytest.raises(InputError, match=match) as e:
        load_spec(p)
    assert "\n" not in str(e.value)
    (tmp_path / "figures_not_a_table.toml").write_text("figures = 3\n[default]\nrel = 1e-8\nreason = 'r'\n")
    with pytest.raises(InputError, match=r"\[figures\]: expected a table"):
        load_spec(tmp_path / "figures_not_a_table.toml")


def test_verify_reports_a_malformed_figure_tolerance_in_one_line_and_exits_2(repo: Path):
    spec = repo / "results/verify.toml"
    text = spec.read_text()
    assert "\nlevels = 8\n" in text
    spec.write_text(text.replace("\nlevels = 8\n", "\nlevels = 'eight'\n", 1))
    r = subprocess.run([sys.executable, str(SCRIPT), "--root", str(repo)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip().count("\n") == 0 and "[figures].levels" in r.stderr


def test_a_spec_without_reasons_is_refused(tmp_path: Path):
    p = tmp_path / "verify.toml"
    p.write_text("[default]\nrel = 1e-8\n[figures]\nreason = 'x'\n")
    with pytest.raises(InputError, match="reason"):
        load_spec(p)


def test_outside_a_git_checkout_it_says_so(tmp_path: Path):
    (tmp_path / "results").mkdir()
    shutil.copy(ROOT / "results/verify.toml", tmp_path / "results/verify.toml")
    with pytest.raises(InputError, match="git checkout"):
        verify(tmp_path)


def _numeric_fields(path: Path):
    """(field, value) for every number of a committed table or JSON file (fields as verify names them)."""
    import csv as _csv

    if path.suffix == ".csv":
        rows = list(_csv.reader(path.read_text().splitlines()))
        for row in rows[1:]:
            for name, cell in zip(rows[0], row):
                if _isfloat(cell):
                    yield name, float(cell)
    else:
        def walk(o, key=""):
            if isinstance(o, dict):
                for k, v in o.items():
                    yield from walk(v, f"{key}.{k}" if key else str(k))
            elif isinstance(o, list):
                for v in o:
                    yield from walk(v, key)
            elif isinstance(o, (int, float)) and not isinstance(o, bool):
                yield key, float(o)
        yield from walk(json.loads(path.read_text()))


def test_a_ten_percent_move_of_any_committed_number_fails_except_where_the_spec_says_why():
    """The power of make verify: for every number of every committed result that is not zero up to its absolute
    floor, a 10 % move is beyond its tolerance -- except under a rule whose relative tolerance is 10 % or more,
    which must be one of the stated chaotic quantities (the diverging tails, a measure of rounding)."""
    spec = load_spec(ROOT / "results/verify.toml")
    loose = {r.fields for r in spec.rules if r.tol.rel >= 0.1}
    assert loose == {("*_p90_*", "*_max_*"),
                     ("noise_free_max_error_over_cond_eps*", "calibration:noise_free_max_error_over_cond_eps")}
    checked = 0
    for sub in ("results/tables", "results/values", "results/reference"):
        for path in sorted((ROOT / sub).glob("*")):
            if path.suffix not in (".csv", ".json"):
                continue
            rel = str(path.relative_to(ROOT))
            for name, x in _numeric_fields(path):
                tol = spec.tol(rel, name)
                if tol.rel >= 0.1 or abs(x) * 0.1 <= 10 * tol.abs:
                    continue
                assert not tol.ok(x, x * 1.1), f"{rel}: {name} = {x} moved by 10 % passes ({tol.reason[:60]})"
                checked += 1
    assert checked > 10000


def test_a_row_that_gains_a_cell_and_a_changed_line_end_are_changes(repo: Path):
    path = repo / "results/tables/pose_relative_rotation.csv"
    lines = path.read_text().splitlines()
    lines[2] += ",1"
    path.write_text("\n".join(lines) + "\n")
    assert _status(verify(repo), "results/tables/pose_relative_rotation.csv") == BEYOND
    report = repo / "paper/REPORT.md"
    report.write_text(report.read_text().replace("\n", "\r\n", 3))
    assert _status(verify(repo), "paper/REPORT.md") != SAME


def test_digits_inside_names_are_words_not_numbers():
    ch = Change()
    compare_text("the table robustness_10k.csv and fig7a", "the table robustness_11k.csv and fig7a", "line 1", ch)
    assert ch.n_beyond == 1 and "text changed" in ch.beyond[0]
    ch = Change()
    compare_text("left01.jpg at 0.57 mm", "left01.jpg at 0.58 mm", "line 1", ch)
    assert ch.differs and not ch.n_beyond


def test_a_path_that_is_no_result_is_refused(repo: Path):
    with pytest.raises(InputError, match="not a result"):
        verify(repo, paths=["results/tables/no_such_table.csv"])
    v = verify(repo, paths=["results/tables/robustness.csv"])
    assert [f.path for f in v.files] == ["results/tables/robustness.csv"] and v.ok
