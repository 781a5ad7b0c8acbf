#!/usr/bin/env python3
"""Did the reproduction hold here? Compare results/ and paper/REPORT.md with the committed versions (make verify).

One line per file that moved (how much, where), then the summary line. Exit 0 when every number is within its
tolerance (results/verify.toml) and no verdict changed, 1 otherwise (naming what moved), 2 on bad input (no git
checkout, a malformed spec). See study/output/verify.py.
"""
from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default=".", help="repository root (default: .)")
    ap.add_argument("--ref", default="HEAD", help="the committed version to compare with (default: HEAD)")
    ap.add_argument("--quiet", action="store_true", help="print the summary line only (and what failed)")
    ap.add_argument("paths", nargs="*", help="compare only these files (default: every result)")
    args = ap.parse_args(argv)
    from study.errors import StudyError
    from study.output.verify import BEYOND, MISSING, SAME, summary_line, verify

    try:
        v = verify(args.root, args.ref, paths=args.paths or None)
    except StudyError as exc:
        sys.stderr.write(f"{str(exc).splitlines()[0]}\n")
        return 2
    for f in v.files:
        if f.status != SAME and (not args.quiet or f.status in (BEYOND, MISSING)):
            print(f.line())
    for cid, old, new in v.verdicts:
        print(f"verdict of {cid} changed: {old} -> {new}")
    print(summary_line(v))
    return 0 if v.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
