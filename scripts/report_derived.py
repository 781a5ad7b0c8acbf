"""Facts read off other studies' tables and the experiment specs, as results/values/derived.json
(:func:`study.output.derived.derived_values`): step sizes, constant steps, the first distance estimate, relative
distance errors, the settings, the slope of the line-pose error against noise, the cross-ratio exponents, where
(69) stops holding, the robustness sweep's Experiment 1 cells. The only writer of area ``derived``: it rewrites the
whole file."""
from __future__ import annotations

import argparse
import sys

from study.errors import StudyError
from study.output.derived import derived_values
from study.output.values import write_values


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--tables", default="results/tables")
    args = ap.parse_args(argv)
    try:
        vals = derived_values(args.tables)
    except StudyError as exc:
        sys.stderr.write(f"report_derived: error: {str(exc).splitlines()[0]}\n")
        return 2
    write_values("derived", vals, replace=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
