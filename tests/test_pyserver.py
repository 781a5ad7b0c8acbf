"""mk/pyserver.py: a script run as a fork of the server behaves as the same script run by its own interpreter
(output, exit status, arguments, directory, environment, result bytes), and a client falls back to a direct run
when the server cannot honour its start-up environment. The truth is the direct run of the same script."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SERVER = ROOT / "mk" / "pyserver.py"

SCRIPT = '''
import os, sys
import numpy as np
print("argv", sys.argv[1:], "name", __name__, "cwd", os.path.basename(os.getcwd()), "path0", os.path.basename(sys.path[0]))
print("env", os.environ.get("PYSERVER_TEST_VALUE"))
np.save("draw.npy", np.random.default_rng(int(sys.argv[1])).normal(size=5))
print("to stderr", file=sys.stderr)
sys.exit(int(sys.argv[2]))
'''


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    sock = tmp_path_factory.mktemp("pyserver") / "s.sock"
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, str(SERVER), "serve", str(sock)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120  # a state (the socket exists), bounded: a server that never binds fails
    while not sock.exists():
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "pyserver: no socket"
        time.sleep(0.05)
    yield sock
    proc.terminate()
    proc.wait(timeout=60)


def _run(cmd, cwd, env):
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_a_served_script_is_the_direct_run(server, tmp_path):
    (tmp_path / "work").mkdir()
    script = tmp_path / "work" / "s.py"
    script.write_text(SCRIPT)
    env = dict(os.environ, PYSERVER_TEST_VALUE="v1", STUDY_PYSERVER=str(server),
               STUDY_TIMING_LOG=str(tmp_path / "timing.jsonl"))
    served = _run([sys.executable, "-S", str(SERVER), "run", "s.py", "7", "3"], tmp_path / "work", env)
    served_draw = (tmp_path / "work" / "draw.npy").read_bytes()
    env_direct = {k: v for k, v in env.items() if k not in ("STUDY_PYSERVER", "STUDY_TIMING_LOG")}
    direct = _run([sys.executable, "s.py", "7", "3"], tmp_path / "work", env_direct)
    assert direct.returncode == 3 and served.returncode == 3
    assert served.stdout == direct.stdout and "argv ['7', '3'] name __main__ cwd work path0 work" in served.stdout
    assert "env v1" in served.stdout
    assert served.stderr == direct.stderr == "to stderr\n"
    assert (tmp_path / "work" / "draw.npy").read_bytes() == served_draw
    log = [json.loads(x) for x in (tmp_path / "timing.jsonl").read_text().splitlines()]
    assert len(log) == 1 and log[0]["cmd"] == "s.py 7 3" and log[0]["cpu_s"] >= 0


def test_an_exception_is_a_traceback_and_status_1(server, tmp_path):
    (tmp_path / "bad.py").write_text("raise ValueError('no good')\n")
    env = dict(os.environ, STUDY_PYSERVER=str(server))
    r = _run([sys.executable, "-S", str(SERVER), "run", "bad.py"], tmp_path, env)
    assert r.returncode == 1 and "Traceback" in r.stderr and "ValueError: no good" in r.stderr


def test_another_startup_environment_runs_directly(server, tmp_path):
    # PYTHONHASHSEED is fixed when an interpreter starts: a fork of the server cannot take the client's, so the
    # client runs the script itself; the truth is the string hash of an interpreter started with that seed
    (tmp_path / "h.py").write_text("import os; print(os.environ['PYTHONHASHSEED'], hash('pyserver'))\n")
    seed = "1" if os.environ.get("PYTHONHASHSEED") != "1" else "2"
    env = dict(os.environ, STUDY_PYSERVER=str(server), PYTHONHASHSEED=seed)
    r = _run([sys.executable, "-S", str(SERVER), "run", "h.py"], tmp_path, env)
    want = _run([sys.executable, "-c", "print(hash('pyserver'))"], tmp_path, env).stdout.strip()
    assert r.returncode == 0 and r.stdout.split() == [seed, want]


def test_without_a_server_the_client_is_the_interpreter(tmp_path):
    (tmp_path / "e.py").write_text("import sys; print('alone', sys.argv[1:]); sys.exit(4)\n")
    env = {k: v for k, v in os.environ.items() if k != "STUDY_PYSERVER"}
    r = _run([sys.executable, "-S", str(SERVER), "run", "e.py", "x"], tmp_path, env)
    assert r.returncode == 4 and r.stdout == "alone ['x']\n"
