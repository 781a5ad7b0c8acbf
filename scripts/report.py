#!/usr/bin/env python3
"""Build paper/REPORT.md from paper/claims.toml, paper/figures.toml and results/ (see study/report.py)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--root", default=".", help="repository root (all inputs are read relative to it)")
    ap.add_argument("--out", default="paper/REPORT.md", help="output, relative to --root")
    args = ap.parse_args(argv)
    from study.errors import StudyError
    from study.output.report import ReportInputs, write_report

    try:
        path = write_report(ReportInputs(root=Path(args.root), out=args.out))
    except StudyError as exc:
        sys.stderr.write(f"report: error: {str(exc).splitlines()[0]}\n")
        return 2
    print(f"report: wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
