"""make's module dependencies are generated from the imports (mk/deps.py -> mk/deps.mk) and are complete.

The truth the generated rules are checked against is independent of mk/deps.py: the standard library's
``modulefinder`` (which follows every import in a script's byte code, function-local ones included).
"""
from __future__ import annotations

import functools
import modulefinder
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "scripts").glob("*.py"))
MODULE_FILES = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "study").rglob("*.py"))


@functools.lru_cache(maxsize=None)
def closure_by_modulefinder(script: Path) -> frozenset[str]:
    """Repository-relative paths of the study modules a script imports (directly or not), per modulefinder."""
    finder = modulefinder.ModuleFinder(path=[str(ROOT)])  # study only: other imports are not followed
    finder.run_script(str(script))
    out = set()
    for name, mod in finder.modules.items():
        if (name == "study" or name.startswith("study.")) and mod.__file__:
            out.add(Path(mod.__file__).resolve().relative_to(ROOT).as_posix())
    return frozenset(out)


def generated_deps(text: str) -> dict[str, set[str]]:
    out = {}
    for line in text.splitlines():
        m = re.match(r"DEPS_(scripts/\S+) := ?(.*)$", line)
        if m:
            out[m.group(1)] = set(m.group(2).split())
    return out


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> str:
    """What mk/deps.py writes now."""
    out = tmp_path_factory.mktemp("deps") / "deps.mk"
    subprocess.run([sys.executable, str(ROOT / "mk" / "deps.py"), str(out)], check=True)
    return out.read_text()


def test_committed_deps_mk_is_current(generated):
    """mk/deps.mk in the repository is what mk/deps.py writes now (make also regenerates it on any change)."""
    assert generated == (ROOT / "mk" / "deps.mk").read_text()


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_generated_deps_hold_every_imported_module(script, generated):
    deps = generated_deps(generated)[f"scripts/{script.name}"]
    missing = closure_by_modulefinder(script) - deps
    assert not missing, f"scripts/{script.name}: imports {sorted(missing)} but mk/deps.mk does not list them"


def _tree_copy(dst: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    for f in files:
        src = ROOT / f
        if src.is_file():
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / f)


def _stamp(root: Path, t_src: float, t_out: float) -> None:
    """Every source older than every result: a clone with every result up to date."""
    for p in root.rglob("*"):
        if p.is_file():
            rel = p.relative_to(root).as_posix()
            t = t_out if rel.startswith(("results/", "paper/REPORT.md")) or rel == "mk/deps.mk" else t_src
            os.utime(p, (t, t))


@pytest.mark.slow
def test_touching_a_module_reruns_every_script_that_imports_it(tmp_path):
    """In a copy with every result up to date, touching any study module makes ``make -n results report`` list
    every script whose import closure (per modulefinder) contains it; nothing is missing. A script listed
    although its closure lacks the module must be a consumer of another listed script's output."""
    root = tmp_path / "repo"
    _tree_copy(root)
    (root / ".venv" / "bin").mkdir(parents=True)  # setup's targets exist: the dry run lists only results
    py = root / ".venv" / "bin" / "python"
    py.symlink_to(sys.executable)
    (root / ".venv" / ".installed").write_text("")
    _stamp(root, 1_000_000_000.0, 1_000_000_100.0)
    os.utime(root / ".venv" / ".installed", (1_000_000_200.0, 1_000_000_200.0))
    env = dict(os.environ, MAKEFLAGS="")
    base = subprocess.run(["make", "-n", "--no-print-directory", "results", "report"], cwd=root, env=env,
                          capture_output=True, text=True)
    assert base.returncode == 0, base.stderr
    assert not re.findall(r"scripts/\w+\.py", base.stdout), f"not up to date before touching:\n{base.stdout[:2000]}"
    closures = {f"scripts/{s.name}": closure_by_modulefinder(s) for s in SCRIPTS}
    consumers = _consumers()
    t = 1_000_000_300.0
    for k, mod in enumerate(MODULE_FILES):
        t += 10
        os.utime(root / mod, (t, t))
        if k:  # mk/deps.mk is current (test_committed_deps_mk_is_current): skip its regeneration, 1.3 s CPU each
            os.utime(root / "mk" / "deps.mk", (t + 5, t + 5))
        run = subprocess.run(["make", "-n", "--no-print-directory", "results", "report"], cwd=root, env=env,
                             capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        if not k:  # the first touch: make regenerates mk/deps.mk from the imports before it plans anything
            assert (root / "mk" / "deps.mk").stat().st_mtime > t, "make did not regenerate mk/deps.mk"
        listed = set(re.findall(r"scripts/\w+\.py", run.stdout)) - {"scripts/check_sysdeps.sh"}
        expected = {s for s, c in closures.items() if mod in c and _has_rule(s)}
        assert expected <= listed, f"touching {mod} skips {sorted(expected - listed)}"
        extra = listed - expected
        assert extra <= consumers, f"touching {mod} reruns {sorted(extra - consumers)}, which do not depend on it"
        os.utime(root / mod, (1_000_000_000.0, 1_000_000_000.0))
        os.utime(root / "mk" / "deps.mk", (t + 5, t + 5))


def _consumers() -> set[str]:
    """Scripts whose make rule reads another rule's output (a results/ prerequisite): rerun downstream."""
    out = set()
    for mk in (ROOT / "mk").glob("*.mk"):
        text = mk.read_text().replace("\\\n", " ")
        for line in text.splitlines():
            m = re.search(r":\s*\$\(call py,(scripts/\w+\.py)\)(.*)$", line)
            if m and "results/" in m.group(2):
                out.add(m.group(1))
    out.add("scripts/report.py")  # the report reads every result
    return out


def _has_rule(script: str) -> bool:
    """Scripts that `make results report` runs (the report reads the CI references too; benchmarks are
    `make bench`'s; scripts/verify.py writes nothing: `make verify` and the end of `make reproduce` run it;
    scripts/dispatch_probe.py is `make portability`'s, whose table depends on the machine)."""
    name = Path(script).name
    return not name.startswith(("bench_", "run_figures", "verify", "dispatch_probe"))
