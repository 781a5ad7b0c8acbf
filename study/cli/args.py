"""argparse types of the command-line options (numpy-free: the parser of every command is built from them, and
``study --help`` should not load numpy)."""
from __future__ import annotations

import argparse
import math


def finite_numbers(text: str, n: int) -> tuple[float, ...] | None:
    """``n`` finite comma-separated numbers of ``text``, or None (the parse shared by the options below)."""
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        return None
    return vals if len(vals) == n and all(math.isfinite(v) for v in vals) else None


def color_arg(text: str) -> tuple[float, float, float]:
    """argparse type of ``--color R,G,B``: three floats in [0, 1]."""
    c = finite_numbers(text, 3)
    if c is None or not all(0.0 <= x <= 1.0 for x in c):
        raise argparse.ArgumentTypeError(f"expected r,g,b floats in [0, 1], got {text!r}")
    return c  # type: ignore[return-value]


def point_arg(text: str) -> tuple[float, float]:
    """argparse type of ``--principal-point U0,V0``: two finite numbers."""
    p = finite_numbers(text, 2)
    if p is None:
        raise argparse.ArgumentTypeError(f"expected two finite numbers U0,V0, got {text!r}")
    return p  # type: ignore[return-value]
