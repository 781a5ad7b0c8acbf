#!/usr/bin/env python
"""Figure render_noise_sweep.{png,pdf} from results/tables/render_noise_sweep.csv (written by
scripts/render_noise_sweep.py)."""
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
    from study.render_figures import noise_sweep_figure

    t = Path(args.tables)
    fig = noise_sweep_figure(pd.read_csv(t / "render_noise_sweep.csv"))
    save_figure(fig, Path(args.out) / "render_noise_sweep")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
