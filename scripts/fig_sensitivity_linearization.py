#!/usr/bin/env python
"""Figure sensitivity_linearization.{png,pdf} from results/tables/sensitivity_linearization_line.csv and
sensitivity_linearization_cross_ratio.csv (written by scripts/sensitivity_linearization.py)."""
from __future__ import annotations

import argparse
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", default="results/tables")
    ap.add_argument("--out", default="results/figures")
    args = ap.parse_args(argv)
    import pandas as pd

    from study.figures import save_figure
    from study.pose_figures import linearization_figure

    t = Path(args.tables)
    fig = linearization_figure(pd.read_csv(t / "sensitivity_linearization_line.csv"), pd.read_csv(t / "sensitivity_linearization_cross_ratio.csv"))
    save_figure(fig, Path(args.out) / "sensitivity_linearization")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
