#!/usr/bin/env python
"""Figure pose_relative_rotation.{png,pdf} from results/tables/pose_relative_rotation.csv (written by
scripts/pose_relative_rotation.py)."""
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
    from study.pose_figures import relative_rotation_figure

    t = Path(args.tables)
    fig = relative_rotation_figure(pd.read_csv(t / "pose_relative_rotation.csv"))
    save_figure(fig, Path(args.out) / "pose_relative_rotation")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
