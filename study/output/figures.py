"""Deterministic figure output shared by every figure script: PNG and PDF, no timestamps, atomic."""
from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Callable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from study.io import atomic_write  # noqa: E402

FIGURE_DIR = Path("results/figures")
plt.rcParams.update({"figure.dpi": 100, "savefig.dpi": 120, "font.size": 9, "axes.grid": True,
                     "grid.alpha": 0.3, "svg.hashsalt": "study", "pdf.compression": 6})


def save_figure(fig: "matplotlib.figure.Figure", stem: str | os.PathLike, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    """Save ``fig`` as ``stem.png`` and ``stem.pdf`` with no creation date or software metadata, so the
    same data give the same bytes; then close it."""
    stem = Path(stem)
    out = []
    for ext in formats:
        meta = {"Software": None} if ext == "png" else {"Creator": None, "Producer": None, "CreationDate": None}
        path = stem.with_suffix("." + ext)

        def _w(tmp: str, ext: str = ext, meta: dict = meta) -> None:
            fig.savefig(tmp, format=ext, metadata=meta, bbox_inches="tight")

        out.append(atomic_write(path, _w))
    plt.close(fig)
    return out


def figure_from_tables(stem: str, tables: Sequence[str], draw: Callable[..., "matplotlib.figure.Figure"],
                       doc: str = "", argv: list[str] | None = None) -> int:
    """The whole body of a thin figure script: read the CSV ``tables`` (names under ``--tables``, default
    results/tables), ``draw(*dataframes)``, and save it as ``--out/stem.{png,pdf}`` (default results/figures)."""
    ap = argparse.ArgumentParser(description=(doc or stem).strip().splitlines()[0])
    ap.add_argument("--tables", default="results/tables")
    ap.add_argument("--out", default=str(FIGURE_DIR))
    args = ap.parse_args(argv)
    import pandas as pd

    t = Path(args.tables)
    save_figure(draw(*(pd.read_csv(t / name) for name in tables)), Path(args.out) / stem)
    return 0
