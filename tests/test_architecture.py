"""The package's architecture, read from its import graph with ``ast`` (function-local imports included).

Layers, lowest first: the base modules (``study``, ``study.errors``, ``study.io``, ``study.signals``), ``study.geometry`` (pure
estimators), ``study.control`` (the Sec. V law), ``study.world`` (specs, rendering, features, observers, robot),
``study.experiments`` (studies and the two experiments), ``study.output`` (figures, values, claims, report),
``study.cli`` (the command). A module may import its own layer and the layers below it; ``scripts/`` may import
anything but the CLI; function-local imports of study modules are allowed in the CLI only (start-up time); and
the graph has no cycle.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RANK = {"base": 0, "geometry": 1, "control": 2, "world": 3, "experiments": 4, "output": 5, "cli": 6}
BASE = {"study", "study.errors", "study.io", "study.signals"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer(mod: str) -> str:
    if mod in BASE:
        return "base"
    if mod == "study.__main__":  # ``python -m study``: the command's entry point
        return "cli"
    if mod == "study.control":
        return "control"
    parts = mod.split(".")
    if len(parts) >= 2 and parts[1] in RANK:
        return parts[1]
    raise AssertionError(f"{mod}: not in any layer (a new top-level module? put it in a subpackage)")


def resolve(name: str) -> str | None:
    """The study module (file) an imported name refers to, or None if it is not a study module."""
    if name.split(".")[0] != "study":
        return None
    parts = name.split(".")
    while parts:
        base = ROOT.joinpath(*parts)
        if base.with_suffix(".py").is_file() or (base / "__init__.py").is_file():
            return ".".join(parts)
        parts = parts[:-1]
    return None


def edges(path: Path) -> list[tuple[str, int, bool]]:
    """``(imported study module, line, function-local?)`` for every import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    local_nodes = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            local_nodes.update(id(n) for n in ast.walk(node) if n is not node)
    out = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        for n in names:
            target = resolve(n)
            if target is not None:
                out.append((target, node.lineno, id(node) in local_nodes))
    # "from study.geometry import so3" yields study.geometry and study.geometry.so3: keep the most specific
    return sorted(set(out))


MODULES = {module_name(p): p for p in sorted((ROOT / "study").rglob("*.py"))}
SCRIPTS = sorted((ROOT / "scripts").glob("*.py"))


def test_every_module_is_in_a_layer():
    for mod in MODULES:
        layer(mod)


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_imports_point_down_the_layers(mod):
    here = layer(mod)
    for target, line, local in edges(MODULES[mod]):
        there = layer(target)
        assert RANK[there] <= RANK[here], (f"{MODULES[mod].relative_to(ROOT)}:{line}: {mod} ({here}) imports "
                                           f"{target} ({there}), a higher layer")
        if local and here != "cli" and target != mod:
            raise AssertionError(f"{MODULES[mod].relative_to(ROOT)}:{line}: function-local import of {target} "
                                 "(only the CLI may import study modules inside functions)")


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_scripts_never_import_the_cli(script):
    for target, line, _ in edges(script):
        assert layer(target) != "cli", f"scripts/{script.name}:{line} imports {target}: scripts never import the CLI"


def test_the_import_graph_has_no_cycle():
    graph = {m: {t for t, _, _ in edges(p) if t != m} for m, p in MODULES.items()}
    # a package's __init__ is imported by its submodules' importers; count only explicit edges
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                cycle = stack[stack.index(t):] + [t]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if state.get(t) is None:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if state.get(m) is None:
            visit(m)


def test_the_checker_sees_a_violation(tmp_path):
    """The rules can fail: a geometry module importing the world, inside a function, is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from study.world.render import Renderer\n    return Renderer\n")
    (target, line, local), = [e for e in edges(bad) if e[0] == "study.world.render"]
    assert (target, line, local) == ("study.world.render", 2, True)
    assert RANK[layer(target)] > RANK[layer("study.geometry.pose")]
