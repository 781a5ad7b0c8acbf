"""``paper/REPORT.md``: the reproduction report in ReScience C form, generated from the claims and the results.

First page: title and original, a short summary, the scope (which of the paper's statements the ledger covers),
the verdict counts per category, every difference with a one-line reason, the headline results, the departures
from the paper, how to rerun, the environment. Then the claims per section (each linked to the tables and figures
behind it), our own additions ("beyond the paper"), the paper's figures beside ours, the studies' figures (all
captioned), the table rows the claims use, the seeds, and the values no claim uses.

Inputs, all relative to the repository root (so the report holds no absolute path): ``paper/claims.toml``
(:mod:`study.output.claims`), ``paper/figures.toml`` (the paper's caption and description of each figure, and
captions of the studies' figures), ``paper/report.toml`` (summary, headlines, departures, scope),
``results/values/*.json`` (:mod:`study.output.values`), ``results/tables/*.csv``, ``results/figures/*.png``,
``scenes/*.toml`` and ``results/reference/*.json`` (seeds), ``requirements.lock`` (package versions) and
``results/runtime.json`` (machine and run time, written only by ``make runtime``). The output depends only on their
contents: no timestamp of the build, no host name, files in sorted order, numbers in a fixed format.
"""
from __future__ import annotations

import csv
import html
import json
import math
import os
import re
import tomllib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import study
from study.errors import InputError
from study.io import read_toml, write_text
from study.output.claims import (PASSING, BY_CONSTRUCTION, ERRATUM, INCONCLUSIVE, DIFFERS, MISSING, NOT_REPRODUCIBLE, REPRODUCED, SETTING, SHOWN,
                                 VERDICTS, Judgement, fill, judge_all, load_claims, margins, one_line_reason,
                                 worst_margin)
from study.output.values import read_values

MAX_TABLE_COLS = 14
#: the paper's words in a claims table are cut to this many characters (the full quote is in the claim's details)
SHORT_QUOTE = 160
#: no cell of a claims table is longer (tests/output/test_report.py checks the real report)
MAX_CELL = 600
#: a table referred to without a row filter is shown whole up to this many rows (else only linked)
MAX_WHOLE_ROWS = 24
BEYOND_WORDS = {REPRODUCED: "holds", DIFFERS: "does not hold", SHOWN: "shown", MISSING: "missing"}


@dataclass(frozen=True)
class PaperFigure:
    """A figure of the paper: number, caption, where it is described, the description (quoted), ours."""

    number: int
    caption: str
    location: str
    description: str
    ours: str = ""


@dataclass(frozen=True)
class ReportInputs:
    """Where the report reads from and writes to, relative to ``root``."""

    root: Path = Path(".")
    claims: str = "paper/claims.toml"
    figures_toml: str = "paper/figures.toml"
    report_toml: str = "paper/report.toml"
    values: str = "results/values"
    tables: str = "results/tables"
    figures: str = "results/figures"
    scenes: str = "scenes"
    reference: str = "results/reference"
    lock: str = "requirements.lock"
    runtime: str = "results/runtime.json"
    out: str = "paper/REPORT.md"

    def path(self, rel: str) -> Path:
        return Path(self.root) / rel



def _claim_bullets(js: list, values: dict) -> str:
    """A bullet per judgement: the claim's id (linked to its row), section, location and one-line reason."""
    return "\n".join(f"- [`{j.claim.id}`](#{_anchor('claim', j.claim.id)}) ({md_cell(j.claim.section)}, "
                     f"{md_cell(j.claim.location)}): {one_line_reason(j, values)}." for j in js) + "\n"

def fmt_value(x: Any) -> str:
    """Fixed, compact text of a value: 6 significant digits, lists in brackets, bools lower-case."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            return str(x)
        if x == int(x) and abs(x) < 1e15:
            return f"{int(x)}" if abs(x) >= 1e-4 or x == 0 else f"{x:.6g}"
        return f"{x:.6g}"
    if isinstance(x, list):
        return "[" + ", ".join(fmt_value(v) for v in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{k}: {fmt_value(v)}" for k, v in sorted(x.items())) + "}"
    return str(x)


def md_cell(s: str) -> str:
    """Text safe inside a Markdown table cell."""
    return str(s).replace("\\", "\\\\").replace("|", "\\|").replace("\r", " ").replace("\n", " ").strip()


def _para(s: str) -> str:
    return " ".join(str(s).split())


# ------------------------------------------------------------------------------------------------ inputs
def load_paper_figures(path: str | Path) -> tuple[list[PaperFigure], dict[str, str]]:
    """Read ``paper/figures.toml``: the paper's figures (``[[figure]]``) and the captions of the studies' figures
    (``[[study_figure]]``: stem -> caption)."""
    p = Path(path)
    doc = read_toml(p, "figure list")
    out = []
    for i, d in enumerate(doc.get("figure", [])):
        try:
            out.append(PaperFigure(number=int(d["number"]), caption=str(d["caption"]), location=str(d["location"]),
                                   description=str(d["description"]).strip(), ours=str(d.get("ours", "")).strip()))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{p}: figure[{i}] lacks or mistypes {exc}") from None
    numbers = [f.number for f in out]
    if len(set(numbers)) != len(numbers):
        raise InputError(f"{p}: a figure number is listed twice")
    captions: dict[str, str] = {}
    for i, d in enumerate(doc.get("study_figure", [])):
        if not isinstance(d, dict) or not isinstance(d.get("stem"), str) or not isinstance(d.get("caption"), str):
            raise InputError(f"{p}: study_figure[{i}] needs a 'stem' and a 'caption'")
        if d["stem"] in captions:
            raise InputError(f"{p}: study_figure {d['stem']!r} is listed twice")
        captions[d["stem"]] = _para(d["caption"])
    return sorted(out, key=lambda f: f.number), captions


def load_report_text(path: str | Path) -> dict:
    """``paper/report.toml``: title, original, summary, scope, headlines, departures (all optional but title)."""
    p = Path(path)
    if not p.exists():
        return {"title": "Reproduction report", "original": "", "summary": "", "scope": "", "headlines": [], "departures": []}
    doc = read_toml(p, "report text")
    for key in ("headlines", "departures"):
        if not isinstance(doc.get(key, []), list) or not all(isinstance(x, str) for x in doc.get(key, [])):
            raise InputError(f"{p}: {key} must be a list of strings")
    return {"title": str(doc.get("title", "Reproduction report")), "original": str(doc.get("original", "")),
            "summary": _para(doc.get("summary", "")), "scope": _para(doc.get("scope", "")),
            "headlines": [_para(x) for x in doc.get("headlines", [])], "departures": [_para(x) for x in doc.get("departures", [])]}


def figure_stems(figure_dir: Path, number: int | None = None) -> list[str]:
    """Sorted stems of ``figure_dir/*.png``; with ``number``, those named ``fig<number>`` + non-digit."""
    stems = sorted(p.stem for p in Path(figure_dir).glob("*.png"))
    if number is None:
        return stems
    pat = re.compile(rf"^fig{number}(?![0-9])")
    return [s for s in stems if pat.match(s)]


def _seed_items(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    if isinstance(obj, dict):
        for k in sorted(obj):
            key = f"{prefix}.{k}" if prefix else str(k)
            if str(k).lower().endswith(("seed", "seeds", "seed0")):
                out.append((key, obj[k]))
            else:
                out.extend(_seed_items(obj[k], key))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.extend(_seed_items(v, f"{prefix}[{i}]"))
    return out


def collect_seeds(inp: ReportInputs, values: dict[str, Any] | None = None) -> list[tuple[str, str, str]]:
    """(file, key, value) of every seed in the scene specs, the CI reference files, the values (ids ending in
    ``seed``, ``seeds`` or ``seed0``) and the ``seed`` columns of the tables (distinct values), sorted."""
    rows = []
    for p in sorted(inp.path(inp.scenes).glob("*.toml")):
        try:
            doc = tomllib.loads(p.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError:
            rows.append((f"{inp.scenes}/{p.name}", "(unreadable TOML)", "—"))
            continue
        rows += [(f"{inp.scenes}/{p.name}", k, json.dumps(v, sort_keys=True)) for k, v in _seed_items(doc)]
    for p in sorted(inp.path(inp.reference).glob("*.json")):
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            rows.append((f"{inp.reference}/{p.name}", "(unreadable JSON)", "—"))
            continue
        rows += [(f"{inp.reference}/{p.name}", k, json.dumps(v, sort_keys=True)) for k, v in _seed_items(doc)]
    for key in sorted(values or {}):
        area, vid = key.split(":", 1)
        if vid.lower().endswith(("seed", "seeds", "seed0")):
            v = values[key]
            val = v.get("value") if isinstance(v, dict) else v
            rows.append((f"{inp.values}/{area}.json", vid, json.dumps(val, sort_keys=True)))
    for p in sorted(inp.path(inp.tables).glob("*.csv")):
        head, body = _read_csv(p)
        if "seed" in head:
            j = head.index("seed")
            seen = sorted({r[j] for r in body if j < len(r) and r[j] != ""}, key=lambda s: (len(s), s))
            if seen:
                shown = ", ".join(seen[:4]) + (f", ... ({len(seen)} distinct)" if len(seen) > 4 else "")
                rows.append((f"{inp.tables}/{p.name}", "seed column", shown))
    return rows


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return (rows[0], rows[1:]) if rows else ([], [])


def read_lock(path: Path) -> tuple[str, list[tuple[str, str]]]:
    """(python version the lock is for, [(package, version)]) of ``requirements.lock`` (empty when absent)."""
    if not path.exists():
        return "", []
    text = path.read_text(encoding="utf-8")
    py = re.search(r"Python (\d+\.\d+)", text)
    pkgs = sorted({(m.group(1).lower(), m.group(2)) for m in re.finditer(r"^([A-Za-z0-9_.\-]+)==([^\s\\;]+)", text, re.M)})
    return (py.group(1) if py else ""), pkgs


# ------------------------------------------------------------------------------------------------ tables
def _fmt_csv_cell(s: str) -> str:
    try:
        x = float(s)
    except ValueError:
        return md_cell(s)
    if re.fullmatch(r"[+-]?\d+", s.strip()):
        return s.strip()
    return f"{x:.5g}" if math.isfinite(x) else s.strip()


def parse_evidence(ev: str) -> tuple[str, list[tuple[str, str]]]:
    """``"results/tables/t.csv?col=v&c2=w"`` -> (path, [(col, v), (c2, w)])."""
    path, _, q = ev.partition("?")
    return path, [tuple(kv.split("=", 1)) for kv in q.split("&")] if q else []


def _cell_eq(cell: str, want: str) -> bool:
    if cell == want:
        return True
    try:
        return float(cell) == float(want)
    except ValueError:
        return False


def select_rows(head: list[str], body: list[list[str]], filters: list[tuple[str, str]]) -> list[int]:
    """Indices of the rows matching every ``(column, value)`` (numbers compared as numbers); unknown column: none."""
    idx = []
    for i, r in enumerate(body):
        ok = True
        for col, want in filters:
            if col not in head:
                return []
            j = head.index(col)
            ok &= j < len(r) and _cell_eq(r[j], want)
        if ok:
            idx.append(i)
    return idx


def rows_markdown(head: list[str], body: list[list[str]], rows: list[int], max_cols: int = MAX_TABLE_COLS) -> str:
    cols = min(len(head), max_cols)
    lines = ["| " + " | ".join(md_cell(h) for h in head[:cols]) + " |", "|" + "---|" * cols]
    for i in rows:
        r = (body[i] + [""] * cols)[:cols]
        lines.append("| " + " | ".join(_fmt_csv_cell(c) for c in r) + " |")
    return "\n".join(lines) + "\n"


def table_markdown(path: Path, max_rows: int = MAX_WHOLE_ROWS, max_cols: int = MAX_TABLE_COLS) -> tuple[str, int, int]:
    """A CSV file as a Markdown table (first ``max_rows`` rows, ``max_cols`` columns): (text, rows, cols)."""
    head, body = _read_csv(path)
    if not head:
        return "_(empty table)_\n", 0, 0
    return rows_markdown(head, body, list(range(min(len(body), max_rows))), max_cols), len(body), len(head)


def _rel(target: Path | str, inp: ReportInputs) -> str:
    """Link from the report's folder to ``target`` (relative to root), POSIX style."""
    out_dir = Path(inp.out).parent
    return Path(os.path.relpath(Path(target), out_dir)).as_posix()


def _anchor(kind: str, name: str) -> str:
    return f"{kind}-" + re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")


# ------------------------------------------------------------------------------------------------ claims
def _location(j: Judgement) -> str:
    c = j.claim
    loc = c.location
    if c.equation:
        loc += f", eq. ({c.equation})"
    return loc


def _verdict_text(j: Judgement) -> str:
    v = BEYOND_WORDS.get(j.verdict, j.verdict) if j.claim.kind == "beyond" else j.verdict
    return f"**{v}**" if j.verdict in (DIFFERS, MISSING, INCONCLUSIVE) else v


def _evidence_links(j: Judgement, inp: ReportInputs) -> str:
    out = []
    for ev in j.claim.evidence:
        path, filters = parse_evidence(ev)
        name = Path(path).name
        link = f"[{name}]({_rel(path, inp)})"
        if path.startswith(inp.tables) and path.endswith(".csv"):
            link += f" ([rows](#{_anchor('table', Path(path).stem)}))" if filters else ""
            if filters:
                link += " " + ", ".join(f"{k}={v}" for k, v in filters)
        out.append(link)
    return "; ".join(out) if out else "—"


def _tolerance_amount(j: Judgement, short: bool = False) -> str:
    """The bound and amount of a claim's tolerance, e.g. "≤ paper ±10 %" (a claim with a tolerance)."""
    c = j.claim
    ref = "baseline" if c.baseline else "paper"
    cmp = c.compare if isinstance(c.compare, str) else ("per element: " + ", ".join(c.compare))
    bound = {"at_most": f"≤ {ref}", "at_least": f"≥ {ref}"}.get(cmp, cmp if cmp.startswith("per") else (ref if c.baseline else ""))
    amount = c.tolerance.describe(short=short)
    if bound:
        amount = bound if amount == "exact" else f"{bound} {amount}"
    return amount


def _no_tolerance_cell(j: Judgement) -> str | None:
    """The cell of a claim without a tolerance to describe ("—" or "exact"), else None."""
    c = j.claim
    if c.fixed:
        return "—"
    if c.tolerance is None:
        return "exact" if c.source and c.kind != "beyond" else "—"
    return None


def _tolerance_text(j: Judgement) -> str:
    cell = _no_tolerance_cell(j)
    return cell if cell is not None else f"{_tolerance_amount(j)}: {j.claim.tolerance.reason}"


def _quote(c) -> str:
    q = f"“{c.text}”"
    if c.also:
        q += " — *also:* " + "; ".join(c.also)
    if c.reading:
        q += f" — *read as: {c.reading}*"
    return q


def _short(text: str, n: int = SHORT_QUOTE) -> str:
    """``text`` cut at a word boundary to at most ``n`` characters (an ellipsis marks the cut)."""
    t = _para(text)
    if len(t) <= n:
        return t
    cut = t[: n - 1].rsplit(" ", 1)[0].rstrip(" ,;:.")
    return cut + "…"


def _tolerance_cell(j: Judgement) -> str:
    """The tolerance in a few words: bound, amount and basis (the reason is in the claim's details)."""
    cell = _no_tolerance_cell(j)
    return cell if cell is not None else f"{_tolerance_amount(j, short=True)} ({j.claim.tolerance.basis})"


def _margin_cell(j: Judgement, values: dict[str, Any]) -> str:
    m = worst_margin(j.claim, values) if j.verdict in PASSING + (DIFFERS,) else None
    if m is None:
        return "—"
    n = len(margins(j.claim, values))
    return m.text() + (f" (el. {m.element})" if n > 1 else "")


def claim_rows(js: list[Judgement], inp: ReportInputs, beyond: bool = False,
               values: dict[str, Any] | None = None) -> list[str]:
    """The short table of a section's claims: id (anchor), the paper's words (cut), the paper's value (or our
    threshold), the reproduced value, the tolerance and its basis, the margin, the verdict. Everything long is in
    :func:`claim_details`."""
    values = values or {}
    head = (("| id | what we add | " if beyond else "| id | the paper says | ") + ("threshold" if beyond else "paper") +
            " | reproduced | tolerance (basis) | margin | verdict |")
    out = [head, "|---|---|---|---|---|---|---|"]
    for j in js:
        c = j.claim
        unit = f" {c.unit}" if c.unit else ""
        paper = fmt_value(c.paper) + unit
        rep = (fmt_value(j.reproduced) + unit) if j.reproduced is not None else "—"
        cells = (f'<a id="{_anchor("claim", c.id)}"></a>[`{c.id}`](#{_anchor("details", c.id)})',
                 _short(c.text), paper, rep, _tolerance_cell(j), _margin_cell(j, values), _verdict_text(j))
        out.append("| " + " | ".join(md_cell(x) for x in cells) + " |")
    return out


def claim_details(js: list[Judgement], inp: ReportInputs, values: dict[str, Any] | None = None) -> list[str]:
    """One collapsed block per claim: where the paper says it, the full quote, our reading, the sources, the
    tolerance with its reason and basis, every element's margin, why it survives a plausible defect (``power``),
    the evidence and the verdict's note."""
    values = values or {}
    out = []
    for j in js:
        c = j.claim
        items = [f"**Where:** {_location(j)}", (f"**Our addition:** {_para(c.text)}" if c.kind == "beyond"
                                                 else f"**The paper:** “{_para(c.text)}”")]
        if c.also:
            items.append("**Also:** " + "; ".join(_para(a) for a in c.also))
        if c.reading:
            items.append(f"**Read as:** {_para(c.reading)}")
        if c.source:
            items.append("**Reproduced by:** " + ", ".join(f"`{s}`" for s in c.source)
                         + (" against the baseline " + ", ".join(f"`{s}`" for s in c.baseline) if c.baseline else ""))
        if c.tolerance is not None and not c.fixed:
            items.append(f"**Tolerance:** {_tolerance_text(j)} (basis: {c.tolerance.basis})")
        ms = margins(c, values) if j.verdict in PASSING + (DIFFERS,) else []
        if len(ms) > 1:
            items.append("**Margins:** " + ", ".join(f"element {m.element}: {m.text()}" for m in ms))
        if c.power:
            items.append(f"**Survives a 10 % defect:** {_para(c.power)}")
        if c.why:
            items.append(f"**Why:** {_para(fill(c.why, values))}")
        items.append(f"**Evidence:** {_evidence_links(j, inp)}")
        if j.note:
            items.append(f"**Note:** {_para(j.note)}")
        out.append(f'<details id="{_anchor("details", c.id)}"><summary><code>{c.id}</code> — '
                   f"{html.escape(BEYOND_WORDS.get(j.verdict, j.verdict) if c.kind == 'beyond' else j.verdict)}: "
                   f"{html.escape(_short(c.location, 120))}</summary>\n")
        out.append("\n".join(f"- {x}" for x in items) + "\n")
        out.append("</details>\n")
    return out


def claims_markdown(judgements: list[Judgement], inp: ReportInputs = ReportInputs(),
                    values: dict[str, Any] | None = None) -> str:
    """The claims tables, one per paper section, in the claims file's (the paper's) order, each followed by its
    claims' details."""
    sections: dict[str, list[Judgement]] = {}
    for j in judgements:
        sections.setdefault(j.claim.section, []).append(j)
    out = []
    for sec, js in sections.items():
        out.append(f"### {sec}\n")
        out += claim_rows(js, inp, values=values)
        out.append("")
        out += claim_details(js, inp, values)
    return "\n".join(out)


def section_summary_markdown(judgements: list[Judgement]) -> str:
    """Verdict counts per paper section, in the claims file's order."""
    sections: dict[str, Counter] = {}
    for j in judgements:
        sections.setdefault(j.claim.section, Counter())[j.verdict] += 1
    head = "| section | " + " | ".join(VERDICTS) + " | total |\n|---|" + "---|" * (len(VERDICTS) + 1)
    rows = [f"| {md_cell(sec)} | " + " | ".join(str(c.get(v, 0)) for v in VERDICTS) + f" | {sum(c.values())} |"
            for sec, c in sections.items()]
    return head + "\n" + "\n".join(rows) + "\n"


# ------------------------------------------------------------------------------------------------ figures
def panel_name(number: int, stem: str) -> str:
    """The paper's name of one of our figure files: ``fig7a_trajectory`` -> "Fig. 7(a)", ``fig6_scenes`` -> "Fig. 6"."""
    m = re.match(rf"^fig{number}([a-z])(?![a-z])", stem)
    return f"Fig. {number}({m.group(1)})" if m else f"Fig. {number}"


def figures_markdown(inp: ReportInputs, figures: list[PaperFigure]) -> tuple[str, set[str]]:
    """One section per paper figure: ours (image links) beside the paper's caption and description."""
    fig_dir = inp.path(inp.figures)
    used: set[str] = set()
    out = []
    for f in figures:
        stems = figure_stems(fig_dir, f.number)
        used.update(stems)
        out.append(f"### Fig. {f.number}. {f.caption}\n")
        quote = (f"<b>Paper, Fig. {f.number}:</b> “{html.escape(f.caption)}”<br><br>"
                 f"<b>{html.escape(f.location)}:</b> “{html.escape(f.description)}”")
        if f.ours:
            quote += f"<br><br><b>Ours:</b> {html.escape(f.ours)}"
        if stems:
            imgs = "<br>".join(
                f'<img src="{_rel(Path(inp.figures) / (s + ".png"), inp)}" width="440" alt="{s}"><br>'
                f'<sub><b>{panel_name(f.number, s)}</b> <code>{inp.figures}/{s}.png</code> '
                f'(<a href="{_rel(Path(inp.figures) / (s + ".pdf"), inp)}">pdf</a>)</sub>'
                for s in stems)
        else:
            imgs = f"<b>missing</b>: no <code>{inp.figures}/fig{f.number}*.png</code> was produced"
        out.append("<table><tr>")
        out.append(f'<td width="50%">{imgs}</td>')
        out.append(f'<td width="50%">{quote}</td>')
        out.append("</tr></table>\n")
    return "\n".join(out), used


def other_figures_markdown(inp: ReportInputs, used: set[str], captions: dict[str, str]) -> str:
    stems = [s for s in figure_stems(inp.path(inp.figures)) if s not in used]
    if not stems:
        return "_(none)_\n"
    out = []
    for s in stems:
        cap = captions.get(s, "**no caption** (add a [[study_figure]] to paper/figures.toml)")
        out.append(f"#### {s}\n")
        out.append(f'<img src="{_rel(Path(inp.figures) / (s + ".png"), inp)}" width="520" alt="{s}">\n')
        out.append(f"*Figure {s}.* {cap}\n")
    return "\n".join(out)


def tables_markdown(inp: ReportInputs, judgements: list[Judgement]) -> str:
    """For every table a claim names: the rows the claims use (their evidence filters), or the whole table when it
    is small and named without a filter; larger tables named without a filter are linked with their size."""
    wanted: dict[str, dict] = {}
    for j in judgements:
        for ev in j.claim.evidence:
            path, filters = parse_evidence(ev)
            if not (path.startswith(inp.tables + "/") and path.endswith(".csv")):
                continue
            w = wanted.setdefault(path, {"filters": [], "whole": False, "claims": []})
            if filters:
                w["filters"].append(filters)
            else:
                w["whole"] = True
            if j.claim.id not in w["claims"]:
                w["claims"].append(j.claim.id)
    if not wanted:
        return "_(no claim names a table)_\n"
    out = []
    for path in sorted(wanted):
        w = wanted[path]
        p = inp.path(path)
        stem = Path(path).stem
        out.append(f'<a id="{_anchor("table", stem)}"></a>\n\n### {stem}\n')
        cited = ", ".join(f"[`{c}`](#{_anchor('claim', c)})" for c in w["claims"])
        if not p.exists():
            out.append(f"**missing**: `{path}` was not produced (claims {cited}).\n")
            continue
        head, body = _read_csv(p)
        rows: list[int] = []
        for f in w["filters"]:
            rows += [i for i in select_rows(head, body, f) if i not in rows]
        rows.sort()
        whole = w["whole"] and len(body) <= MAX_WHOLE_ROWS
        if whole:
            rows = list(range(len(body)))
        extra = f", first {MAX_TABLE_COLS} of {len(head)} columns" if len(head) > MAX_TABLE_COLS else ""
        what = ("all rows" if whole else f"the {len(rows)} rows the claims use") if rows else "no rows shown"
        out.append(f"[`{path}`]({_rel(path, inp)}): {len(body)} rows, {what}{extra}; used by {cited}.\n")
        if rows:
            out.append(rows_markdown(head, body, rows))
        else:
            out.append("Columns: " + ", ".join(f"`{h}`" for h in head) + ".\n")
    return "\n".join(out)


# ------------------------------------------------------------------------------------------------ first page
def environment_markdown(inp: ReportInputs) -> str:
    py, pkgs = read_lock(inp.path(inp.lock))
    out = [f"Produced by `study` {study.__version__} (the package's version, as `study --version` prints it; "
           f"[`CHANGELOG.md`]({_rel('CHANGELOG.md', inp)}) lists what changed)."]
    if pkgs:
        out.append(f"The environment is pinned by [`{inp.lock}`]({_rel(inp.lock, inp)}) (exact versions and sha256 hashes "
                   f"of every distribution; `make reproduce` and `make test` install it with `pip --require-hashes`, "
                   f"`make lock` regenerates it from `pyproject.toml`): Python {py or '(not stated)'}, "
                   + ", ".join(f"{n} {v}" for n, v in pkgs) + ".")
    else:
        out.append(f"**No lock file** (`{inp.lock}`): the package versions are not pinned.")
    rt = inp.path(inp.runtime)
    if rt.exists():
        try:
            r = json.loads(rt.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            r = {}
        m = r.get("machine", {})
        bits = []
        if m:
            bits.append(", ".join(f"{k}: {v}" for k, v in sorted(m.items())))
        if "reproduce_seconds" in r:
            bits.append(f"a full `make reproduce` with every table and figure removed took {int(r['reproduce_seconds'])} s"
                        + (f" (measured {r['date']}" + (f", Python {r['python']})" if r.get("python") else ")")
                           if r.get("date") else ""))
        num = r.get("numerics", {})
        if num:
            bits.append("numerics: " + ", ".join(
                f"{k}: {' '.join(v) if isinstance(v, list) else v}" for k, v in sorted(num.items())))
        out.append("Machine and run time (recorded by `make runtime`, the only target that writes "
                   f"[`{inp.runtime}`]({_rel(inp.runtime, inp)})): " + "; ".join(bits) + ".")
    else:
        out.append(f"Machine and run time: not recorded (`make runtime` times a full reproduce and writes `{inp.runtime}`).")
    out.append(REPRODUCIBLE)
    out.append("The renderer needs Debian's Mesa (`libegl1 libegl-mesa0 libgl1-mesa-dri`; `make` checks them); the "
               "system packages are not pinned.")
    return "\n\n".join(out) + "\n"


REPRODUCIBLE = (
    "**What reproduces where.** A rerun on the same machine with the same library build regenerates every table, "
    "figure and this report byte for byte. On another CPU or BLAS the libraries choose other code paths (SIMD "
    "width, fused multiply-add, the BLAS kernel, OpenCV's and Mesa's dispatched code), and the numbers move at the "
    "rounding level (about 1e-10 relative); a quantity that passes a threshold (a control loop's stop rule) can "
    "move further. `make reproduce` ends with `make verify`, which compares every regenerated number with the "
    "committed one within the tolerance of its kind (`results/verify.toml`, each with its reason), the figures by "
    "their pixels, and judges every verdict again: its summary line says whether the reproduction held.")

RERUN = """```bash
make reproduce   # set up (pinned venv, system libraries), then regenerate every table, figure and this report
make test        # set up, then run the test suite (the verdict tests included)
make verify      # did it reproduce here? every regenerated number and verdict against the committed ones
```

Results are file targets: a second `make reproduce` reruns only what changed. `make report` rebuilds this file alone
from the cached results; with the same inputs it is byte-identical.
"""


def build_report(inp: ReportInputs = ReportInputs()) -> str:
    """The report's Markdown text (deterministic function of the input files' contents)."""
    claims = load_claims(inp.path(inp.claims))
    values = read_values(inp.path(inp.values)) if inp.path(inp.values).is_dir() else {}
    judgements = judge_all(claims, values)
    figures, captions = load_paper_figures(inp.path(inp.figures_toml))
    text = load_report_text(inp.path(inp.report_toml))
    paper_js = [j for j in judgements if j.claim.kind != "beyond"]
    beyond_js = [j for j in judgements if j.claim.kind == "beyond"]
    counts = Counter(j.verdict for j in paper_js)
    parts = [f"# {text['title']}\n"]
    if text["original"]:
        parts.append(f"**Reproduction of:** {text['original']}.\n")
    parts.append("*A reproduction report in the form of ReScience C, generated by `scripts/report.py` from "
                 "`paper/claims.toml`, `paper/report.toml`, `paper/figures.toml` and the results under `results/`; "
                 "do not edit by hand.*\n")
    if text["summary"]:
        parts.append(f"**Summary.** {fill(text['summary'], values)}\n")
    also = sum(1 for j in paper_js if j.claim.also)
    scope = (f"**Scope.** {text['scope']} " if text["scope"] else "**Scope.** ") + (
        f"In numbers: {len(paper_js)} statements of the paper, {also} of them repeated elsewhere in it, and "
        f"{len(beyond_js)} additions of ours in a separate section.")
    parts.append(scope + "\n")
    parts.append("## Verdicts\n")
    parts.append("**reproduced** / **differs**: a number or behaviour the paper prints, computed by the "
                 "reproduction in a way that could have come out otherwise, under noise (over seeded runs) or at its "
                 "printed digits, within / outside the stated tolerance of the paper's; **verified**: an exact, "
                 "noise-free property of the paper's derivation (an equation or view count found by a numerical rank, "
                 "an exact recovery, an identity of the printed equations) computed from data, which fails only if the "
                 "printed equations or our reading of them are wrong (one that fails is a *differs*, or an *erratum* "
                 "where the printed equation is shown wrong: the printed (41), claim v_eq41_printed); **inconclusive**: a one-sided test (sign or binomial, 5 %) that neither supports the claim nor rejects it (the "
                 "value lies between the test's critical value and the opposite test's); **setting**: a parameter or rule the paper sets "
                 "and the reproduction uses (the paper's calibrated intrinsics are our cameras' planted truth); "
                 "**by construction**: holds whatever the paper's equations say (definition or arithmetic); "
                 "**erratum/departure**: a printed equation or range that cannot be right, or a rule of the paper we "
                 "replace, with what we use instead (not counted as a difference); **missing**: no reproduced value; "
                 "**not reproducible in simulation**: about the authors' hardware or judgement. One sentence of the "
                 "paper is one claim, however many numbers it prints (a list claim fails when any element does). Every tolerance names its basis: the paper's printed "
                 "digits, k standard deviations of a measured spread (sd), a binomial error or test for a fraction, "
                 "a stated statistical test, an exact count, zero up to rounding (exact), or our own threshold (its "
                 "reason says where the number comes from). The *margin* column says how far inside (+) or outside "
                 "(−) its tolerance a value lies, in tolerances (tol), or for a bare bound as a fraction of the "
                 "reference; for a list, the element closest to failing. Every *reproduced*, *verified* or *setting* value is moved just "
                 "outside its tolerance by `tests/output/test_claims_flip.py`, which asserts the verdict flips, and "
                 "by a plausible defect (10 % of the value, 3 of its standard deviations, or one count) by "
                 "`tests/output/test_claims_power.py`, which asserts it flips unless the claim's details say why "
                 "not. Each claim's id links to its details: the full quote, our reading, the tolerance's reason, "
                 "the evidence and the note.\n")
    parts.append("| verdict | statements |\n|---|---|")
    parts.append("\n".join(f"| {v} | {counts.get(v, 0)} |" for v in VERDICTS))
    parts.append(f"| **total** | **{len(paper_js)}** |\n")
    bc = Counter(j.verdict for j in beyond_js)
    parts.append(f"Beyond the paper (not counted above): {len(beyond_js)} additions of ours; {bc.get(REPRODUCED, 0)} meet "
                 f"our threshold, {bc.get(DIFFERS, 0)} {'does' if bc.get(DIFFERS, 0) == 1 else 'do'} not, {bc.get(SHOWN, 0)} shown without one"
                 + (f", {bc.get(MISSING, 0)} missing" if bc.get(MISSING) else "") + ".\n")
    diffs = [j for j in paper_js if j.verdict == DIFFERS]
    parts.append(f"### Every difference ({len(diffs)})\n")
    if diffs:
        parts.append(_claim_bullets(diffs, values))
    else:
        parts.append("_(none)_\n")
    unsure = [j for j in paper_js if j.verdict == INCONCLUSIVE]
    if unsure:
        parts.append(f"### Inconclusive ({len(unsure)}: a one-sided test that neither supports nor rejects)\n")
        parts.append(_claim_bullets(unsure, values))
    errata = [j for j in paper_js if j.verdict == ERRATUM]
    if errata:
        parts.append(f"### Errata and departures ({len(errata)}, not counted as differences)\n")
        parts.append(_claim_bullets(errata, values))
    missing = [j for j in judgements if j.verdict == MISSING]
    if missing:
        parts.append("**Missing values:** " + ", ".join(f"`{j.claim.id}`" for j in missing) + ".\n")
    if text["headlines"]:
        parts.append("## Headline results\n")
        parts.append("\n".join(f"- {fill(h, values)}" for h in text["headlines"]) + "\n")
    if text["departures"]:
        parts.append("## Departures from the paper\n")
        parts.append("\n".join(f"- {d}" for d in text["departures"]) + "\n")
    parts.append("## How to rerun\n")
    parts.append(RERUN)
    parts.append("## Environment\n")
    parts.append(environment_markdown(inp))
    parts.append("## Verdicts per section\n")
    parts.append(section_summary_markdown(paper_js))
    parts.append("## Claims\n")
    parts.append(claims_markdown(paper_js, inp, values))
    parts.append("## Beyond the paper\n")
    parts.append("Our own additions: refined estimates, bounds, rendered end-to-end chains, real photographs, OpenCV as "
                 "a peer and calibrated error bars, each judged against a threshold of ours (the *threshold* column) "
                 "and not counted with the paper's statements. None of them is a statement of the paper: where one "
                 "touches a sentence of the paper, that sentence is judged once, in the ledger above, and the "
                 "addition's reading names it.\n")
    parts += claim_rows(beyond_js, inp, beyond=True, values=values) if beyond_js else ["_(none)_"]
    parts.append("")
    parts += claim_details(beyond_js, inp, values)
    parts.append("## Figures of the paper\n")
    parts.append("Each of the paper's figures beside ours. The paper's figures themselves are not reproduced "
                 "here (the OCR'd text has none); the quotes are the paper's caption and its description.\n")
    figs_md, used = figures_markdown(inp, figures)
    parts.append(figs_md)
    parts.append("## Further figures of the studies\n")
    parts.append(other_figures_markdown(inp, used, captions))
    parts.append("## Tables behind the claims\n")
    parts.append(tables_markdown(inp, judgements))
    parts.append("## Seeds\n")
    seeds = collect_seeds(inp, values)
    if seeds:
        parts.append("Every random draw of the studies comes from one of these seeds (scene specs, CI reference runs, "
                     "the studies' own recorded seeds and the tables' seed columns).\n")
        parts.append("| file | key | seed |\n|---|---|---|")
        parts.append("\n".join(f"| `{a}` | `{md_cell(b)}` | {md_cell(c)} |" for a, b, c in seeds) + "\n")
    else:
        parts.append("_(no seeds found)_\n")
    cited = {s for j in judgements for s in j.claim.source + j.claim.baseline + j.claim.context}
    cited |= {s for j in judgements if j.claim.tolerance is not None
              for s in (j.claim.tolerance.sd if isinstance(j.claim.tolerance.sd, tuple) else (j.claim.tolerance.sd,)) if s}
    unclaimed = sorted(k for k in values if k not in cited)
    parts.append("## Reproduced values not tied to a claim\n")
    if unclaimed:
        parts.append("| value | reproduced | note |\n|---|---|---|")
        for k in unclaimed:
            v = values[k]
            val, note = (v.get("value"), v.get("note", "")) if isinstance(v, dict) else (v, "")
            parts.append(f"| `{k}` | {md_cell(fmt_value(val))} | {md_cell(note or '')} |")
        parts.append("")
    else:
        parts.append("_(none)_\n")
    body = "\n".join(parts).rstrip() + "\n"
    head, sep, rest = body.partition("\n## ")
    return head + "\n" + toc_markdown(body) + sep + rest if sep else body


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    h = re.sub(r"<[^>]+>", "", heading).strip().lower()
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def toc_markdown(text: str) -> str:
    """A table of contents of ``text``: every ``##`` heading, and the ``###`` headings of the verdicts and of the
    claims (the paper's sections), linked by GitHub's heading anchors (repeated headings numbered as GitHub does)."""
    seen: Counter = Counter()
    out, h2, fence = [], "", False
    for line in text.splitlines():
        if line.startswith("```"):
            fence = not fence
        if fence or not line.startswith(("## ", "### ")):
            continue
        level = 2 if line.startswith("## ") else 3
        title = line[level + 1:].strip()
        slug = _slug(title)
        anchor = slug if not seen[slug] else f"{slug}-{seen[slug]}"
        seen[slug] += 1
        if level == 2:
            h2 = title
            out.append(f"- [{title}](#{anchor})")
        elif h2 in ("Verdicts", "Claims"):
            out.append(f"  - [{title}](#{anchor})")
    return "**Contents**\n\n" + "\n".join(out) + "\n"


def write_report(inp: ReportInputs = ReportInputs()) -> Path:
    """Build the report and write it atomically to ``inp.out``; returns the path."""
    return write_text(inp.path(inp.out), build_report(inp))


__all__ = ["ReportInputs", "PaperFigure", "build_report", "write_report", "fmt_value", "md_cell", "claims_markdown",
           "section_summary_markdown", "tables_markdown", "collect_seeds", "read_lock", "load_paper_figures",
           "load_report_text", "select_rows", "parse_evidence", "BY_CONSTRUCTION", "NOT_REPRODUCIBLE", "SETTING"]
