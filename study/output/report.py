"""``paper/REPORT.md``: the paper's claims against the reproduced values, its figures beside ours, our tables.

Inputs, all relative to the repository root (so the report holds no absolute path): ``paper/claims.toml``
(:mod:`study.output.claims`), ``paper/figures.toml`` (the paper's caption and description of each figure),
``results/values/*.json`` (:mod:`study.output.values`), ``results/tables/*.csv``, ``results/figures/*.png``,
``scenes/*.toml`` and ``results/reference/*.json`` (for the seeds). The output depends only on their
contents: no timestamp, no host name, files in sorted order, numbers in a fixed format.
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

from study.output.claims import DIFFERS, MISSING, VERDICTS, Judgement, judge_all, load_claims
from study.errors import InputError
from study.io import read_toml, write_text
from study.output.values import read_values

MAX_TABLE_ROWS = 20
MAX_TABLE_COLS = 14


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
    values: str = "results/values"
    tables: str = "results/tables"
    figures: str = "results/figures"
    scenes: str = "scenes"
    reference: str = "results/reference"
    out: str = "paper/REPORT.md"

    def path(self, rel: str) -> Path:
        return Path(self.root) / rel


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


def load_paper_figures(path: str | Path) -> list[PaperFigure]:
    """Read ``paper/figures.toml`` (``[[figure]]`` tables with number, caption, location, description)."""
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
    return sorted(out, key=lambda f: f.number)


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
            if str(k).lower().endswith(("seed", "seeds")):
                out.append((key, obj[k]))
            else:
                out.extend(_seed_items(obj[k], key))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.extend(_seed_items(v, f"{prefix}[{i}]"))
    return out


def collect_seeds(inp: ReportInputs) -> list[tuple[str, str, str]]:
    """(file, key, value) of every seed in the scene specs and the CI reference files, sorted."""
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
    return rows


def _fmt_csv_cell(s: str) -> str:
    try:
        x = float(s)
    except ValueError:
        return md_cell(s)
    if re.fullmatch(r"[+-]?\d+", s.strip()):
        return s.strip()
    return f"{x:.5g}" if math.isfinite(x) else s.strip()


def table_markdown(path: Path, max_rows: int = MAX_TABLE_ROWS, max_cols: int = MAX_TABLE_COLS) -> tuple[str, int, int]:
    """A CSV file as a Markdown table (first ``max_rows`` rows, ``max_cols`` columns): (text, rows, cols)."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        return "_(empty table)_\n", 0, 0
    head, body = rows[0], rows[1:]
    ncol = len(head)
    cols = min(ncol, max_cols)
    lines = ["| " + " | ".join(md_cell(h) for h in head[:cols]) + " |", "|" + "---|" * cols]
    for r in body[:max_rows]:
        r = (r + [""] * cols)[:cols]
        lines.append("| " + " | ".join(_fmt_csv_cell(c) for c in r) + " |")
    return "\n".join(lines) + "\n", len(body), ncol


def _rel(target: Path, inp: ReportInputs) -> str:
    """Link from the report's folder to ``target`` (both relative to root), POSIX style."""
    out_dir = Path(inp.out).parent
    return Path(os.path.relpath(Path(target), out_dir)).as_posix()


def _location(j: Judgement) -> str:
    c = j.claim
    loc = c.location
    if c.equation:
        loc += f", eq. ({c.equation})"
    return loc


def _verdict_text(v: str) -> str:
    return f"**{v}**" if v in (DIFFERS, MISSING) else v


def claims_markdown(judgements: list[Judgement]) -> str:
    """The claims tables, one per paper section, in the claims file's (the paper's) order."""
    sections: dict[str, list[Judgement]] = {}
    for j in judgements:
        sections.setdefault(j.claim.section, []).append(j)
    out = []
    for sec, js in sections.items():
        out.append(f"### {sec}\n")
        out.append("| id | location | the paper says | paper | reproduced | tolerance | verdict | note |")
        out.append("|---|---|---|---|---|---|---|---|")
        for j in js:
            c = j.claim
            unit = f" {c.unit}" if c.unit else ""
            paper = fmt_value(c.paper) + unit
            rep = (fmt_value(j.reproduced) + unit) if j.reproduced is not None else "—"
            if c.tolerance is not None:
                ref = "baseline" if c.baseline else "paper"
                bound = {"at_most": f"≤ {ref}", "at_least": f"≥ {ref}"}.get(c.compare, f"{ref}" if c.baseline else "")
                amount = c.tolerance.describe()
                if bound:
                    amount = bound if amount == "exact" else f"{bound} {amount}"
                tol = f"{amount}: {c.tolerance.reason}"
            else:
                tol = "exact" if c.source and c.verdict == "" else "—"
            src = f" `{c.source}`" if c.source else ""
            out.append("| " + " | ".join(md_cell(x) for x in (
                f"`{c.id}`", _location(j), f"“{c.text}”" + (f" — *read as: {c.reading}*" if c.reading else ""), paper,
                rep + src, tol, _verdict_text(j.verdict), j.note)) + " |")
        out.append("")
    return "\n".join(out)


def section_summary_markdown(judgements: list[Judgement]) -> str:
    """Verdict counts per paper section, in the claims file's order."""
    sections: dict[str, Counter] = {}
    for j in judgements:
        sections.setdefault(j.claim.section, Counter())[j.verdict] += 1
    head = "| section | " + " | ".join(VERDICTS) + " |\n|---|" + "---|" * len(VERDICTS)
    rows = [f"| {md_cell(sec)} | " + " | ".join(str(c.get(v, 0)) for v in VERDICTS) + " |" for sec, c in sections.items()]
    return head + "\n" + "\n".join(rows) + "\n"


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
                f'<sub><code>{inp.figures}/{s}.png</code> (<a href="{_rel(Path(inp.figures) / (s + ".pdf"), inp)}">pdf</a>)</sub>'
                for s in stems)
        else:
            imgs = f"<b>missing</b>: no <code>{inp.figures}/fig{f.number}*.png</code> was produced"
        out.append("<table><tr>")
        out.append(f'<td width="50%">{imgs}</td>')
        out.append(f'<td width="50%">{quote}</td>')
        out.append("</tr></table>\n")
    return "\n".join(out), used


def other_figures_markdown(inp: ReportInputs, used: set[str]) -> str:
    stems = [s for s in figure_stems(inp.path(inp.figures)) if s not in used]
    if not stems:
        return "_(none)_\n"
    out = []
    for s in stems:
        out.append(f"#### {s}\n")
        out.append(f'<img src="{_rel(Path(inp.figures) / (s + ".png"), inp)}" width="520" alt="{s}">\n')
    return "\n".join(out)


def tables_markdown(inp: ReportInputs) -> str:
    paths = sorted(inp.path(inp.tables).glob("*.csv"))
    if not paths:
        return "_(no tables were produced)_\n"
    out = []
    for p in paths:
        text, nrows, ncols = table_markdown(p)
        rel = f"{inp.tables}/{p.name}"
        shown = f"first {MAX_TABLE_ROWS} of {nrows} rows" if nrows > MAX_TABLE_ROWS else f"{nrows} rows"
        if ncols > MAX_TABLE_COLS:
            shown += f", first {MAX_TABLE_COLS} of {ncols} columns"
        out.append(f"### {p.stem}\n")
        out.append(f"[`{rel}`]({_rel(Path(rel), inp)}) ({shown}).\n")
        out.append(text)
    return "\n".join(out)


HEADER = """# Reproduction report: Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006

*New Pose-Detection Method for Self-Calibrated Cameras Based on Parallel Lines and Its Application in
Visual Control System* (doi 10.1109/TSMCB.2006.874134), reproduced in simulation.

This file is generated: `make reproduce` runs every study (results under `results/`) and then
`scripts/report.py`, which reads `paper/claims.toml` (every quantitative statement of the paper, with its
location, the paper's value, the id of the reproduced value and a tolerance with its reason),
`paper/figures.toml` (the paper's figure captions and descriptions), `results/values/*.json` (the reproduced
values each study wrote), `results/tables/*.csv` and `results/figures/*.png`. Do not edit it by hand; a
rerun with the same seeds regenerates it byte for byte.

Verdicts: **reproduced** = the reproduced value is within the stated tolerance of the paper's;
**differs** = it is not (the note says why); **missing** = no reproduced value was found (a study did not
run or did not write it); **not reproducible in simulation** = a statement about the authors' hardware or
judgement that a simulation cannot test (the note says why, and shows a related simulated value if any).
The paper's own calibrated intrinsics (Sec. VI-A) serve as the ground truth of the simulated cameras C1
and C2, so the calibration claims test whether the method recovers them.
"""


def build_report(inp: ReportInputs = ReportInputs()) -> str:
    """The report's Markdown text (deterministic function of the input files' contents)."""
    claims = load_claims(inp.path(inp.claims))
    values = read_values(inp.path(inp.values)) if inp.path(inp.values).is_dir() else {}
    judgements = judge_all(claims, values)
    figures = load_paper_figures(inp.path(inp.figures_toml))
    counts = Counter(j.verdict for j in judgements)
    parts = [HEADER]
    parts.append("## Seeds\n")
    seeds = collect_seeds(inp)
    if seeds:
        parts.append("Every random draw of the studies comes from one of these seeds (scene specs and CI "
                     "reference runs); other seeds are recorded in the tables that use them.\n")
        parts.append("| file | key | seed |\n|---|---|---|")
        parts.append("\n".join(f"| `{a}` | `{md_cell(b)}` | {md_cell(c)} |" for a, b, c in seeds) + "\n")
    else:
        parts.append("_(no seeds found)_\n")
    parts.append("## Summary\n")
    parts.append("| verdict | claims |\n|---|---|")
    parts.append("\n".join(f"| {v} | {counts.get(v, 0)} |" for v in VERDICTS))
    parts.append(f"| **total** | **{len(judgements)}** |\n")
    parts.append(section_summary_markdown(judgements))
    parts.append("## Claims\n")
    parts.append(claims_markdown(judgements))
    parts.append("## Figures of the paper\n")
    parts.append("Each of the paper's figures beside ours. The paper's figures themselves are not reproduced "
                 "here (the OCR'd text has none); the quotes are the paper's caption and its description.\n")
    figs_md, used = figures_markdown(inp, figures)
    parts.append(figs_md)
    parts.append("## Further figures of the studies\n")
    parts.append(other_figures_markdown(inp, used))
    parts.append("## Tables of the studies\n")
    parts.append(tables_markdown(inp))
    cited = {j.claim.source for j in judgements if j.claim.source}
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
    return "\n".join(parts).rstrip() + "\n"


def write_report(inp: ReportInputs = ReportInputs()) -> Path:
    """Build the report and write it atomically to ``inp.out``; returns the path."""
    return write_text(inp.path(inp.out), build_report(inp))
