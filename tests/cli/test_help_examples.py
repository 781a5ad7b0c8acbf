"""Every example the package prints runs as printed: each command's ``--help`` examples and the README's console
blocks are pasted into bash (``$ `` lines, with their ``<<'EOF'`` input), in one folder holding OpenCV's sample
photographs left01..left09.jpg (mvtb-data, the test extra), and every command's stdout validates against the one
output schema (study/schemas/output.schema.json); the corners of every JSON example run counter-clockwise on screen,
as the text says."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from study.cli.main import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[2]
#: The order the examples run in: render-views makes the views that detect-rectangle's and calibrate's examples
#: read; calibrate-images' first example writes the camera.yml its second reads. Other commands follow.
ORDER = ["render-views", "detect-rectangle", "calibrate", "calibrate-images", "camera-pose", "line-pose", "plane-pose",
         "cuboid-pose", "experiment"]


def examples(text: str) -> list[str]:
    """The shell snippets of a help text or README block: each ``$ `` line, with its here-document up to ``EOF``."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        if lines[i].startswith("$ "):
            block = [lines[i][2:]]
            if "<<'EOF'" in lines[i]:
                while lines[i] != "EOF":
                    i += 1
                    block.append(lines[i])
            out.append("\n".join(block))
        i += 1
    return out


def help_text(command: str) -> str:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, __import__("argparse")._SubParsersAction))
    return sub.choices[command].format_help()


def readme_examples() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return [s for block in re.findall(r"```console\n(.*?)```", text, re.S) for s in examples(block)]


def commands_in_order() -> list[str]:
    return [c for c in ORDER if c in COMMANDS] + sorted(set(COMMANDS) - set(ORDER))


def _corner_lists(obj):
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k in ("corners", "corners1", "corners2"):
                yield np.asarray(v, dtype=float)
            else:
                yield from _corner_lists(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _corner_lists(v)


def signed_area(c: np.ndarray) -> float:
    return 0.5 * float(np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1]))


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_command_shows_a_runnable_example(command):
    snippets = examples(help_text(command))
    assert snippets and all(f"study {command}" in s or s.startswith("study ") for s in snippets), command
    assert any(re.search(rf"\bstudy {re.escape(command)}\b", s) for s in snippets), command
    for s in snippets:
        assert "..." not in s and "3x3" not in s, f"{command}: a placeholder in an example: {s[:80]}"


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_example_corners_run_counter_clockwise(command):
    """P1..P4 counter-clockwise on screen seen from the front: negative signed area in (u, v) with v down."""
    for s in examples(help_text(command)):
        if "<<'EOF'" not in s:
            continue
        doc = json.loads(s.split("\n", 1)[1].rsplit("\nEOF", 1)[0])
        for c in _corner_lists(doc):
            assert signed_area(c) < 0, f"{command}: corners {c.tolist()} run clockwise"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """A folder with OpenCV's photographs left01..09.jpg and the shipped examples/; ``study`` is on the PATH of
    :func:`_run` (a shim for this interpreter in the folder's ``.bin``)."""
    from study.experiments.real_study import image_dir

    work = tmp_path_factory.mktemp("examples")
    for k in range(1, 10):
        shutil.copy(image_dir() / f"left0{k}.jpg", work)
    shutil.copytree(ROOT / "examples", work / "examples")
    (work / ".bin").mkdir()
    for name, cmd in (("study", f'"{sys.executable}" -m study'), ("python", f'"{sys.executable}"')):
        shim = work / ".bin" / name
        shim.write_text(f'#!/bin/sh\nexec {cmd} "$@"\n')
        shim.chmod(0o755)
    return work


def _run(snippet: str, work: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYOPENGL_PLATFORM=os.environ.get("PYOPENGL_PLATFORM", "egl"), MPLBACKEND="Agg")
    env["PATH"] = f"{work / '.bin'}{os.pathsep}{env['PATH']}"
    return subprocess.run(["bash", "-e", "-o", "pipefail", "-c", snippet], cwd=work, env=env, capture_output=True,
                          text=True, timeout=600)


def _check(snippet: str, p: subprocess.CompletedProcess, check_output) -> None:
    assert p.returncode == 0, f"{snippet[:120]}\n-> exit {p.returncode}: {p.stderr[-800:]}"
    commands = re.findall(r"\bstudy ([a-z-]+)", snippet)
    if not commands:  # a library script (python examples/...): tests/test_examples.py checks its answers
        return
    obj = check_output(commands[-1], p.stdout, compact="--json-indent" not in snippet)
    assert not any("clockwise" in w for w in obj.get("warnings", [])), obj["warnings"]


@pytest.mark.render
def test_every_help_and_readme_example_runs_as_printed(workdir, check_output):
    ran = []
    for command in commands_in_order():
        for snippet in examples(help_text(command)):
            p = _run(snippet, workdir)
            if p.returncode == 2 and "opengl" in p.stderr.lower():
                pytest.skip(p.stderr)
            _check(snippet, p, check_output)
            ran.append(snippet)
    for snippet in readme_examples():
        _check(snippet, _run(snippet, workdir), check_output)
        ran.append(snippet)
    assert len(ran) >= len(COMMANDS) + len(readme_examples())
    # the chains the examples show: render-views -> detect-rectangle -> calibrate recovers C1 (the views are exact
    # renders: within a few per cent), calibrate reads truth.json's exact corners (to rounding)
    det = _run("study detect-rectangle views/view_*.png | study calibrate - --model 4 --per-view", workdir)
    res = check_output("calibrate", det.stdout)
    assert abs(res["kx"] / 2499.9 - 1) < 0.05 and abs(res["ky"] / 2364.1 - 1) < 0.05
    assert [v["image"] for v in res["views"]] == [f"view_{i:03d}.png" for i in range(4)]
    exact = check_output("calibrate", _run("study calibrate views/truth.json --model 4", workdir).stdout)
    assert np.allclose([exact[k] for k in ("kx", "ky", "u0", "v0")], [2499.9, 2364.1, 367.4, 285.2], rtol=1e-6)
