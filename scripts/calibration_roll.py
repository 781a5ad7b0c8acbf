"""Table: model-4 calibration error against the spread of the views' roll about the optical axis
(:func:`study.experiments.calibration.roll_table`), written to results/tables/calibration_roll.csv."""
from __future__ import annotations

import argparse
import sys

from study.experiments.calibration import roll_table
from study.io import write_csv
from study.world.specs import load_spec


def main() -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    df = roll_table(load_spec("scenes/calibration_c1.toml"), progress=lambda m: print(m, flush=True))
    write_csv("results/tables/calibration_roll.csv", df, float_format="%.6g")
    return 0


if __name__ == "__main__":
    sys.exit(main())
