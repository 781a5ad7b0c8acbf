"""SIGINT and SIGTERM at every state of a ``study`` run (issue 16 item 4, issue 18 item 12): one line on stderr, exit
130 / 143, nothing left behind; after the output folder is in place, the run is done (exit 0, the complete set).

The tests wait for a state, never for a time, so they hold on a busy machine: the package's handlers installed
(``SigCgt`` in ``/proc/PID/status`` shows SIGTERM caught: Python never catches it by itself), the first rendered view
in the temporary folder, the output folder in place.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from study.geometry.camera import C1, look_at
from study.io import MANIFEST

STUDY = shutil.which("study", path=str(Path(sys.executable).parent)) or shutil.which("study")
ENV = dict(os.environ, PYOPENGL_PLATFORM="egl")
ENV.pop("STUDY_DEBUG", None)
R1, T1 = look_at([600.0, -700.0, 2600.0], [0.0, 0.0, 0.0], up=(0.0, 1.0, 0.0))
LINE = {signal.SIGINT: (130, "study: interrupted\n"), signal.SIGTERM: (143, "study: terminated\n")}
pytestmark = pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc (Linux)")


def _spec(tmp_path, n):
    p = tmp_path / "in.json"
    p.write_text(json.dumps({"image_size": [768, 576], "camera": C1.as_dict(), "rectangle": {"a": 300.0, "b": 200.0},
                             "poses": [{"R": R1.tolist(), "t": T1.tolist()}] * n}))
    return p


def _start(*args):
    return subprocess.Popen([STUDY, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV, start_new_session=True)


def _caught(pid: int) -> int:
    """The mask of signals the process has handlers for (0 once it has exited)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return int(line.split()[1], 16)
    except (OSError, ValueError):
        pass
    return 0


def _wait_for(state, proc, what: str) -> bool:
    """Poll until ``state()`` holds (True) or the process has ended (False). The deadline only stops a hung run."""
    deadline = time.monotonic() + 600
    while not state():
        if proc.poll() is not None:
            return False
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"never reached: {what}")
        time.sleep(0.002)
    return True


def _render_or_skip(proc, se):
    if proc.returncode == 2 and "opengl" in se.lower():
        pytest.skip(se)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_from_the_first_line_on_is_one_line_and_leaves_nothing(tmp_path, sig):
    """Sent as soon as the package's first line has run (before main, in the middle of the imports, as early as a
    state can be seen): no traceback, the convention's status."""
    spec = _spec(tmp_path, 400)
    proc = _start("render-views", spec, "--out", tmp_path / "o")
    reached = _wait_for(lambda: _caught(proc.pid) & (1 << (signal.SIGTERM - 1)), proc, "handlers installed")
    os.killpg(proc.pid, sig)
    so, se = proc.communicate(timeout=600)
    _render_or_skip(proc, se)
    assert reached, (proc.returncode, se)
    assert (proc.returncode, se) == LINE[sig] and so == ""
    assert os.listdir(tmp_path) == ["in.json"]


@pytest.mark.render
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_views_are_written_leaves_nothing(tmp_path, sig):
    spec = _spec(tmp_path, 400)
    out = tmp_path / "o"
    proc = _start("render-views", spec, "--out", out)
    first = lambda: any(tmp_path.glob(".o.*.tmp/view_000.png"))  # noqa: E731 - the first output file
    reached = _wait_for(first, proc, "the first rendered view")
    os.killpg(proc.pid, sig)  # as Ctrl-C does: the whole process group
    so, se = proc.communicate(timeout=600)
    _render_or_skip(proc, se)
    assert reached, (proc.returncode, se)
    assert (proc.returncode, se) == LINE[sig]
    assert not out.exists() and os.listdir(tmp_path) == ["in.json"]


@pytest.mark.render
def test_a_signal_after_the_folder_is_in_place_changes_nothing(tmp_path):
    spec = _spec(tmp_path, 3)
    out = tmp_path / "o"
    proc = _start("render-views", spec, "--out", out)
    reached = _wait_for(out.exists, proc, "the output folder in place")
    if reached:
        os.killpg(proc.pid, signal.SIGINT)
    so, se = proc.communicate(timeout=600)
    _render_or_skip(proc, se)
    assert proc.returncode == 0 and se == "" and len(json.loads(so)["views"]) == 3, (proc.returncode, se)
    assert sorted(os.listdir(out)) == [MANIFEST, "truth.json", "view_000.png", "view_001.png", "view_002.png"]
    assert sorted(os.listdir(tmp_path)) == ["in.json", "o"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_the_computation_before_any_output(tmp_path, sig):
    """``experiment`` (analytic observer, a control loop of many steps): interrupted once its progress line is on
    stderr; nothing written."""
    proc = subprocess.Popen([STUDY, "experiment", "2", "--observer", "analytic", "--out", str(tmp_path / "e")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                            start_new_session=True)
    line = proc.stderr.readline()  # the state: the run has started ("... self-calibration and control loop ...")
    assert line.startswith("study experiment 2:"), line
    os.killpg(proc.pid, sig)
    so, se = proc.communicate(timeout=600)
    if proc.returncode == 0:  # the run ended before the signal: then its folder is complete
        assert (tmp_path / "e" / "summary.json").exists()
        pytest.skip("the run finished before the signal")
    assert (proc.returncode, se) == LINE[sig] and so == ""
    assert os.listdir(tmp_path) == []
