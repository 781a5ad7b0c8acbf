#!/usr/bin/env python3
"""Where do results start to differ between CPUs? Rerun result scripts with one library's CPU dispatch lowered.

Another CPU makes numpy, OpenBLAS, OpenCV and Mesa's llvmpipe choose other code paths. This probe imitates that on
one machine: it runs each script once as the machine runs it and once per variant, each variant lowering the
dispatch of one library (numpy's SIMD level, the OpenBLAS kernel, OpenCV's dispatched features, llvmpipe's
vector width, BLAS threads), each run in its own copy of the repository, and compares every file the variant
wrote with the plain run's (study.output.verify's comparison: numbers, text, pixels); a file written by only one
of the two runs is reported as a difference. It prints one row per (variant, file) that moved and writes the table to --out (results/portability.csv by default). Run it with
`make portability`; it is not part of `make reproduce` (the answer depends on the machine's CPU: the table records
it).

A library whose variant moves nothing is insensitive to its dispatch for these results; the variants that move
something are the ones the Makefile pins (`PIN_DISPATCH`) so that every CPU with AVX2 runs the same code paths.
"""
from __future__ import annotations

import argparse
import csv
import io
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# each variant: a name, what it lowers, the environment it sets (on top of the plain run's; a list-valued variable
# of LIST_VARS is added to, not replaced: the pinned value, e.g. OpenCV without AVX-512, stays disabled)
VARIANTS = {
    "numpy_v2": ("numpy's SIMD at x86-64-v2 (no AVX2/FMA)", {"NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR"}),
    "blas_sandybridge": ("OpenBLAS's Sandybridge kernels (AVX, no FMA)", {"OPENBLAS_CORETYPE": "Sandybridge"}),
    "blas_threads_2": ("OpenBLAS on 2 threads", {"OPENBLAS_NUM_THREADS": "2"}),
    "opencv_sse42": ("OpenCV's dispatch at SSE4.2 (no AVX/AVX2)", {"OPENCV_CPU_DISABLE": "AVX,FP16,AVX2"}),
    "mesa_128": ("llvmpipe at 128-bit vectors", {"LP_NATIVE_VECTOR_WIDTH": "128"}),
}
#: environment variables that hold a list of CPU features to disable, with their separator
LIST_VARS = {"OPENCV_CPU_DISABLE": ",", "NPY_DISABLE_CPU_FEATURES": " "}
# the reduced studies of every area (the CI references), the photographs and the noisy renders
DEFAULT_SCRIPTS = ["scripts/reference_calibration.py", "scripts/reference_pose.py", "scripts/reference_render.py",
                   "scripts/reference_experiments.py", "scripts/real_calibration.py", "scripts/render_noise_sweep.py"]


def variant_env(base: dict[str, str], env: dict[str, str]) -> dict[str, str]:
    """The environment of a variant run: ``base`` (the plain run's, with the Makefile's pinned dispatch) with ``env``
    set on top; a variable of :data:`LIST_VARS` gets the union of both lists (the pinned features first), so a
    variant lowers the dispatch further and never re-enables what the pin disabled."""
    out = dict(base)
    for k, v in env.items():
        sep = LIST_VARS.get(k)
        if sep is None or not base.get(k, "").strip():
            out[k] = v
            continue
        items = [x.strip() for x in base[k].split(sep) if x.strip()]
        items += [x.strip() for x in v.split(sep) if x.strip() and x.strip() not in items]
        out[k] = sep.join(items)
    return out


def one_sided(plain: dict[str, bytes], got: dict[str, bytes]) -> list[tuple[str, str]]:
    """``(path, which run wrote it)`` for every result file written by only one of the two runs: a script that
    writes other files under another dispatch is a difference too, never skipped."""
    return ([(p, "plain run only") for p in sorted(set(plain) - set(got))] +
            [(p, "variant run only") for p in sorted(set(got) - set(plain))])


def tracked(root: Path) -> list[str]:
    out = subprocess.run(["git", "-C", str(root), "ls-files"], capture_output=True, text=True, check=True)
    return out.stdout.split()


def copy_tree(root: Path, dst: Path, files: list[str]) -> None:
    for f in files:
        src = root / f
        if src.is_file():
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / f)


def outputs(d: Path, since: float) -> dict[str, bytes]:
    """The result files written at or after ``since`` (benchmarks and the render cache left out)."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted((d / "results").rglob("*"))
            if p.is_file() and p.suffix in (".csv", ".json", ".png") and "bench" not in p.parts
            and "cache" not in p.parts and p.stat().st_mtime >= since}


def run(root: Path, files: list[str], scripts: list[str], env: dict[str, str]) -> dict[str, bytes]:
    with tempfile.TemporaryDirectory(prefix="probe-") as tmp:
        d = Path(tmp)
        copy_tree(root, d, files)
        since = time.time()
        for s in scripts:
            r = subprocess.run([sys.executable, s], cwd=d, env=variant_env(dict(os.environ), env), capture_output=True,
                               text=True)
            if r.returncode != 0:
                raise SystemExit(f"dispatch_probe: {s} failed under {env}: {r.stderr.strip().splitlines()[-1:]}")
        return outputs(d, since)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scripts", nargs="+", default=DEFAULT_SCRIPTS)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--out", default="results/portability.csv")
    args = ap.parse_args(argv)
    from study.io import write_text
    from study.output.verify import Tol, Spec, compare_file, load_spec

    root = Path.cwd()
    files = tracked(root)
    spec = load_spec(root / "results/verify.toml")
    exact = Spec(Tol(0.0, 0.0, "exact"), (), 0.0, 0, "exact")
    plain = run(root, files, args.scripts, {})
    rows = []
    for name in args.variants:
        what, env = VARIANTS[name]
        got = run(root, files, args.scripts, env)
        moved = 0
        for path, which in one_sided(plain, got):
            moved += 1
            rows.append([name, path, "", f"written by the {which}", "beyond"])
            print(f"{name}: {path}: written by the {which}; BEYOND make verify's tolerance")
        for path in sorted(set(plain) & set(got)):
            ch = compare_file(path, plain[path], got[path], exact)
            if not ch.differs:
                continue
            moved += 1
            within = not compare_file(path, plain[path], got[path], spec).n_beyond
            rows.append([name, path, f"{ch.rel:.3g}", ch.where, "within" if within else "beyond"])
            print(f"{name}: {path}: largest relative change {ch.rel:.3g} ({ch.where}); "
                  f"{'within' if within else 'BEYOND'} make verify's tolerance")
        print(f"{name} ({what}): {moved} of {len(set(plain) | set(got))} files moved or written by one run only")
        if not moved:
            rows.append([name, "(none)", "0", "", "same"])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["variant", "file", "largest_relative_change", "where", "verify"])
    w.writerows(rows)
    write_text(args.out, buf.getvalue())
    print(f"dispatch_probe: wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
