"""The paper's quantitative claims (``paper/claims.toml``) and their verdicts against reproduced values.

A claim names a statement of the paper (``section``, ``location``, optional ``equation``, a short quote
``text`` and, where the paper prints no number or we test it a particular way, our ``reading`` of it),
the paper's value ``paper`` (number, list, bool or string) with its ``unit``, and either a
``source = "AREA:VALUE_ID"`` naming the reproduced value in ``results/values/AREA.json`` (see
:mod:`study.output.values`) with a ``tolerance``, or ``verdict = "not reproducible in simulation"`` with ``why``.

Verdict rules (:func:`judge`), never silently "reproduced":

- a fixed verdict "not reproducible in simulation" stays (a related simulated value, if any, is shown);
- no reproduced value under ``source`` (file or id absent, or ``null``) -> ``"missing"``;
- numbers and lists: ``|reproduced - paper| <= max(abs, rel * |paper|)`` element-wise -> ``"reproduced"``;
  with ``compare = "at_most"`` (``"at_least"``) only ``reproduced <= paper + tol`` (``>= paper - tol``)
  is asked, for claims that are bounds ("limited to 25 mm or less");
- bools and strings: equality (strings ignoring case and surrounding blanks);
- comparative statements ("similar to", "more robust than") name a second value ``baseline =
  "AREA:VALUE_ID"`` (the competing method's): the reproduced value is then compared with the baseline's
  value instead of ``paper`` (which keeps the paper's wording), with the same ``compare`` and tolerance;
- anything else -> ``"differs"``, with the note taken from the claim's ``explanation`` or, failing that,
  from the value's own ``note``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from study.errors import InputError
from study.io import read_toml

REPRODUCED = "reproduced"
DIFFERS = "differs"
MISSING = "missing"
NOT_REPRODUCIBLE = "not reproducible in simulation"
VERDICTS = (REPRODUCED, DIFFERS, MISSING, NOT_REPRODUCIBLE)
COMPARES = ("within", "at_most", "at_least")
_ID = re.compile(r"^[a-z][A-Za-z0-9_]*$")
_SOURCE = re.compile(r"^[a-z0-9_]+:[A-Za-z0-9_.\-]+$")


@dataclass(frozen=True)
class Tolerance:
    """Allowed deviation ``max(abs, rel * |paper|, k * value(sd))`` and the reason for it.

    ``sd`` optionally names a reproduced value (``AREA:VALUE_ID``) that is a standard deviation of the
    reproduced quantity (e.g. the Cramer-Rao bound of the very views a single estimate came from), so a
    single noisy estimate is judged against its own expected spread, ``k`` standard deviations. Without
    that value the fixed part alone (stricter) is used and the note says so; with no fixed part the
    verdict is "missing".
    """

    abs: float = 0.0
    rel: float = 0.0
    reason: str = ""
    sd: str = ""
    k: float = 3.0

    def allowed(self, paper: float) -> float:
        return max(self.abs, self.rel * abs(paper))

    def describe(self) -> str:
        parts = []
        if self.abs:
            parts.append(f"±{self.abs:g}")
        if self.rel:
            parts.append(f"±{self.rel * 100:g} %")
        if self.sd:
            parts.append(f"±{self.k:g} sd ({self.sd})")
        return " or ".join(parts) if parts else "exact"


@dataclass(frozen=True)
class Claim:
    """One quantitative statement of the paper (one ``[[claim]]`` table of claims.toml)."""

    id: str
    section: str
    location: str
    text: str
    paper: Any
    unit: str = ""
    equation: str = ""
    source: str = ""
    tolerance: Tolerance | None = None
    compare: str = "within"
    verdict: str = ""
    why: str = ""
    explanation: str = ""
    baseline: str = ""
    reading: str = ""


@dataclass(frozen=True)
class Judgement:
    """A claim with its reproduced value (``None`` when absent), verdict and note."""

    claim: Claim
    reproduced: Any
    verdict: str
    note: str
    baseline_value: Any = None


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_numeric(x: Any) -> bool:
    """A number or a (nested) list of numbers."""
    if _is_number(x):
        return True
    return isinstance(x, list) and len(x) > 0 and all(_is_numeric(v) for v in x)


def _str(d: dict, key: str, name: str, required: bool = True) -> str:
    v = d.get(key, "")
    if not isinstance(v, str):
        raise InputError(f"{name}.{key}: expected a string, got {v!r}")
    if required and not v.strip():
        raise InputError(f"{name}: missing '{key}'")
    return v.strip()


def _tolerance(v: Any, name: str) -> Tolerance:
    if not isinstance(v, dict):
        raise InputError(f"{name}.tolerance: expected a table {{abs = x | rel = x, reason = \"...\"}}")
    unknown = sorted(set(v) - {"abs", "rel", "reason", "sd", "k"})
    if unknown:
        raise InputError(f"{name}.tolerance: unknown key(s) {', '.join(unknown)}")
    vals = {}
    for k in ("abs", "rel"):
        x = v.get(k, 0.0)
        if not _is_number(x) or not math.isfinite(x) or x < 0:
            raise InputError(f"{name}.tolerance.{k}: expected a finite non-negative number, got {x!r}")
        vals[k] = float(x)
    reason = v.get("reason", "")
    if not isinstance(reason, str) or not reason.strip():
        raise InputError(f"{name}.tolerance: give a 'reason' for the tolerance")
    sd = v.get("sd", "")
    if sd and (not isinstance(sd, str) or not _SOURCE.match(sd)):
        raise InputError(f"{name}.tolerance.sd: expected 'AREA:VALUE_ID', got {sd!r}")
    k = v.get("k", 3.0)
    if not _is_number(k) or not math.isfinite(k) or k <= 0:
        raise InputError(f"{name}.tolerance.k: expected a positive number, got {k!r}")
    return Tolerance(vals["abs"], vals["rel"], reason.strip(), sd, float(k))


def parse_claim(d: Any, index: int) -> Claim:
    """Validate one ``[[claim]]`` table; raise :class:`InputError` naming the claim and the problem."""
    name = f"claim[{index}]"
    if not isinstance(d, dict):
        raise InputError(f"{name}: expected a table")
    cid = _str(d, "id", name)
    if not _ID.match(cid):
        raise InputError(f"{name}.id: {cid!r} must start with a lower-case letter and hold only letters, digits and '_'")
    name = f"claim {cid!r}"
    known = {"id", "section", "location", "equation", "text", "paper", "unit", "source", "tolerance",
             "compare", "verdict", "why", "explanation", "baseline", "reading"}
    unknown = sorted(set(d) - known)
    if unknown:
        raise InputError(f"{name}: unknown key(s) {', '.join(unknown)}")
    if "paper" not in d:
        raise InputError(f"{name}: missing 'paper' (the paper's value)")
    paper = d["paper"]
    if not (_is_numeric(paper) or isinstance(paper, (bool, str))):
        raise InputError(f"{name}.paper: expected a number, a list of numbers, a bool or a string")
    if _is_numeric(paper) and not all(math.isfinite(x) for x in _flatten(paper)):
        raise InputError(f"{name}.paper: contains a non-finite number")
    source = _str(d, "source", name, required=False)
    if source and not _SOURCE.match(source):
        raise InputError(f"{name}.source: expected 'AREA:VALUE_ID', got {source!r}")
    verdict = _str(d, "verdict", name, required=False)
    if verdict and verdict != NOT_REPRODUCIBLE:
        raise InputError(f"{name}.verdict: only {NOT_REPRODUCIBLE!r} may be fixed in claims.toml, got {verdict!r}")
    why = _str(d, "why", name, required=False)
    if verdict and not why:
        raise InputError(f"{name}: verdict {verdict!r} needs a 'why'")
    if not source and not verdict:
        raise InputError(f"{name}: give a 'source' (AREA:VALUE_ID) or verdict = {NOT_REPRODUCIBLE!r}")
    compare = _str(d, "compare", name, required=False) or "within"
    if compare not in COMPARES:
        raise InputError(f"{name}.compare: expected one of {', '.join(COMPARES)}, got {compare!r}")
    tol = _tolerance(d["tolerance"], name) if "tolerance" in d else None
    baseline = _str(d, "baseline", name, required=False)
    if baseline:
        if not _SOURCE.match(baseline):
            raise InputError(f"{name}.baseline: expected 'AREA:VALUE_ID', got {baseline!r}")
        if not source or tol is None:
            raise InputError(f"{name}: a 'baseline' comparison needs a 'source' and a 'tolerance'")
    if source and not verdict and _is_numeric(paper) and tol is None:
        raise InputError(f"{name}: a numeric claim with a source needs a 'tolerance' with a reason")
    if compare != "within" and not _is_number(paper) and not baseline:
        raise InputError(f"{name}.compare: {compare!r} needs a single number as 'paper'")
    return Claim(id=cid, section=_str(d, "section", name), location=_str(d, "location", name),
                 text=_str(d, "text", name), paper=paper, unit=_str(d, "unit", name, required=False),
                 equation=_str(d, "equation", name, required=False), source=source, tolerance=tol,
                 compare=compare, verdict=verdict, why=why,
                 explanation=_str(d, "explanation", name, required=False), baseline=baseline,
                 reading=_str(d, "reading", name, required=False))


def parse_claims(doc: Any, name: str = "claims") -> list[Claim]:
    """All claims of a parsed claims.toml (``[[claim]]`` tables), ids unique, in file order."""
    if not isinstance(doc, dict) or not isinstance(doc.get("claim"), list) or not doc["claim"]:
        raise InputError(f"{name}: expected one or more [[claim]] tables")
    claims = [parse_claim(d, i) for i, d in enumerate(doc["claim"])]
    seen: set[str] = set()
    for c in claims:
        if c.id in seen:
            raise InputError(f"{name}: claim id {c.id!r} is used twice")
        seen.add(c.id)
    return claims


def load_claims(path: str | Path) -> list[Claim]:
    """Read and validate ``paper/claims.toml``."""
    return parse_claims(read_toml(path, "claims file"), str(Path(path)))


def _flatten(x: Any) -> list[float]:
    if isinstance(x, list):
        return [y for v in x for y in _flatten(v)]
    return [x]


def _shape(x: Any) -> tuple[int, ...]:
    if isinstance(x, list):
        inner = {_shape(v) for v in x}
        return (len(x),) + (inner.pop() if len(inner) == 1 else (-1,))
    return ()


def _compare_numeric(c: Claim, r: Any, ref: Any = None) -> tuple[bool, str]:
    """(within tolerance of ``ref`` (default: the paper's value)?, short account of the deviation)."""
    ref = c.paper if ref is None else ref
    if not _is_numeric(r):
        return False, f"reproduced value {r!r} is not numeric"
    if not _is_numeric(ref):
        return False, f"reference value {ref!r} is not numeric"
    if _shape(r) != _shape(ref):
        return False, f"shape {list(_shape(r))} differs from the reference's {list(_shape(ref))}"
    tol = c.tolerance or Tolerance()
    ok, worst = True, 0.0
    for p, x in zip(_flatten(ref), _flatten(r)):
        if not math.isfinite(x):
            return False, "reproduced value is not finite"
        allowed = tol.allowed(p)
        if c.compare == "at_most":
            excess = x - p
        elif c.compare == "at_least":
            excess = p - x
        else:
            excess = abs(x - p)
        ok &= excess <= allowed * (1 + 1e-12) + 1e-15
        worst = max(worst, x - p if c.compare != "within" else abs(x - p))
    return ok, f"deviation {worst:.3g}"


def _value_entry(values: dict[str, Any], source: str) -> tuple[Any, str] | None:
    if source not in values:
        return None
    entry = values[source]
    if isinstance(entry, dict) and "value" in entry:
        return entry["value"], str(entry.get("note", "") or "")
    return entry, ""


def judge(claim: Claim, values: dict[str, Any]) -> Judgement:
    """Verdict of one claim against ``values`` = :func:`study.output.values.read_values` (``{"area:id": {...}}``)."""
    found = _value_entry(values, claim.source) if claim.source else None
    reproduced, vnote = found if found is not None else (None, "")
    if claim.verdict == NOT_REPRODUCIBLE:
        note = claim.why + (f" (simulated: {vnote})" if vnote and reproduced is not None else "")
        return Judgement(claim, reproduced, NOT_REPRODUCIBLE, note)
    if reproduced is None:
        why = "no value" if found is None else "value is null"
        return Judgement(claim, None, MISSING, f"{why} for {claim.source} in results/values/"
                         + (f" ({vnote})" if vnote else ""))
    tol_note, eff = "", claim  # eff: the claim with the tolerance it is judged by (sd resolved)
    if claim.tolerance is not None and claim.tolerance.sd:
        sd = _value_entry(values, claim.tolerance.sd)
        if sd is None or not _is_number(sd[0]) or not math.isfinite(sd[0]) or sd[0] < 0:
            if not (claim.tolerance.abs or claim.tolerance.rel):
                return Judgement(claim, reproduced, MISSING,
                                 f"no standard deviation {claim.tolerance.sd} for the tolerance in results/values/")
            # the stricter fixed part alone: a "reproduced" stays one when the sd arrives
            tol_note = f"no value {claim.tolerance.sd}: judged by the fixed tolerance alone"
        else:
            extra = claim.tolerance.k * float(sd[0])
            eff = replace(claim, tolerance=replace(claim.tolerance, abs=max(claim.tolerance.abs, extra)))
            tol_note = f"tolerance {claim.tolerance.k:g} sd = {extra:.3g}"
    if claim.baseline:
        base = _value_entry(values, claim.baseline)
        if base is None or base[0] is None:
            return Judgement(claim, reproduced, MISSING, f"no value for the baseline {claim.baseline} in results/values/")
        ok, detail = _compare_numeric(eff, reproduced, base[0])
        rel = {"at_most": "≤", "at_least": "≥"}.get(claim.compare, "≈")
        head = f"{fmt_number(reproduced)} {rel} {fmt_number(base[0])} ({claim.baseline})"
        if ok:
            return Judgement(claim, reproduced, REPRODUCED, f"{head}; {vnote}" if vnote else head, base[0])
        note = claim.explanation or vnote or "no explanation recorded"
        return Judgement(claim, reproduced, DIFFERS, f"{head} does not hold; {note}", base[0])
    if isinstance(claim.paper, bool):
        ok = isinstance(reproduced, bool) and reproduced == claim.paper
        detail = "" if ok else f"expected {claim.paper!r}"
    elif isinstance(claim.paper, str):
        ok = isinstance(reproduced, str) and reproduced.strip().lower() == claim.paper.strip().lower()
        detail = ""
    else:
        ok, detail = _compare_numeric(eff, reproduced)
    if ok:
        return Judgement(claim, reproduced, REPRODUCED, "; ".join(x for x in (tol_note, vnote) if x))
    note = claim.explanation or vnote or "no explanation recorded"
    if detail and not detail.startswith("deviation"):
        note = f"{detail}; {note}"
    return Judgement(claim, reproduced, DIFFERS, f"{tol_note}; {note}" if tol_note else note)


def fmt_number(x: Any) -> str:
    """Short text of a reproduced number (6 significant digits) or list, for notes."""
    if _is_number(x):
        return f"{x:.6g}"
    return str(x)


def judge_all(claims: list[Claim], values: dict[str, Any]) -> list[Judgement]:
    return [judge(c, values) for c in claims]
