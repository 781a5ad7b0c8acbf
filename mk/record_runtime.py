#!/usr/bin/env python3
"""Record the machine and the run time of a full `make reproduce` as results/runtime.json.

Only `make runtime` runs this (after timing `make reproduce` from removed tables and figures); the report's environment section
reads the file, so the run time appears in the report without every `make reproduce` rewriting it (reruns stay
byte-identical). Standard library only; the file is written atomically. Usage:
``python3 mk/record_runtime.py --seconds N [--out results/runtime.json]``.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path


def machine() -> dict:
    """CPU model, logical cores, memory, OS and the Mesa version the renderer uses (where Debian reports it)."""
    info: dict = {"cores": os.cpu_count() or 0, "os": platform.platform(terse=True)}
    cpu = Path("/proc/cpuinfo")
    if cpu.exists():
        for line in cpu.read_text(encoding="utf-8", errors="replace").splitlines():
            if line.lower().startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    mem = Path("/proc/meminfo")
    if mem.exists():
        for line in mem.read_text(encoding="utf-8").splitlines():
            if line.startswith("MemTotal:"):
                info["memory_gib"] = round(int(line.split()[1]) / 2**20, 1)
    try:
        out = subprocess.run(["dpkg-query", "-W", "-f=${Version}", "libegl-mesa0"], capture_output=True, text=True,
                             timeout=10)
        if out.returncode == 0 and out.stdout.strip():
            info["mesa"] = out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, required=True, help="wall-clock seconds of the full reproduce")
    ap.add_argument("--out", default="results/runtime.json")
    args = ap.parse_args(argv)
    if args.seconds < 0:
        sys.stderr.write("record_runtime: error: --seconds must be non-negative\n")
        return 2
    doc = {"reproduce_seconds": args.seconds, "date": datetime.date.today().isoformat(),
           "python": platform.python_version(), "machine": machine()}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=".runtime-")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=2, sort_keys=True)
        f.write("\n")
    os.chmod(tmp, 0o644)
    os.replace(tmp, out)
    print(f"record_runtime: {out}: {args.seconds} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
