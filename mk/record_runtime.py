#!/usr/bin/env python3
"""Record the machine and the run time of a full `make reproduce` as results/runtime.json.

The machine's numerics are recorded too (numpy's SIMD baseline and the extensions it found and uses, the BLAS
and the kernel it chose, OpenCV's dispatched CPU features): on another CPU these choose other code paths, which
is why numbers move at the rounding level there (README, "Reproducible on any machine"; `make verify`).

Only `make runtime` runs this (after timing `make reproduce` from removed tables and figures); the report's environment section
reads the file, so the run time appears in the report without every `make reproduce` rewriting it (reruns stay
byte-identical). Standard library, plus numpy and OpenCV where importable (it runs in the project's venv); the
file is written atomically. Usage:
``python3 mk/record_runtime.py --seconds N [--out results/runtime.json]``.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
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


def numerics() -> dict:
    """numpy's SIMD level (baseline, found), each OpenBLAS's chosen kernel, OpenCV's CPU features (``*``: dispatched
    at run time, ``?``: built but not found on this CPU); what is not importable is left out."""
    info: dict = {}
    try:
        import ctypes
        import glob

        import numpy
        from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__, __cpu_features__

        info["numpy"] = numpy.__version__
        info["numpy_simd_baseline"] = list(__cpu_baseline__)
        info["numpy_simd_found"] = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
        libs = [("numpy", Path(numpy.__file__).parent.parent / "numpy.libs", "libscipy_openblas64_*.so", "64_")]
        try:
            import scipy

            libs.append(("scipy", Path(scipy.__file__).parent.parent / "scipy.libs", "libscipy_openblas-*.so", ""))
        except ImportError:
            pass
        for name, folder, pattern, suffix in libs:
            found = sorted(glob.glob(str(folder / pattern)))
            if not found:
                continue
            lib = ctypes.CDLL(found[0])
            get = {}
            for what in ("config", "corename"):
                fn = getattr(lib, f"scipy_openblas_get_{what}{suffix}", None)
                if fn is not None:
                    fn.restype = ctypes.c_char_p
                    get[what] = fn().decode()
            if get:
                info[f"{name}_blas"] = f"{get.get('config', '?')} (kernel {get.get('corename', '?')})"
    except (ImportError, OSError, AttributeError):
        pass
    try:
        import cv2

        info["opencv"] = cv2.__version__
        info["opencv_cpu"] = cv2.getCPUFeaturesLine()
    except ImportError:
        pass
    for var in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE", "OPENCV_CPU_DISABLE"):
        if os.environ.get(var):
            info[var] = os.environ[var]
    return info


def steps(log: Path) -> list[dict]:
    """The timing log of mk/timed_shell.py summed per script (``scripts/NAME.py`` named on the line; other lines, the
    sub-makes and set-up, are left out): ``[{"script", "wall_s", "cpu_s"}]``, the longest first."""
    found: dict[str, list[float]] = {}
    if not log.exists():
        return []
    for line in log.read_text(encoding="utf-8").splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        cmd = rec.get("cmd", "")
        if "$(MAKE)" in cmd or " make " in f" {cmd} " or "--no-print-directory" in cmd:
            continue  # a sub-make: its lines are logged themselves
        names = re.findall(r"scripts/[A-Za-z0-9_]+\.py", cmd)
        if not names:
            continue
        acc = found.setdefault(names[0], [0.0, 0.0])
        acc[0] += float(rec.get("wall_s", 0.0))
        acc[1] += float(rec.get("cpu_s", 0.0))
    rows = [{"script": k, "wall_s": round(w, 1), "cpu_s": round(c, 1)} for k, (w, c) in found.items()]
    return sorted(rows, key=lambda r: (-r["wall_s"], r["script"]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=int, required=True, help="wall-clock seconds of the full reproduce")
    ap.add_argument("--out", default="results/runtime.json")
    ap.add_argument("--timing", default="", help="the timing log of mk/timed_shell.py (per-script wall and CPU time)")
    args = ap.parse_args(argv)
    if args.seconds < 0:
        sys.stderr.write("record_runtime: error: --seconds must be non-negative\n")
        return 2
    doc = {"reproduce_seconds": args.seconds, "date": datetime.date.today().isoformat(),
           "python": platform.python_version(), "machine": machine(), "numerics": numerics()}
    if args.timing:
        doc["steps"] = steps(Path(args.timing))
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
