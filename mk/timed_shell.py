#!/usr/bin/env python3
"""make's SHELL during `make runtime`: runs each recipe line with bash and logs its wall and CPU time.

Invoked by make as ``timed_shell.py -c LINE``; appends one JSON line ``{"start", "wall_s", "cpu_s", "cmd"}`` to
the file named by ``STUDY_TIMING_LOG`` (CPU time: user + system of every process the line started, from
getrusage(RUSAGE_CHILDREN)) and exits with the line's status. mk/record_runtime.py sums the lines per script
into results/runtime.json ("steps"). Standard library only.
"""
from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time


def main() -> int:
    start = time.time()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the line's own processes; make decides
    rc = subprocess.call(["/bin/bash", *sys.argv[1:]])
    if rc < 0:  # the line's shell was killed by a signal: the status a shell reports for that
        rc = 128 - rc
    wall = time.time() - start
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    log = os.environ.get("STUDY_TIMING_LOG")
    if log:
        line = json.dumps({"start": round(start, 3), "wall_s": round(wall, 3),
                           "cpu_s": round(ru.ru_utime + ru.ru_stime, 3), "cmd": sys.argv[-1][:2000]})
        with open(log, "a", encoding="utf-8") as f:  # one short write per line: appends do not interleave
            f.write(line + "\n")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
