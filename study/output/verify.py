"""Did the reproduction hold here? Compare the regenerated results with the committed ones (``make verify``).

A rerun on the machine and library build that committed the results gives the same bytes. On another CPU or BLAS
the floating-point operations run in another order or with other kernels (SIMD width, fused multiply-add, the
BLAS's blocking, OpenCV's and Mesa's dispatched code), and the numbers move at the rounding level; a quantity that
passes a threshold (a control loop's stop rule, a detector's acceptance) can move further. This module answers
the user's question, "did it reproduce here?", file by file:

- every tracked file under ``results/tables``, ``results/values`` and ``results/reference`` and ``paper/REPORT.md``
  is compared with its committed version (``git show REF:PATH``, default ``HEAD``);
- a number agrees when ``|new - old| <= max(abs, rel * max(|new|, |old|))`` with the tolerance of its kind, read
  from ``results/verify.toml`` (each with the reason for it): relative 1e-8 for deterministic arithmetic by
  default, the CI accuracy regression's tolerances for the control loops;
- a number printed in text (a note, the report) agrees when it moved by at most one unit of its last printed digit
  (a value that moved at the rounding level can round the other way) or by its field's tolerance (a line of the
  report: its first `code` token, e.g. the value id it prints); the text around the numbers must be equal;
- a figure is compared by its pixels (``results/figures/*.png``; its PDF twin is drawn from the same data): the
  fraction of pixels that differ by more than a few grey levels is held below a stated bound;
- every verdict of ``paper/claims.toml`` is judged on the committed values and on the new ones: a verdict that
  changed is a failure whatever the tolerances say.

:func:`verify` returns the comparison, :func:`summary_line` the one line ``make reproduce`` ends with.
"""
from __future__ import annotations

import csv
import fnmatch
import io
import json
import math
import os
import re
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import cv2
import numpy as np

from study.errors import InputError
from study.io import read_toml
from study.output.claims import judge_all, load_claims
from study.output.values import read_values

#: the result folders and files compared (benchmarks and results/runtime.json hold timings: never compared)
COMPARED = ("results/tables", "results/values", "results/reference", "results/figures", "paper/REPORT.md")
SPEC = "results/verify.toml"

SAME, WITHIN, BEYOND, MISSING, NEW = "same", "within", "beyond", "missing", "new"

#: a number in text; digits inside a name ("robust10k", "fig7a", "left01") are part of the name, not numbers
_NUMBER = re.compile(r"(?<![A-Za-z_\d.])[-+−]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


@dataclass(frozen=True)
class Tol:
    """``|new - old| <= max(abs, rel * max(|new|, |old|))``; ``reason`` says where the numbers come from."""

    rel: float
    abs: float
    reason: str

    def ok(self, old: float, new: float) -> bool:
        if math.isnan(old) or math.isnan(new):
            return math.isnan(old) and math.isnan(new)
        if math.isinf(old) or math.isinf(new):
            return old == new
        return abs(new - old) <= max(self.abs, self.rel * max(abs(old), abs(new)))


@dataclass(frozen=True)
class Rule:
    files: tuple[str, ...]
    fields: tuple[str, ...]
    tol: Tol


@dataclass(frozen=True)
class Spec:
    """The tolerances of ``results/verify.toml``: a default, then rules for files (globs) and fields (globs)."""

    default: Tol
    rules: tuple[Rule, ...] = ()
    figure_fraction: float = 1e-3
    figure_levels: int = 8
    figure_reason: str = ""
    figure_files: tuple[tuple[str, float, str], ...] = ()  # (path glob, fraction, reason) overrides

    def fraction(self, path: str) -> float:
        """The largest fraction of differing pixels figure ``path`` may have (the last matching override wins)."""
        found = self.figure_fraction
        for glob, frac, _ in self.figure_files:
            if fnmatch.fnmatch(path, glob):
                found = frac
        return found

    def tol(self, path: str, name: str) -> Tol:
        """The tolerance of field ``name`` (a CSV column or a JSON key path ``a.b.c``) of file ``path``; the last
        matching rule wins."""
        found = self.default
        for r in self.rules:
            if any(fnmatch.fnmatch(path, f) for f in r.files) and (
                    not r.fields or any(fnmatch.fnmatch(name, f) for f in r.fields)):
                found = r.tol
        return found


def _tol(d: Any, where: str) -> Tol:
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected a table with rel, abs and reason")
    unknown = set(d) - {"rel", "abs", "reason", "files", "fields"}
    if unknown:
        raise InputError(f"{where}: unknown keys {sorted(unknown)}")
    rel, ab, reason = d.get("rel", 0.0), d.get("abs", 0.0), d.get("reason", "")
    for name, v in (("rel", rel), ("abs", ab)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v >= 0) or math.isinf(v):
            raise InputError(f"{where}.{name}: expected a finite number >= 0, got {v!r}")
    if not isinstance(reason, str) or not reason.strip():
        raise InputError(f"{where}: every tolerance needs a 'reason' (where its numbers come from)")
    return Tol(float(rel), float(ab), reason.strip())


def load_spec(path: str | Path) -> Spec:
    """Read and validate ``results/verify.toml``."""
    doc = read_toml(path, "verify spec")
    unknown = set(doc) - {"default", "rule", "figures"}
    if unknown:
        raise InputError(f"{path}: unknown sections {sorted(unknown)}")
    default = _tol(doc.get("default"), f"{path} [default]")
    rules = []
    for i, r in enumerate(doc.get("rule", [])):
        where = f"{path} [[rule]] {i + 1}"
        files = r.get("files") if isinstance(r, dict) else None
        if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
            raise InputError(f"{where}: 'files' must be a non-empty list of globs")
        fields = r.get("fields", [])
        if not isinstance(fields, list) or not all(isinstance(f, str) for f in fields):
            raise InputError(f"{where}: 'fields' must be a list of globs")
        rules.append(Rule(tuple(files), tuple(fields), _tol(r, where)))
    fig = doc.get("figures", {})
    if not isinstance(fig, dict):
        raise InputError(f"{path} [figures]: expected a table with fraction, levels, reason and files")
    unknown = set(fig) - {"fraction", "levels", "reason", "files"}
    if unknown:
        raise InputError(f"{path} [figures]: unknown keys {sorted(unknown)}")
    frac, levels, reason = fig.get("fraction", 1e-3), fig.get("levels", 8), fig.get("reason", "")
    _fraction(frac, f"{path} [figures].fraction")
    if isinstance(levels, bool) or not isinstance(levels, int) or not 0 <= levels <= 255:
        raise InputError(f"{path} [figures].levels: expected a whole number of grey levels in 0..255, got {levels!r}")
    if not isinstance(reason, str) or not reason.strip():
        raise InputError(f"{path} [figures]: needs a 'reason'")
    overrides = fig.get("files", {})
    if not isinstance(overrides, dict):
        raise InputError(f"{path} [figures.files]: expected a table of \"PATH\" = {{fraction = F, reason = \"...\"}}")
    files = []
    for glob, o in overrides.items():
        where = f"{path} [figures.files] {glob!r}"
        if not isinstance(o, dict):
            raise InputError(f"{where}: expected {{fraction = F, reason = \"...\"}}, got {o!r}")
        unknown = set(o) - {"fraction", "reason"}
        if unknown:
            raise InputError(f"{where}: unknown keys {sorted(unknown)}")
        t = _tol({"rel": _fraction(o.get("fraction"), f"{where}.fraction"), "reason": o.get("reason", "")}, where)
        files.append((glob, t.rel, t.reason))
    return Spec(default, tuple(rules), float(frac), int(levels), reason.strip(), tuple(files))


def _fraction(v: Any, where: str) -> float:
    """A fraction of pixels: a number in [0, 1], else a one-line :class:`InputError` naming ``where``."""
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
        raise InputError(f"{where}: expected a fraction of pixels in [0, 1], got {v!r}")
    return float(v)


# ------------------------------------------------------------------------------------------------ comparison
@dataclass
class Change:
    """The largest change found in one file."""

    rel: float = 0.0     # the largest relative change |new - old| / max(|new|, |old|)
    where: str = ""      # where it is (column and row, key path, line)
    beyond: list[str] = field(default_factory=list)  # what moved beyond its tolerance (first few)
    n_beyond: int = 0
    differs: bool = False  # any byte-level difference that the comparison saw

    def number(self, old: float, new: float, tol: Tol, where: str) -> None:
        if old == new or (math.isnan(old) and math.isnan(new)):
            return
        self.differs = True
        scale = max(abs(old), abs(new))
        rel = abs(new - old) / scale if scale > 0 and math.isfinite(scale) else math.inf
        if rel > self.rel or not self.where:
            self.rel, self.where = rel, where
        if not tol.ok(old, new):
            self.fail(f"{where}: {_g(old)} -> {_g(new)} (tolerance {_tol_text(tol)})")

    def fail(self, what: str) -> None:
        self.differs = True
        self.n_beyond += 1
        if len(self.beyond) < 3:
            self.beyond.append(what)


def _g(x: float) -> str:
    return f"{x:.10g}"


def _tol_text(t: Tol) -> str:
    parts = ([f"rel {t.rel:g}"] if t.rel else []) + ([f"abs {t.abs:g}"] if t.abs else [])
    return " or ".join(parts) or "exact"


def _float(s: str) -> float | None:
    s = s.strip()
    if not s:
        return None
    try:
        return float(s)
    except ValueError:
        return None


def _last_unit(token: str) -> float:
    """One unit of the last printed digit of a number as printed (``0.57`` -> 0.01, ``1.2e-05`` -> 1e-06)."""
    mant, _, exp = token.replace("−", "-").lower().partition("e")
    decimals = len(mant.split(".", 1)[1]) if "." in mant else 0
    return 10.0 ** (-decimals + (int(exp) if exp else 0))


def compare_text(old: str, new: str, where: str, change: Change, tol: Tol | None = None) -> None:
    """Text with numbers in it: the words must be equal; each number may move by one unit of its last printed
    digit (a value that moved at the rounding level can round the other way) or by ``tol``, whichever is larger."""
    if old == new:
        return
    change.differs = True
    old_words, new_words = _NUMBER.split(old), _NUMBER.split(new)
    old_nums, new_nums = _NUMBER.findall(old), _NUMBER.findall(new)
    if old_words != new_words or len(old_nums) != len(new_nums):
        change.fail(f"{where}: the text changed ({_first_difference(old, new)})")
        return
    for a, b in zip(old_nums, new_nums):
        if a == b:
            continue
        x, y = float(a.replace("−", "-")), float(b.replace("−", "-"))
        unit = _last_unit(a) * (1 + 1e-9)
        t = Tol(tol.rel, max(unit, tol.abs), tol.reason) if tol else Tol(0.0, unit, "one unit of the last printed digit")
        change.number(x, y, t, f"{where}: '{a}'")


def _first_difference(old: str, new: str) -> str:
    i = next((k for k, (a, b) in enumerate(zip(old, new)) if a != b), min(len(old), len(new)))
    return f"at character {i}: {old[max(0, i - 30):i + 30]!r} -> {new[max(0, i - 30):i + 30]!r}"


def compare_csv(path: str, old: str, new: str, spec: Spec) -> Change:
    change = Change()
    if old == new:
        return change
    change.differs = True
    a, b = list(csv.reader(io.StringIO(old))), list(csv.reader(io.StringIO(new)))
    if not a or not b or a[0] != b[0]:
        change.fail(f"the columns changed: {a[0] if a else []} -> {b[0] if b else []}")
        return change
    head = a[0]
    if len(a) != len(b):
        change.fail(f"{len(a) - 1} rows -> {len(b) - 1} rows")
        return change
    for r, (ra, rb) in enumerate(zip(a[1:], b[1:]), start=1):
        if len(ra) != len(rb):
            change.fail(f"row {r}: {len(ra)} cells -> {len(rb)}")
            continue
        for c, (x, y) in enumerate(zip(ra, rb)):
            if x == y:
                continue
            name = head[c] if c < len(head) else f"#{c}"
            fx, fy = _float(x), _float(y)
            if fx is not None and fy is not None:
                change.number(fx, fy, spec.tol(path, name), f"column {name}, row {r}")
            else:
                compare_text(x, y, f"column {name}, row {r}", change, spec.tol(path, name))
    return change


def compare_json(path: str, old: str, new: str, spec: Spec) -> Change:
    change = Change()
    if old == new:
        return change
    change.differs = True
    try:
        a, b = json.loads(old), json.loads(new)
    except json.JSONDecodeError as exc:
        change.fail(f"not valid JSON: {exc}")
        return change
    _walk(path, a, b, "", spec, change)
    return change


def _walk(path: str, a: Any, b: Any, key: str, spec: Spec, change: Change) -> None:
    where = key or "(top)"
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            gone, added = sorted(set(a) - set(b)), sorted(set(b) - set(a))
            change.fail(f"{where}: keys " + ", ".join(
                ([f"removed {gone[:3]}"] if gone else []) + ([f"added {added[:3]}"] if added else [])))
        for k in a:
            if k in b:
                _walk(path, a[k], b[k], f"{key}.{k}" if key else str(k), spec, change)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            change.fail(f"{where}: {len(a)} elements -> {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _walk(path, x, y, f"{key}[{i}]", spec, change)
    elif _num(a) and _num(b):
        change.number(float(a), float(b), spec.tol(path, re.sub(r"\[\d+\]", "", key)), where)
    elif isinstance(a, str) and isinstance(b, str):
        compare_text(a, b, where, change, spec.tol(path, re.sub(r"\[\d+\]", "", key)))
    elif a != b:
        change.fail(f"{where}: {a!r} -> {b!r}")


def _num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def compare_png(path: str, old: bytes, new: bytes, spec: Spec) -> Change:
    """Pixels, not bytes: the fraction of pixels whose largest channel difference exceeds ``figure_levels``."""
    change = Change()
    if old == new:
        return change
    change.differs = True
    ia = cv2.imdecode(np.frombuffer(old, np.uint8), cv2.IMREAD_UNCHANGED)
    ib = cv2.imdecode(np.frombuffer(new, np.uint8), cv2.IMREAD_UNCHANGED)
    if ia is None or ib is None:
        change.fail("not a readable PNG")
        return change
    if ia.shape != ib.shape:
        change.fail(f"size {ia.shape[1]}x{ia.shape[0]} -> {ib.shape[1]}x{ib.shape[0]}")
        return change
    d = np.abs(ia.astype(np.int32) - ib.astype(np.int32))
    d = d.max(axis=2) if d.ndim == 3 else d
    frac = float(np.count_nonzero(d > spec.figure_levels)) / d.size
    if frac > change.rel:
        change.rel, change.where = frac, "fraction of pixels"
    allowed = spec.fraction(path)
    if frac > allowed:
        change.fail(f"{frac:.2%} of the pixels differ by more than {spec.figure_levels} levels "
                    f"(tolerance {allowed:.2%})")
    return change


# ------------------------------------------------------------------------------------------------ git
def git(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True)


def committed_files(root: Path, ref: str) -> list[str]:
    r = git(root, "ls-tree", "-r", "--name-only", ref, "--", *COMPARED)
    if r.returncode != 0:
        msg = r.stderr.decode(errors="replace").strip().splitlines()
        raise InputError(f"verify: cannot read the committed results at {ref!r} "
                         f"({msg[0] if msg else 'not a git checkout'}): make verify needs the git checkout")
    return [p for p in r.stdout.decode().splitlines() if not p.endswith(".pdf")]


def committed(root: Path, ref: str, path: str) -> bytes:
    r = git(root, "show", f"{ref}:{path}")
    if r.returncode != 0:
        raise InputError(f"verify: cannot read {ref}:{path}")
    return r.stdout


def present_files(root: Path) -> list[str]:
    out = []
    for c in COMPARED:
        p = root / c
        if p.is_file():
            out.append(c)
        elif p.is_dir():
            out += [str(q.relative_to(root)) for q in sorted(p.rglob("*"))
                    if q.is_file() and not q.name.startswith(".") and q.suffix != ".pdf"
                    and not q.name.endswith(".tmp")]
    return out


# ------------------------------------------------------------------------------------------------ verdicts
def verdicts(claims_path: Path, values_dir: Path) -> dict[str, str]:
    """``{claim id: verdict}`` for the claims file judged on the values under ``values_dir``."""
    return {j.claim.id: j.verdict for j in judge_all(load_claims(claims_path), read_values(values_dir))}


def verdict_changes(root: Path, ref: str, old_files: list[str] | None = None) -> list[tuple[str, str, str]]:
    """``(claim id, committed verdict, new verdict)`` for every claim whose verdict changed. The claims file is
    the working tree's in both (a change of the claims themselves is not a change of the results). ``old_files``:
    the committed result files, when the caller has listed them already."""
    claims = root / "paper" / "claims.toml"
    if not claims.exists():
        return []
    with tempfile.TemporaryDirectory() as tmp:
        old_dir = Path(tmp)
        for p in (committed_files(root, ref) if old_files is None else old_files):
            if p.startswith("results/values/") and p.endswith(".json"):
                (old_dir / Path(p).name).write_bytes(committed(root, ref, p))
        old = verdicts(claims, old_dir)
    new = verdicts(claims, root / "results" / "values")
    return [(k, old.get(k, "—"), new.get(k, "—")) for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]


# ------------------------------------------------------------------------------------------------ the whole
@dataclass
class FileResult:
    path: str
    status: str          # same | within | beyond | missing | new
    change: Change = field(default_factory=Change)

    def line(self) -> str:
        c = self.change
        if self.status == MISSING:
            return f"{self.path}: MISSING (committed, not produced by this run)"
        if self.status == NEW:
            return f"{self.path}: new (not in the committed results; nothing to compare)"
        if self.path.endswith(".png"):
            what = f"{c.rel:.2%} of the pixels differ visibly"
        else:
            what = f"largest relative change {c.rel:.2g}" + (f" ({c.where})" if c.where else "")
        if self.status == WITHIN:
            return f"{self.path}: moved within tolerance, {what}"
        more = f" (+{c.n_beyond - len(c.beyond)} more)" if c.n_beyond > len(c.beyond) else ""
        return f"{self.path}: MOVED BEYOND TOLERANCE, {what}: " + "; ".join(c.beyond) + more


@dataclass
class Verification:
    files: list[FileResult]
    verdicts: list[tuple[str, str, str]]
    ref: str

    @property
    def ok(self) -> bool:
        return not self.verdicts and all(f.status in (SAME, WITHIN, NEW) for f in self.files)

    def count(self, *status: str) -> int:
        return sum(f.status in status for f in self.files)


def compare_file(path: str, old: bytes, new: bytes, spec: Spec) -> Change:
    if path.endswith(".png"):
        return compare_png(path, old, new, spec)
    a, b = old.decode("utf-8", errors="replace"), new.decode("utf-8", errors="replace")
    if path.endswith(".csv"):
        return compare_csv(path, a, b, spec)
    if path.endswith(".json"):
        return compare_json(path, a, b, spec)
    change = Change()
    if a != b:
        change.differs = True  # a difference of line ends or a trailing newline alone is a change too
        la, lb = a.splitlines(), b.splitlines()
        if len(la) != len(lb):
            change.fail(f"{len(la)} lines -> {len(lb)} lines ({_first_difference(a, b)})")
        for i, (x, y) in enumerate(zip(la, lb), start=1):
            if x != y:
                compare_text(x, y, f"line {i}", change, spec.tol(path, _line_field(x)))
    return change


_CODE = re.compile(r"`([^`]+)`")


def _line_field(line: str) -> str:
    """The field of a line of Markdown: its first `code` token (a value id such as ``calibration:kx_rms``, a claim
    id), or "" -- so a rule's fields can name the value a line of the report prints."""
    m = _CODE.search(line)
    return m.group(1) if m else ""


def verify(root: str | Path = ".", ref: str = "HEAD", spec: Spec | None = None,
           paths: Iterable[str] | None = None) -> Verification:
    """Compare the results under ``root`` with those committed at ``ref`` (see the module's docstring)."""
    root = Path(root)
    spec = spec or load_spec(root / SPEC)
    old_files = committed_files(root, ref)
    new_files = present_files(root)
    wanted = None
    if paths is not None:
        known = set(old_files) | set(new_files)
        wanted = set()
        for p in paths:  # a path relative to the root ("results/tables/x.csv") or to the current folder
            q = os.path.normpath(p)
            wanted.add(q if q in known else os.path.relpath(os.path.abspath(p), os.path.abspath(root)))
        unknown = sorted(wanted - known)
        if unknown:
            raise InputError(f"verify: {unknown[0]}: not a result (neither committed at {ref} nor produced under "
                             f"{', '.join(COMPARED)})")
    out = []
    for p in sorted(set(old_files) | set(new_files)):
        if wanted is not None and p not in wanted:
            continue
        if p not in new_files:
            out.append(FileResult(p, MISSING))
        elif p not in old_files:
            out.append(FileResult(p, NEW))
        else:
            ch = compare_file(p, committed(root, ref, p), (root / p).read_bytes(), spec)
            out.append(FileResult(p, BEYOND if ch.n_beyond else WITHIN if ch.differs else SAME, ch))
    return Verification(out, verdict_changes(root, ref, old_files), ref)


def summary_line(v: Verification) -> str:
    n = len(v.files) - v.count(NEW)
    moved = v.count(WITHIN)
    bad = v.count(BEYOND, MISSING)
    text = (f"verify: {n} files compared with {v.ref}, {moved} moved within tolerance, {bad} beyond tolerance, "
            f"{len(v.verdicts)} verdicts changed")
    return text + (": reproduced" if v.ok else ": NOT reproduced")
