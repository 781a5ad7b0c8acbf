"""The paper's statements (``paper/claims.toml``) and their verdicts against reproduced values.

A claim names one statement of the paper (``section``, ``location``, optional ``equation``, a short quote
``text``, ``also``: other places where the paper repeats it, and, where the paper prints no number or we test it
a particular way, our ``reading`` of it), the paper's value ``paper`` (number, list, bool or string) with its
``unit``, and how it is judged (``kind``):

- ``"measured"`` (the default): a reproduced value computed by a study that could have come out otherwise
  (``source = "AREA:VALUE_ID"``, or a list of them, read from ``results/values/AREA.json``, see
  :mod:`study.output.values`) against the paper's value with a ``tolerance`` -> ``"reproduced"`` or
  ``"differs"``;
- ``"verified"``: an exact, noise-free property of the paper's derivation (a count, an identity, an exact
  recovery), computed from data, which fails only if the printed equations or our reading of them are wrong
  (``v_eq41_printed`` shows such a check can fail) -> ``"verified"`` or ``"differs"``; a number or behaviour the
  paper prints, compared under noise or at its printed digits, is ``"measured"`` (-> ``"reproduced"``);
- ``"erratum"``: an erratum of the paper or a departure of ours (a printed equation that cannot be right, a range the
  paper itself contradicts, a rule we replace); the value is shown, the verdict is ``"erratum/departure"``,
  ``why`` says what is wrong and what we use; never counted as a difference;
- ``"setting"``: a parameter or rule the paper sets and the reproduction uses (the value read from the spec or the
  run) -> ``"setting"`` when it equals the paper's, ``"differs"`` (a departure) when it does not;
- ``"by construction"``: true by definition or arithmetic; the value is shown, the verdict is fixed, ``why`` says
  why no computation could have shown otherwise;
- ``"not reproducible"``: a statement about the authors' hardware or judgement -> ``"not reproducible in
  simulation"`` with ``why`` (a related simulated value, if any, is shown);
- ``"beyond"``: our own addition (refined values, bounds, robustness): judged like ``"measured"`` against our
  stated threshold, shown in a separate section and never counted with the paper's statements.

Verdict rules (:func:`judge`), never silently "reproduced":

- no reproduced value under a ``source`` (file or id absent, or ``null``) -> ``"missing"``;
- numbers and lists, element-wise: ``|reproduced - reference| <= max(abs, rel * |reference|)``; with
  ``compare = "at_most"`` (``"at_least"``) only ``reproduced <= reference + tol`` (``>= reference - tol``) is
  asked; ``tolerance.abs``/``rel`` and ``compare`` may be lists, one entry per element;
- bools and strings: equality (strings ignoring case and surrounding blanks);
- comparative statements ("similar to", "more robust than") name the competing method's value(s) as ``baseline``:
  the reference is then the baseline's value instead of ``paper`` (which keeps the paper's wording);
- a one-sided test (basis ``"test"`` or ``"binomial"``) that fails but whose value does not reach ``inconclusive``
  (per element: where the opposite one-sided test at the same level would reject the claim) -> ``"inconclusive"``;
- anything else -> ``"differs"``, with the note taken from the claim's ``explanation`` or, failing that, from the
  value's own note.

Every tolerance names its ``basis`` (:data:`BASES`). :func:`margins` says how far inside (+) or outside (-) its
tolerance each element lies (the report's margin column). The power test (``tests/output/test_claims_power.py``)
moves every numeric reproduced value by a plausible defect (:func:`defect_values`) and asserts the verdict flips,
unless the claim's ``power`` says why not (:data:`POWER_CATEGORIES`).

Every claim judged ``reproduced`` (or ``setting``) must be able to fail: :func:`flipped_values` moves each element
of its reproduced value just outside the tolerance (a bool is negated); ``tests/output/test_claims_flip.py``
asserts the verdict then turns to ``differs``. When the value just outside lies outside the physically possible
``range`` of the claim, the tolerance admits every possible value: :func:`flipped_values` raises.
"""
from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from study.errors import InputError
from study.io import read_toml

REPRODUCED = "reproduced"
VERIFIED = "verified"
ERRATUM = "erratum/departure"
#: a one-sided test that neither supports the claim nor rejects it at its level (the value lies between the test's
#: critical value and the opposite test's, ``inconclusive``)
INCONCLUSIVE = "inconclusive"
DIFFERS = "differs"
SETTING = "setting"
BY_CONSTRUCTION = "by construction"
MISSING = "missing"
NOT_REPRODUCIBLE = "not reproducible in simulation"
#: a "beyond" row with no threshold: our value shown, nothing judged
SHOWN = "shown"
#: the verdicts of the paper's statements, in the order the report counts them
VERDICTS = (REPRODUCED, VERIFIED, DIFFERS, INCONCLUSIVE, SETTING, BY_CONSTRUCTION, ERRATUM, MISSING, NOT_REPRODUCIBLE)
#: the verdicts of a judged claim that holds (the flip and power tests move their values)
PASSING = (REPRODUCED, VERIFIED, SETTING)
KINDS = ("measured", "verified", "setting", "by construction", "erratum", "not reproducible", "beyond")
#: kinds whose verdict is fixed by their kind, not computed from a value
FIXED_KINDS = ("by construction", "not reproducible", "erratum")
COMPARES = ("within", "at_most", "at_least")
#: where a tolerance comes from (``tolerance.basis``, required): the paper's printed digits (half a unit of the last
#: digit), k standard deviations of a measured spread (the reason says which), a binomial standard error or
#: one-sided binomial test for a fraction, a stated statistical test, an exact count computed by a check that could
#: give another number, zero up to rounding for an exact computation, or our own threshold (the reason says where
#: the number comes from)
BASES = ("printed digits", "sd", "binomial", "test", "count", "exact", "threshold")
#: the plausible defect of the power test (:func:`defect_values`): this fraction of the value, or ``DEFECT_SD``
#: standard deviations where the claim names one (``tolerance.sd``), or one unit for a count
DEFECT_REL = 0.10
DEFECT_SD = 3.0
#: why a verdict may survive that defect (``power = "CATEGORY: why"``): a one-sided bound met with a margin larger
#: than the defect, an exact (noise-free) check whose value is rounding (10 % of rounding is rounding; a defect of
#: the method shows as a finite error), a value printed to fewer digits than the defect, a comparison whose
#: tolerance is the spread the runs can resolve
POWER_CATEGORIES = ("one-sided, with a margin", "exact check", "printed digits", "within the spread")
_ID = re.compile(r"^[a-z][A-Za-z0-9_]*$")
_SOURCE = re.compile(r"^[a-z0-9_]+:[A-Za-z0-9_.\-]+$")
_EVIDENCE = re.compile(r"^results/(tables|figures|values)/[A-Za-z0-9_.\-]+(\?[A-Za-z0-9_]+=[^&=]+(&[A-Za-z0-9_]+=[^&=]+)*)?$")
_KNOWN = {"id", "section", "location", "equation", "text", "paper", "unit", "source", "tolerance", "compare", "kind",
          "why", "explanation", "baseline", "reading", "also", "context", "evidence", "reason", "range", "power",
          "inconclusive"}


@dataclass(frozen=True)
class Tolerance:
    """Allowed deviation ``max(abs, rel * |reference|, k * value(sd))``, the reason for it and its ``basis``
    (one of :data:`BASES`).

    ``abs`` and ``rel`` are numbers or tuples (one per element of a list value). ``sd`` optionally names a
    reproduced value (``AREA:VALUE_ID``) that is a standard deviation of the reproduced quantity (e.g. the
    Cramer-Rao bound of the very views a single estimate came from), so a single noisy estimate is judged
    against its own expected spread, ``k`` standard deviations. Without that value the fixed part alone
    (stricter) is used and the note says so; with no fixed part the verdict is "missing".
    """

    abs: float | tuple[float, ...] = 0.0
    rel: float | tuple[float, ...] = 0.0
    reason: str = ""
    sd: str | tuple[str, ...] = ""
    k: float = 3.0
    basis: str = "threshold"

    def part(self, which: str, i: int) -> float:
        v = getattr(self, which)
        return float(v[i] if isinstance(v, tuple) else v)

    def allowed(self, reference: float, i: int = 0) -> float:
        return max(self.part("abs", i), self.part("rel", i) * abs(reference))

    def describe(self, short: bool = False) -> str:
        """The tolerance in words; ``short`` leaves out the names of the standard deviations."""
        parts = []
        if isinstance(self.abs, tuple):
            if any(self.abs):
                parts.append("[" + ", ".join(f"±{x:g}" for x in self.abs) + "]")
        elif self.abs:
            parts.append(f"±{self.abs:g}")
        if isinstance(self.rel, tuple):
            if any(self.rel):
                parts.append("[" + ", ".join(f"±{x * 100:g} %" for x in self.rel) + "]")
        elif self.rel:
            parts.append(f"±{self.rel * 100:g} %")
        if self.sd:
            names = ", ".join(self.sd) if isinstance(self.sd, tuple) else self.sd
            parts.append(f"±{self.k:g} sd" if short else f"±{self.k:g} sd ({names})")
        return " or ".join(parts) if parts else "exact"


@dataclass(frozen=True)
class Claim:
    """One statement of the paper (one ``[[claim]]`` table of claims.toml)."""

    id: str
    section: str
    location: str
    text: str
    paper: Any
    unit: str = ""
    equation: str = ""
    source: tuple[str, ...] = ()
    tolerance: Tolerance | None = None
    compare: str | tuple[str, ...] = "within"
    kind: str = "measured"
    why: str = ""
    explanation: str = ""
    baseline: tuple[str, ...] = ()
    reading: str = ""
    also: tuple[str, ...] = ()
    context: tuple[str, ...] = ()
    evidence: tuple[str, ...] = ()
    reason: str = ""
    range: tuple[float, float] | None = None
    power: str = ""
    #: per element, the value at which the opposite one-sided test (same level) rejects the claim: a failing
    #: element on the claim's side of it is "inconclusive", not "differs"
    inconclusive: float | tuple[float, ...] | None = None

    @property
    def multi(self) -> bool:
        """A list of sources: the reproduced value is the list of their values."""
        return len(self.source) > 1

    @property
    def fixed(self) -> bool:
        """A verdict that no value changes (by construction, not reproducible)."""
        return self.kind in FIXED_KINDS

    def compare_at(self, i: int) -> str:
        return self.compare[i] if isinstance(self.compare, tuple) else self.compare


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


def _is_scalar(x: Any) -> bool:
    return _is_number(x) or isinstance(x, (bool, str))


def _str(d: dict, key: str, name: str, required: bool = True) -> str:
    v = d.get(key, "")
    if not isinstance(v, str):
        raise InputError(f"{name}.{key}: expected a string, got {v!r}")
    if required and not v.strip():
        raise InputError(f"{name}: missing '{key}'")
    return v.strip()


def _strs(d: dict, key: str, name: str, pattern: re.Pattern | None = None, what: str = "") -> tuple[str, ...]:
    """A string or a list of strings as a tuple (each matching ``pattern`` when given)."""
    v = d.get(key, [])
    items = [v] if isinstance(v, str) else v
    if not isinstance(items, list) or not all(isinstance(x, str) and x.strip() for x in items):
        raise InputError(f"{name}.{key}: expected a string or a list of non-empty strings, got {v!r}")
    items = [x.strip() for x in items]
    if pattern is not None:
        for x in items:
            if not pattern.match(x):
                raise InputError(f"{name}.{key}: expected {what}, got {x!r}")
    return tuple(items)


def _number_or_list(x: Any, name: str) -> float | tuple[float, ...]:
    xs = x if isinstance(x, list) else [x]
    if not xs or not all(_is_number(v) and math.isfinite(v) and v >= 0 for v in xs):
        raise InputError(f"{name}: expected a finite non-negative number or a list of them, got {x!r}")
    return tuple(float(v) for v in xs) if isinstance(x, list) else float(x)


def _tolerance(v: Any, name: str) -> Tolerance:
    if not isinstance(v, dict):
        raise InputError(f"{name}.tolerance: expected a table {{abs = x | rel = x, reason = \"...\"}}")
    unknown = sorted(set(v) - {"abs", "rel", "reason", "sd", "k", "basis"})
    if unknown:
        raise InputError(f"{name}.tolerance: unknown key(s) {', '.join(unknown)}")
    vals = {k: _number_or_list(v.get(k, 0.0), f"{name}.tolerance.{k}") for k in ("abs", "rel")}
    reason = v.get("reason", "")
    if not isinstance(reason, str) or not reason.strip():
        raise InputError(f"{name}.tolerance: give a 'reason' for the tolerance")
    sd = v.get("sd", "")
    sds = sd if isinstance(sd, list) else [sd] if sd else []
    # in a list, "" is an element without a standard deviation (its fixed part alone)
    if not all(isinstance(x, str) and (_SOURCE.match(x) or (x == "" and isinstance(sd, list))) for x in sds) or (
            isinstance(sd, list) and not any(sds)):
        raise InputError(f"{name}.tolerance.sd: expected 'AREA:VALUE_ID' (or a list of them), got {sd!r}")
    sd = tuple(sds) if isinstance(sd, list) else sd
    k = v.get("k", 3.0)
    if not _is_number(k) or not math.isfinite(k) or k <= 0:
        raise InputError(f"{name}.tolerance.k: expected a positive number, got {k!r}")
    basis = v.get("basis")
    if basis is None:
        raise InputError(f"{name}.tolerance: give a 'basis' ({', '.join(BASES)})")
    if basis not in BASES:
        raise InputError(f"{name}.tolerance.basis: expected one of {', '.join(BASES)}, got {basis!r}")
    words = reason.lower()
    if basis == "sd" and not (sd or any(w in words for w in ("sd", "standard deviation", "spread", "standard error"))):
        raise InputError(f"{name}.tolerance: basis 'sd' needs a named standard deviation ('sd') or a reason that says "
                         "which spread")
    if basis == "threshold" and len(reason.split()) < 3:
        raise InputError(f"{name}.tolerance: basis 'threshold' needs a reason that says where the number comes from")
    return Tolerance(vals["abs"], vals["rel"], reason.strip(), sd, float(k), basis)


def _flatten(x: Any) -> list:
    if isinstance(x, list):
        return [y for v in x for y in _flatten(v)]
    return [x]


def _shape(x: Any) -> tuple[int, ...]:
    if isinstance(x, list):
        inner = {_shape(v) for v in x}
        return (len(x),) + (inner.pop() if len(inner) == 1 else (-1,))
    return ()


def parse_claim(d: Any, index: int) -> Claim:
    """Validate one ``[[claim]]`` table; raise :class:`InputError` naming the claim and the problem."""
    name = f"claim[{index}]"
    if not isinstance(d, dict):
        raise InputError(f"{name}: expected a table")
    cid = _str(d, "id", name)
    if not _ID.match(cid):
        raise InputError(f"{name}.id: {cid!r} must start with a lower-case letter and hold only letters, digits and '_'")
    name = f"claim {cid!r}"
    unknown = sorted(set(d) - _KNOWN)
    if unknown:
        raise InputError(f"{name}: unknown key(s) {', '.join(unknown)}")
    if "paper" not in d:
        raise InputError(f"{name}: missing 'paper' (the paper's value)")
    paper = d["paper"]
    if not (_is_numeric(paper) or _is_scalar(paper) or (isinstance(paper, list) and paper and all(_is_scalar(x) for x in paper))):
        raise InputError(f"{name}.paper: expected a number, a list of numbers, bools or strings, a bool or a string")
    if any(_is_number(x) and not math.isfinite(x) for x in _flatten(paper)):
        raise InputError(f"{name}.paper: contains a non-finite number")
    kind = _str(d, "kind", name, required=False) or "measured"
    if kind not in KINDS:
        raise InputError(f"{name}.kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    source = _strs(d, "source", name, _SOURCE, "'AREA:VALUE_ID'")
    baseline = _strs(d, "baseline", name, _SOURCE, "'AREA:VALUE_ID'")
    why = _str(d, "why", name, required=False)
    fixed = kind in FIXED_KINDS
    if fixed and not why:
        raise InputError(f"{name}: kind {kind!r} needs a 'why'")
    if not source and kind != "not reproducible":
        raise InputError(f"{name}: give a 'source' (AREA:VALUE_ID), or kind = 'not reproducible' with a 'why'")
    compare = d.get("compare", "within")
    cmp_list = compare if isinstance(compare, list) else [compare]
    if not cmp_list or any(c not in COMPARES for c in cmp_list):
        raise InputError(f"{name}.compare: expected one of {', '.join(COMPARES)} (or a list of them), got {compare!r}")
    compare = tuple(cmp_list) if isinstance(compare, list) else compare
    tol = _tolerance(d["tolerance"], name) if "tolerance" in d else None
    if baseline:
        if not source or tol is None:
            raise InputError(f"{name}: a 'baseline' comparison needs a 'source' and a 'tolerance'")
        if len(baseline) != len(source):
            raise InputError(f"{name}: 'baseline' needs one value per 'source' ({len(source)})")
    if len(source) > 1 and not baseline:
        if not isinstance(paper, list) or len(paper) != len(source):
            raise InputError(f"{name}.paper: a list of {len(source)} sources needs a list of {len(source)} paper values")
    numeric = _is_numeric(paper) or (isinstance(paper, list) and any(_is_number(x) for x in paper)) or bool(baseline)
    if source and not fixed and numeric and tol is None:
        raise InputError(f"{name}: a numeric claim with a source needs a 'tolerance' with a reason")
    if compare != "within" and not baseline and not numeric:
        raise InputError(f"{name}.compare: {compare!r} needs numbers as 'paper'")
    n_el = len(_flatten(paper)) if not baseline else len(source)
    if tol is not None:
        for part in ("abs", "rel"):
            v = getattr(tol, part)
            if isinstance(v, tuple) and len(v) != n_el:
                raise InputError(f"{name}.tolerance.{part}: expected {n_el} entries, one per element")
        if isinstance(tol.sd, tuple) and len(tol.sd) != n_el:
            raise InputError(f"{name}.tolerance.sd: expected {n_el} entries, one per element")
        if isinstance(tol.sd, str) and tol.sd and n_el > 1:
            raise InputError(f"{name}.tolerance.sd: give one standard deviation per element (a list)")
    if isinstance(compare, tuple) and len(compare) != n_el:
        raise InputError(f"{name}.compare: expected {n_el} entries, one per element")
    rng = d.get("range")
    if rng is not None:
        if not (isinstance(rng, list) and len(rng) == 2 and all(_is_number(x) for x in rng) and rng[0] < rng[1]):
            raise InputError(f"{name}.range: expected [low, high] with low < high, got {rng!r}")
        rng = (float(rng[0]), float(rng[1]))
    power = _str(d, "power", name, required=False)
    if power and (fixed or tol is None):
        raise InputError(f"{name}.power: only a claim judged against a tolerance can survive the power test")
    if power and (power.split(":", 1)[0] not in POWER_CATEGORIES or not power.split(":", 1)[1:] or
                  not power.split(":", 1)[1].strip()):
        raise InputError(f"{name}.power: expected 'CATEGORY: why' with CATEGORY one of {', '.join(POWER_CATEGORIES)}")
    inc = d.get("inconclusive")
    if inc is not None:
        if tol is None or tol.basis not in ("test", "binomial") or "within" in (compare if isinstance(compare, tuple) else (compare,)):
            raise InputError(f"{name}.inconclusive: only a one-sided test ('test' or 'binomial' basis, at_most/at_least) "
                             "can be inconclusive")
        inc = _number_or_list(inc, f"{name}.inconclusive")
        if isinstance(inc, tuple) and len(inc) != (len(_flatten(paper)) if not baseline else len(source)):
            raise InputError(f"{name}.inconclusive: expected one bound per element")
    evidence = _strs(d, "evidence", name, _EVIDENCE, "'results/tables/NAME.csv[?column=value&...]' or results/figures/NAME.png")
    if source and not fixed and not evidence:
        raise InputError(f"{name}: name the 'evidence' (tables or figures under results/) behind the value")
    return Claim(id=cid, section=_str(d, "section", name), location=_str(d, "location", name),
                 text=_str(d, "text", name), paper=paper, unit=_str(d, "unit", name, required=False),
                 equation=_str(d, "equation", name, required=False), source=source, tolerance=tol,
                 compare=compare, kind=kind, why=why,
                 explanation=_str(d, "explanation", name, required=False), baseline=baseline,
                 reading=_str(d, "reading", name, required=False), also=_strs(d, "also", name),
                 context=_strs(d, "context", name, _SOURCE, "'AREA:VALUE_ID'"), evidence=evidence,
                 reason=_str(d, "reason", name, required=False), range=rng, power=power, inconclusive=inc)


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


def _value_entry(values: dict[str, Any], source: str) -> tuple[Any, str] | None:
    if source not in values:
        return None
    entry = values[source]
    if isinstance(entry, dict) and "value" in entry:
        return entry["value"], str(entry.get("note", "") or "")
    return entry, ""


_PLACEHOLDER = re.compile(r"\{([a-z0-9_]+:[A-Za-z0-9_.\-]+?)(?:\[(\d+)\])?(?:\|([^}]*))?\}")


def fill(text: str, values: dict[str, Any]) -> str:
    """``text`` with every ``{AREA:ID}``, ``{AREA:ID[i]}`` (element i of a list) and ``{AREA:ID|spec}`` replaced by the
    reproduced value (``spec``: a format spec such as ``.2f``, or ``pct`` / ``pct1`` / ``pct0``: times 100 with 1, 1
    or 0 decimals, or ``abs`` then a spec after a comma, e.g. ``abs,.1f``). An absent value shows as "—"."""
    def sub(m: re.Match) -> str:
        found = _value_entry(values, m.group(1))
        if found is None or found[0] is None:
            return "—"
        v = found[0]
        if m.group(2) is not None:
            if not isinstance(v, list) or int(m.group(2)) >= len(v):
                return "—"
            v = v[int(m.group(2))]
        spec = (m.group(3) or "").strip()
        if spec.startswith("abs"):
            v = abs(v) if _is_number(v) else v
            spec = spec[3:].lstrip(",")
        if not spec or not _is_number(v):
            return fmt_number(v)
        if spec.startswith("pct"):
            digits = int(spec[3:] or 1)
            return f"{100 * v:.{digits}f} %"
        try:
            return format(v, spec)
        except ValueError:
            return fmt_number(v)

    return _PLACEHOLDER.sub(sub, text)


def fmt_number(x: Any) -> str:
    """Short text of a reproduced number (4 significant digits) or list, for notes."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if _is_number(x):
        return f"{x:.4g}"
    if isinstance(x, list):
        return "[" + ", ".join(fmt_number(v) for v in x) + "]"
    return str(x)


def _reproduced(claim: Claim, values: dict[str, Any]) -> tuple[Any, str, str | None]:
    """(value or list of values, joined notes, the first absent source or None)."""
    vals, notes = [], []
    for s in claim.source:
        found = _value_entry(values, s)
        if found is None or found[0] is None:
            return None, "", s
        vals.append(found[0])
        if found[1] and found[1] not in notes:
            notes.append(found[1])
    if not claim.multi:
        return vals[0], notes[0] if notes else "", None
    return vals, "; ".join(notes), None


def _context(claim: Claim, values: dict[str, Any]) -> str:
    parts = []
    for s in claim.context:
        found = _value_entry(values, s)
        parts.append(f"{s.split(':', 1)[1]} = {fmt_number(found[0]) if found and found[0] is not None else '—'}")
    return ("context: " + ", ".join(parts)) if parts else ""


def _effective(claim: Claim, values: dict[str, Any]) -> tuple[Claim, str, str | None]:
    """The claim with the tolerance it is judged by (``sd`` resolved), a note, and an error text (-> missing)."""
    tol = claim.tolerance
    if tol is None or not tol.sd:
        return claim, "", None
    sds = tol.sd if isinstance(tol.sd, tuple) else (tol.sd,)
    absv, notes = [], []
    for i, name in enumerate(sds):
        fixed = tol.part("abs", i)
        if not name:  # this element has no standard deviation: its fixed part alone
            absv.append(fixed)
            continue
        sd = _value_entry(values, name)
        if sd is None or not _is_number(sd[0]) or not math.isfinite(sd[0]) or sd[0] < 0:
            if not (fixed or tol.part("rel", i)):
                return claim, "", f"no standard deviation {name} for the tolerance in results/values/"
            # the stricter fixed part alone: a "reproduced" stays one when the sd arrives
            notes.append(f"no value {name}: judged by the fixed tolerance alone")
            absv.append(fixed)
        else:
            extra = tol.k * float(sd[0])
            absv.append(max(fixed, extra))
            notes.append(f"{tol.k:g} sd = {extra:.3g}" if tol.basis != "threshold" else
                         f"{tol.k:g} x {name.split(':', 1)[1]} = {extra:.3g}")
    new_abs = tuple(absv) if isinstance(tol.sd, tuple) else absv[0]
    note = "tolerance " + ", ".join(notes) if notes and all(n[0].isdigit() for n in notes) else "; ".join(notes)
    return replace(claim, tolerance=replace(tol, abs=new_abs)), note, None


def _reference(claim: Claim, values: dict[str, Any]) -> tuple[Any, str | None]:
    if not claim.baseline:
        return claim.paper, None
    vals = []
    for s in claim.baseline:
        found = _value_entry(values, s)
        if found is None or found[0] is None:
            return None, s
        vals.append(found[0])
    return (vals if claim.multi else vals[0]), None


def _elements_ok(claim: Claim, r: Any, ref: Any) -> tuple[bool, str]:
    """Element-wise comparison of the reproduced value with the reference (paper or baseline)."""
    if _shape(r) != _shape(ref):
        return False, f"shape {list(_shape(r))} differs from the reference's {list(_shape(ref))}"
    tol = claim.tolerance or Tolerance()
    ok = True
    for i, (p, x) in enumerate(zip(_flatten(ref), _flatten(r))):
        if isinstance(p, bool) or isinstance(x, bool):
            ok &= isinstance(p, bool) and isinstance(x, bool) and p == x
        elif isinstance(p, str) or isinstance(x, str):
            ok &= isinstance(p, str) and isinstance(x, str) and p.strip().lower() == x.strip().lower()
        else:
            if not math.isfinite(x):
                return False, "reproduced value is not finite"
            allowed = tol.allowed(p, i)
            cmp = claim.compare_at(i)
            excess = x - p if cmp == "at_most" else p - x if cmp == "at_least" else abs(x - p)
            ok &= excess <= allowed * (1 + 1e-12) + 1e-15
    return ok, ""


def _inconclusive(claim: Claim, r: Any, ref: Any) -> bool:
    """Every element that fails its one-sided tolerance still lies on the claim's side of its ``inconclusive``
    bound (the opposite test does not reject the claim either)."""
    tol = claim.tolerance or Tolerance()
    for i, (p, x) in enumerate(zip(_flatten(ref), _flatten(r))):
        if not (_is_number(p) and _is_number(x)):
            return False
        cmp = claim.compare_at(i)
        if _excess(cmp, x, p) <= tol.allowed(p, i) * (1 + 1e-12) + 1e-15:
            continue  # this element holds
        b = claim.inconclusive[i] if isinstance(claim.inconclusive, tuple) else claim.inconclusive
        if not ((cmp == "at_least" and x > b) or (cmp == "at_most" and x < b)):
            return False
    return True


def judge(claim: Claim, values: dict[str, Any]) -> Judgement:
    """Verdict of one claim against ``values`` = :func:`study.output.values.read_values` (``{"area:id": {...}}``)."""
    reproduced, vnote, absent = _reproduced(claim, values) if claim.source else (None, "", None)
    ctx = _context(claim, values)

    def note(*parts: str) -> str:
        return fill("; ".join(p for p in parts + (ctx,) if p), values)

    if claim.kind == "not reproducible":
        return Judgement(claim, reproduced, NOT_REPRODUCIBLE,
                         note(claim.why, f"simulated: {vnote}" if vnote and reproduced is not None else ""))
    if absent is not None:
        return Judgement(claim, None, MISSING, f"no value for {absent} in results/values/")
    if claim.kind == "by construction":
        return Judgement(claim, reproduced, BY_CONSTRUCTION, note(claim.why, vnote))
    if claim.kind == "erratum":
        return Judgement(claim, reproduced, ERRATUM, note(claim.why, vnote))
    if claim.kind == "beyond" and claim.tolerance is None and not claim.baseline and not _is_numeric(claim.paper):
        return Judgement(claim, reproduced, SHOWN, note(vnote))
    eff, tol_note, err = _effective(claim, values)
    if err:
        return Judgement(claim, reproduced, MISSING, err)
    ref, absent_base = _reference(claim, values)
    if absent_base is not None:
        return Judgement(claim, reproduced, MISSING, f"no value for the baseline {absent_base} in results/values/")
    ok, detail = _elements_ok(eff, reproduced, ref)
    head = ""
    if claim.baseline:
        rel = {"at_most": "≤", "at_least": "≥"}.get(claim.compare if isinstance(claim.compare, str) else "", "vs")
        head = f"{fmt_number(reproduced)} {rel} {fmt_number(ref)} (baseline {', '.join(claim.baseline)})"
    if ok:
        verdict = {"setting": SETTING, "verified": VERIFIED}.get(claim.kind, REPRODUCED)
        # a setting's ``why`` says why it is one (and what is found about it): shown in the note
        why = claim.why if claim.kind == "setting" else ""
        return Judgement(claim, reproduced, verdict, note(why, head, tol_note, vnote), ref if claim.baseline else None)
    why = fill(claim.explanation, values) or vnote or "no explanation recorded"
    if claim.inconclusive is not None and _inconclusive(eff, reproduced, ref):
        return Judgement(claim, reproduced, INCONCLUSIVE,
                         note("the one-sided test neither supports nor rejects it at its level", head, tol_note, why),
                         ref if claim.baseline else None)
    return Judgement(claim, reproduced, DIFFERS,
                     note(head + (" does not hold" if head else ""), detail, tol_note, why), ref if claim.baseline else None)


def judge_all(claims: list[Claim], values: dict[str, Any]) -> list[Judgement]:
    return [judge(c, values) for c in claims]


def one_line_reason(j: Judgement, values: dict[str, Any] | None = None) -> str:
    """The claim's ``reason`` (placeholders filled from ``values``), else the first clause of its note (for the list
    of differences)."""
    if j.claim.reason:
        return fill(j.claim.reason, values or {})
    text = j.claim.explanation or j.note
    cut = re.split(r"(?<=[a-z0-9)\]])[.;] ", text, maxsplit=1)[0]
    return cut.rstrip(".;") if len(cut) <= 240 else cut[:237].rstrip() + "..."


def _check_movable(claim: Claim) -> None:
    """Refuse a claim whose verdict no value changes (the flip and power tests move reproduced values)."""
    if claim.fixed or not claim.source:
        raise InputError(f"claim {claim.id!r}: a fixed verdict ({claim.kind}) has no value to move")


def _reproduced_and_reference(claim: Claim, values: dict[str, Any]) -> tuple[Any, Any]:
    """The claim's reproduced value and its reference (paper or baseline); an absent one is an error."""
    reproduced, _, absent = _reproduced(claim, values)
    ref, absent_base = _reference(claim, values)
    if absent or absent_base:
        raise InputError(f"claim {claim.id!r}: no value for {absent or absent_base}")
    return reproduced, ref


def flipped_values(claim: Claim, values: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """Copies of ``values`` in which one element of the claim's reproduced value lies just outside its tolerance.

    One copy per element (a list value or a list of sources): numbers move to ``reference + allowed + delta``
    (``compare = "at_most"``), ``reference - allowed - delta`` (``"at_least"``) or the nearer of the two
    (``"within"``); bools are negated, strings changed. ``delta`` is 1e-6 of the scale. Returns
    ``[(description, values), ...]``. Raises :class:`InputError` when the value just outside lies outside the
    claim's physically possible ``range``: the tolerance admits every possible value, so the check cannot fail.
    """
    _check_movable(claim)
    eff, _, err = _effective(claim, values)
    if err:
        raise InputError(f"claim {claim.id!r}: {err}")
    reproduced, ref = _reproduced_and_reference(claim, values)
    tol = eff.tolerance or Tolerance()
    out = []
    refs = _flatten(ref)
    for i, p in enumerate(refs):
        if isinstance(p, bool):
            new: Any = not p
        elif isinstance(p, str):
            new = p + " (changed)"
        else:
            allowed = tol.allowed(p, i)
            delta = 1e-6 * max(allowed, abs(p), 1e-3)
            cmp = eff.compare_at(i)
            up, down = p + allowed + delta, p - allowed - delta
            if cmp == "at_most":
                new = up
            elif cmp == "at_least":
                new = down
            else:
                lo_ok = claim.range is None or claim.range[0] <= down
                new = down if lo_ok else up
            if claim.range is not None and not (claim.range[0] <= new <= claim.range[1]):
                raise InputError(f"claim {claim.id!r}: element {i}: the value just outside the tolerance ({new:.6g}) "
                                 f"lies outside the possible range {list(claim.range)}: the check cannot fail")
        v2 = copy.deepcopy(values)
        _set_element(claim, v2, i, new)
        out.append((f"element {i} -> {new!r}", v2))
    return out


def _set_element(claim: Claim, values: dict[str, Any], i: int, new: Any) -> None:
    """Put ``new`` as element ``i`` of the claim's reproduced value (flat index) into ``values``."""
    if claim.multi:
        src, j = claim.source[i], None
    else:
        src, j = claim.source[0], i
    entry = values[src]
    if not (isinstance(entry, dict) and "value" in entry):
        entry = {"value": entry, "note": ""}
        values[src] = entry
    v = entry["value"]
    if j is None or not isinstance(v, list):
        entry["value"] = new
        return
    flat = _flatten(v)
    flat[j] = new
    entry["value"] = _unflatten(flat, v)


def _unflatten(flat: list, like: Any) -> Any:
    it = iter(flat)

    def build(x: Any) -> Any:
        return [build(v) for v in x] if isinstance(x, list) else next(it)

    return build(like)


# ------------------------------------------------------------------------------------ margins and power
@dataclass(frozen=True)
class Margin:
    """How far inside (positive) or outside (negative) its tolerance a judged element lies.

    ``value = (allowed - excess) / scale`` where ``excess`` is the deviation the verdict asks about (``|x - ref|``,
    ``x - ref`` for ``at_most``, ``ref - x`` for ``at_least``), ``allowed`` the tolerance and ``scale`` the tolerance
    itself (``unit = "tol"``), or, for a bare bound (zero tolerance), ``|ref|`` (``unit = "ref"``) or 1 (``unit =
    ""``, the claim's unit, when the reference is zero too). So ``+0.6 tol`` is 0.6 tolerances inside, ``-0.2 tol``
    0.2 tolerances outside, ``+35 % of ref`` a one-sided bound met by 35 % of the reference.
    """

    value: float
    unit: str
    element: int

    def text(self) -> str:
        if self.value == 0:
            return "0"  # on the reference (counts and settings) or on a bare bound
        if self.unit == "tol":
            return f"{self.value:+.2f} tol"
        if self.unit == "ref":
            return f"{100 * self.value:+.0f} % of ref"
        return f"{self.value:+.3g}"


def _excess(cmp: str, x: float, p: float) -> float:
    return x - p if cmp == "at_most" else p - x if cmp == "at_least" else abs(x - p)


def margins(claim: Claim, values: dict[str, Any]) -> list[Margin]:
    """The :class:`Margin` of every numeric element of a judged claim (empty for fixed verdicts, absent values,
    bools and strings)."""
    if claim.fixed or not claim.source or claim.tolerance is None:
        return []
    eff, _, err = _effective(claim, values)
    reproduced, _, absent = _reproduced(claim, values)
    ref, absent_base = _reference(claim, values)
    if err or absent or absent_base or _shape(reproduced) != _shape(ref):
        return []
    tol = eff.tolerance or Tolerance()
    out = []
    for i, (p, x) in enumerate(zip(_flatten(ref), _flatten(reproduced))):
        if not (_is_number(p) and _is_number(x)) or not math.isfinite(x):
            continue
        allowed = tol.allowed(p, i)
        ex = _excess(eff.compare_at(i), x, p)
        if allowed > 0:
            out.append(Margin((allowed - ex) / allowed, "tol", i))
        elif p != 0:
            out.append(Margin(-ex / abs(p), "ref", i))
        else:
            out.append(Margin(-ex, "", i))
    return out


def worst_margin(claim: Claim, values: dict[str, Any]) -> Margin | None:
    """The element closest to (or furthest beyond) its tolerance's edge, or None when nothing numeric is judged."""
    ms = margins(claim, values)
    if not ms:
        return None

    def key(m: Margin) -> tuple[int, float]:
        # outside first, then the smallest margin (tolerance units and fractions of the reference alike)
        return (0 if m.value < 0 else 1, m.value)

    return min(ms, key=key)


def is_count(claim: Claim) -> bool:
    return claim.tolerance is not None and claim.tolerance.basis == "count"


def defect_values(claim: Claim, values: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """A copy of ``values`` in which every numeric element of the claim's reproduced value is moved by a plausible
    defect, towards failing: one unit for a count (``basis = "count"``), else the larger of :data:`DEFECT_REL` of
    the value and :data:`DEFECT_SD` of the claim's own standard deviations
    (``tolerance.sd``). ``at_most`` moves up, ``at_least`` down, ``within`` away from the reference (up when equal),
    kept inside the claim's ``range``. Bools and strings are left alone. Returns ``(description, values)``; the
    power test (``tests/output/test_claims_power.py``) asserts the verdict then flips, or that the claim's
    ``power`` says why it does not."""
    _check_movable(claim)
    reproduced, ref = _reproduced_and_reference(claim, values)
    tol = claim.tolerance or Tolerance()
    sds = tol.sd if isinstance(tol.sd, tuple) else (tol.sd,) * len(_flatten(ref))
    v2 = copy.deepcopy(values)
    moved = []
    for i, (p, x) in enumerate(zip(_flatten(ref), _flatten(reproduced))):
        if not (_is_number(p) and _is_number(x)):
            continue
        if is_count(claim):
            d = 1.0
        else:
            d = DEFECT_REL * abs(x)
            sd = _value_entry(values, sds[i]) if i < len(sds) and sds[i] else None
            if sd is not None and _is_number(sd[0]) and math.isfinite(sd[0]):
                d = max(d, DEFECT_SD * abs(float(sd[0])))
        cmp = claim.compare_at(i)
        sign = 1.0 if cmp == "at_most" else -1.0 if cmp == "at_least" else (1.0 if x >= p else -1.0)
        new = x + sign * d
        if claim.range is not None and not (claim.range[0] <= new <= claim.range[1]):
            if cmp == "within":
                new = x - sign * d  # away from the reference the other way
            new = min(max(new, claim.range[0]), claim.range[1])
        if isinstance(x, int) and is_count(claim):
            new = int(round(new))
        _set_element(claim, v2, i, new)
        moved.append(f"element {i}: {fmt_number(x)} -> {fmt_number(new)}")
    if not moved:
        raise InputError(f"claim {claim.id!r}: no numeric element to move")
    return "; ".join(moved), v2
