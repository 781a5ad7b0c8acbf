#!/usr/bin/env python
"""Figure pose_line_direction.{png,pdf} from results/tables/pose_line_direction_noise.csv and
pose_line_direction_plane_angle.csv (written by scripts/pose_line_direction.py)."""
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
    from study.pose_figures import line_direction_figure

    t = Path(args.tables)
    fig = line_direction_figure(pd.read_csv(t / "pose_line_direction_noise.csv"), pd.read_csv(t / "pose_line_direction_plane_angle.csv"))
    save_figure(fig, Path(args.out) / "pose_line_direction")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
