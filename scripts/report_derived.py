"""Facts of the Experiment 1/2 runs read off their trajectory tables and specs, as results/values/derived.json
(:func:`study.output.derived.derived_values`): the claims about step sizes, constant steps, the first distance
estimate, Ki/Kd."""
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
    write_values("derived", vals)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
