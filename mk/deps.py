#!/usr/bin/env python3
"""Write mk/deps.mk: the prerequisites of every ``scripts/*.py`` from its import closure.

For each script, every ``study`` module it imports, directly or through other ``study`` modules, is a
prerequisite (function-local imports included, and every package ``__init__.py`` on the way, since importing
``study.world.render`` runs ``study/__init__.py`` and ``study/world/__init__.py``). The scene specs a closure
names in a string literal (``"scenes/NAME.toml"`` or a bare shipped spec name such as ``"experiment1"``) are
prerequisites too. The result is one make variable per script::

    DEPS_scripts/NAME.py := study/__init__.py study/errors.py ... scenes/calibration_c1.toml

which the rules of ``mk/*.mk`` use through ``$(call py,scripts/NAME.py)`` (the script and its closure).
Pure standard library (``ast``): runs before the virtual environment exists. Usage: ``python3 mk/deps.py [OUT]``.
"""
from __future__ import annotations

import ast
import os
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "study"
_SCENE_PATH = re.compile(r"(?:[\w./-]*/)?scenes/([A-Za-z0-9_]+)\.toml")
_SPEC_CONSTANT = re.compile(r"SPECS?$")


def module_file(name: str) -> Path | None:
    """The file of module ``name`` (``study.world.render`` -> ``study/world/render.py``), or None."""
    parts = name.split(".")
    base = ROOT.joinpath(*parts)
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def _packages(name: str) -> list[Path]:
    """The ``__init__.py`` of every package that importing ``name`` executes."""
    parts = name.split(".")
    out = []
    for i in range(1, len(parts)):
        init = ROOT.joinpath(*parts[:i], "__init__.py")
        if init.is_file():
            out.append(init)
    return out


def imports_of(path: Path, tree: ast.AST | None = None) -> set[str]:
    """Every ``study`` module ``path`` imports, anywhere in the file (function-local imports included)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path)) if tree is None else tree
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == PACKAGE)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] != PACKAGE:
                continue
            found.add(node.module)
            for a in node.names:  # "from study.geometry import so3" imports the submodule study.geometry.so3
                if module_file(f"{node.module}.{a.name}") is not None:
                    found.add(f"{node.module}.{a.name}")
    return found


def scene_refs(tree: ast.AST, stems: set[str]) -> set[str]:
    """Shipped scene specs a file names: a string literal that is a path ``.../scenes/NAME.toml``, or a bare
    spec name ``NAME`` passed as a call argument, a parameter default, or in a constant named ``*_SPEC(S)``
    (not in docstrings, comparisons or tuples of kind names)."""
    bare: list[ast.AST] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            bare += list(node.args) + [k.value for k in node.keywords]
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            bare += list(node.args.defaults) + [d for d in node.args.kw_defaults if d is not None]
        elif isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and _SPEC_CONSTANT.search(t.id)
                                                  for t in node.targets):
            bare += list(ast.walk(node.value))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = _SCENE_PATH.fullmatch(node.value)
            if m and m.group(1) in stems:
                out.add(m.group(1))
    out |= {n.value for n in bare if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value in stems}
    return out


_PARSED: dict[Path, tuple[set[str], set[str]]] = {}


def _parsed(f: Path, stems: set[str]) -> tuple[set[str], set[str]]:
    """``(imported study modules, named scene stems)`` of one file, parsed once."""
    if f not in _PARSED:
        tree = ast.parse(f.read_text(encoding="utf-8"), str(f))
        _PARSED[f] = (imports_of(f, tree), scene_refs(tree, stems))
    return _PARSED[f]


def closure(script: Path, stems: set[str]) -> tuple[list[Path], list[str]]:
    """``(study files, scene stems)`` of a script's import closure, sorted."""
    todo = [script]
    files: set[Path] = set()
    scenes: set[str] = set()
    seen: set[Path] = set()
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        names, refs = _parsed(f, stems)
        scenes |= refs
        for name in names:
            target = module_file(name)
            for p in _packages(name) + ([target] if target is not None else []):
                if p not in files:
                    files.add(p)
                    todo.append(p)
    return sorted(files), sorted(scenes)


def render() -> str:
    stems = {p.stem for p in (ROOT / "scenes").glob("*.toml")}
    lines = ["# Generated by mk/deps.py from the import closure of every scripts/*.py (function-local imports",
             "# included) and the scene specs the closure names; do not edit (make regenerates it).", ""]
    for script in sorted((ROOT / "scripts").glob("*.py")):
        files, scenes = closure(script, stems)
        deps = [p.relative_to(ROOT).as_posix() for p in files] + [f"scenes/{s}.toml" for s in scenes]
        lines.append(f"DEPS_scripts/{script.name} := " + " ".join(deps))
    return "\n".join(lines) + "\n"


def main(argv: list[str]) -> int:
    out = Path(argv[1]) if len(argv) > 1 else ROOT / "mk" / "deps.mk"
    text = render()
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
