#!/usr/bin/env python3
"""A fork server for the study scripts of `make reproduce`: the libraries are imported once, each script runs in a
fresh fork of that process (issue 20: a study script spent about 1 s of CPU importing numpy, scipy, pandas, OpenCV
and the package before its first line, ~25 scripts per run).

``pyserver.py serve SOCKET`` imports :data:`PRELOAD` and answers on the Unix socket SOCKET until it is killed.
``pyserver.py run SCRIPT ARGS...`` (what the study recipes call, as ``$(RUN_PY)``) sends the script, its arguments,
the working directory, the whole environment, its niceness and its standard streams (the file descriptors
themselves) to the server named by ``STUDY_PYSERVER``; the server forks, the child takes them over and runs the
script as ``python SCRIPT ARGS...`` would (``runpy``, ``__name__ == "__main__"``, ``sys.argv``, ``sys.path[0]`` the
script's folder, exit status from ``SystemExit``, a traceback and status 1 for an exception); the client exits with
the child's status. Without a server (``STUDY_PYSERVER`` unset, or nothing answering) the client replaces itself
by ``python SCRIPT ARGS...``: the same command as before, so every target also runs alone.

The bytes a script writes do not depend on the route: the child has the script's own environment, and what is
preloaded is only imported (no random state, no cache filled). Libraries that read the environment when they
are imported (OpenBLAS, numpy's CPU dispatch, OpenCV's) see the server's, which `make reproduce` starts with the
studies' pinned environment. With ``STUDY_TIMING_LOG`` set (`make runtime`), the client appends the child's CPU
time to that log as a line of mk/timed_shell.py's format (the recipe line itself counts only the client's).
Standard library only on the client side.
"""
from __future__ import annotations

import io
import json
import os
import selectors
import signal
import socket
import sys
import time

#: environment variables read when the interpreter or a preloaded library starts: a client whose values differ from
#: the server's runs its script directly
STARTUP_ENV = ("PYTHONHASHSEED", "PYTHONPATH", "PYTHONIOENCODING", "OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS",
               "OMP_NUM_THREADS", "MKL_NUM_THREADS", "NPY_DISABLE_CPU_FEATURES", "OPENCV_CPU_DISABLE",
               "OPENCV_FOR_THREADS_NUM", "MPLBACKEND")
#: what the server imports before it forks (no renderer: an EGL context must not be shared by forks)
PRELOAD = ("numpy", "scipy.linalg", "scipy.optimize", "scipy.spatial.transform", "scipy.stats", "pandas", "cv2",
           "study.io", "study.output.values", "study.geometry.calibration", "study.geometry.refine",
           "study.geometry.pose", "study.experiments.engine", "study.experiments.visual_control",
           "study.experiments.calibration", "study.world.specs", "matplotlib.pyplot", "study.output.figures")


def _recv_all(conn: socket.socket) -> bytes:
    chunks = []
    while True:
        b = conn.recv(65536)
        if not b:
            return b"".join(chunks)
        chunks.append(b)


def _child(req: dict, fds: list[int]) -> int:
    """In the fork: take over the client's streams, directory, environment and niceness, run the script."""
    import atexit
    import runpy
    import traceback

    for i, fd in enumerate(fds[:3]):
        os.dup2(fd, i)
    for fd in fds:
        if fd > 2:
            os.close(fd)
    # the streams a fresh interpreter would open on them (stdout line-buffered only on a terminal)
    enc = sys.stdout.encoding
    sys.stdin = io.TextIOWrapper(io.BufferedReader(io.FileIO(0, "r", closefd=False)), encoding=enc)
    sys.stdout = io.TextIOWrapper(io.BufferedWriter(io.FileIO(1, "w", closefd=False)), encoding=enc,
                                  line_buffering=os.isatty(1))
    sys.stderr = io.TextIOWrapper(io.BufferedWriter(io.FileIO(2, "w", closefd=False)), encoding=enc,
                                  errors="backslashreplace", line_buffering=True)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.chdir(req["cwd"])
    os.environ.clear()
    os.environ.update(req["env"])
    try:
        os.setpriority(os.PRIO_PROCESS, 0, int(req["nice"]))
    except (OSError, ValueError):
        pass
    script = req["argv"][0]
    sys.argv = list(req["argv"])
    sys.path[0] = os.path.dirname(os.path.abspath(script))
    code = 0
    try:
        runpy.run_path(script, run_name="__main__")
    except SystemExit as exc:
        if exc.code is None:
            code = 0
        elif isinstance(exc.code, int):
            code = exc.code
        else:
            print(exc.code, file=sys.stderr)
            code = 1
    except BaseException:  # as the interpreter does: the traceback, status 1
        traceback.print_exc()
        code = 1
    try:
        atexit._run_exitfuncs()
    finally:
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except (OSError, ValueError):
                pass
    return code


def serve(path: str) -> int:
    if os.path.exists(path):
        os.unlink(path)
    lsock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    lsock.bind(path)  # first, then the imports: a client that connects meanwhile waits in the backlog
    lsock.listen(16)
    for name in PRELOAD:
        try:
            __import__(name)
        except Exception:  # a library that cannot load here is imported by the script itself (and fails there)
            pass
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
    sel = selectors.DefaultSelector()
    sel.register(lsock, selectors.EVENT_READ)
    running: dict[int, socket.socket] = {}
    try:
        while True:
            for _key, _ in sel.select(timeout=0.02):
                conn, _ = lsock.accept()
                msg, fds, _, _ = socket.recv_fds(conn, 1 << 20, 8)
                while not msg.endswith(b"\n"):
                    more = conn.recv(1 << 20)
                    if not more:
                        break
                    msg += more
                req = json.loads(msg)
                if any(req["env"].get(k) != os.environ.get(k) for k in STARTUP_ENV):
                    for fd in fds:
                        os.close(fd)
                    conn.sendall(b'{"fallback": true}\n')
                    conn.close()
                    continue
                pid = os.fork()
                if pid == 0:
                    code = 1
                    try:
                        sel.close()
                        lsock.close()
                        conn.close()
                        for c in running.values():
                            c.close()
                        code = _child(req, fds)
                    finally:
                        os._exit(code)
                for fd in fds:
                    os.close(fd)
                running[pid] = conn
            while running:
                pid, status, ru = os.wait4(-1, os.WNOHANG)
                if pid == 0:
                    break
                conn = running.pop(pid, None)
                if conn is None:
                    continue
                rc = os.waitstatus_to_exitcode(status)
                rc = 128 - rc if rc < 0 else rc  # killed by a signal: the status a shell reports
                try:
                    conn.sendall(json.dumps({"rc": rc, "cpu_s": ru.ru_utime + ru.ru_stime}).encode() + b"\n")
                except OSError:
                    pass
                conn.close()
    finally:
        sel.close()
        lsock.close()
        if os.path.exists(path):
            os.unlink(path)


def run(argv: list[str]) -> int:
    path = os.environ.get("STUDY_PYSERVER", "")
    direct = [sys.executable, *argv]
    if not path or not os.path.exists(path):
        os.execv(sys.executable, direct)
    start = time.time()
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(path)
    except OSError:
        s.close()
        os.execv(sys.executable, direct)
    req = {"argv": argv, "cwd": os.getcwd(), "env": dict(os.environ), "nice": os.getpriority(os.PRIO_PROCESS, 0)}
    socket.send_fds(s, [json.dumps(req).encode() + b"\n"], [0, 1, 2])
    reply = _recv_all(s)
    s.close()
    try:
        res = json.loads(reply)
    except json.JSONDecodeError:  # the server went away (killed, interrupted) before the script ended
        sys.stderr.write(f"pyserver: no answer for {' '.join(argv)}\n")
        return 1
    if res.get("fallback"):
        os.execv(sys.executable, direct)
    log = os.environ.get("STUDY_TIMING_LOG")
    if log:
        line = json.dumps({"start": round(start, 3), "wall_s": 0.0, "cpu_s": round(res["cpu_s"], 3),
                           "cmd": " ".join(argv)[:2000]})
        with open(log, "a", encoding="utf-8") as f:
            f.write(line + "\n")
    return int(res["rc"])


def main(argv: list[str]) -> int:
    if len(argv) >= 2 and argv[0] == "serve":
        return serve(argv[1])
    if len(argv) >= 2 and argv[0] == "run":
        return run(argv[1:])
    sys.stderr.write("usage: pyserver.py serve SOCKET | run SCRIPT [ARGS...]\n")
    return 2


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
