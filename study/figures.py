"""Deterministic figure output shared by every figure script: PNG and PDF, no timestamps, atomic."""
from __future__ import annotations

import os
from pathlib import Path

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
