"""Table: model-4 calibration error against the spread of the views' roll about the optical axis.

With the paper's narrow field of view (kx ~ 2500 px over 768 px) every vanishing point lies far outside the
image; when all views keep the horizon of the rectangle's plane level (small roll), the principal point's
coordinate across the horizon trades off against the focal length and is nearly unobservable. This table
shows the closed form and the Cramer-Rao bound for roll ranges from level to all angles (12 views,
0.2 px, the scenes/calibration_c1.toml sampler otherwise), writing results/tables/calibration_roll.csv.
"""
from __future__ import annotations

import dataclasses
import sys

import pandas as pd

from study.calibration_study import COLUMNS, bound_rows, closed_form_rows, make_cell
from study.io import write_csv
from study.scenes import load_spec

ROLLS = (0.0, 20.0, 45.0, 90.0, 180.0)


def main() -> int:
    seq = load_spec("scenes/calibration_c1.toml")
    rows = []
    for i, r in enumerate(ROLLS):
        s = dataclasses.replace(seq, views=dataclasses.replace(seq.views, roll_deg=(-r, r)))
        cell = make_cell(s, 12, 0.2, 1000, tilt_code=100 + i)
        for row in closed_form_rows(cell, [4]) + bound_rows(cell, [4]):
            rows.append({"roll_range_deg": r, **row})
        print(f"  roll +-{r:g} deg done", flush=True)
    write_csv("results/tables/calibration_roll.csv", pd.DataFrame(rows, columns=["roll_range_deg"] + COLUMNS),
              float_format="%.6g")
    return 0


if __name__ == "__main__":
    sys.exit(main())
