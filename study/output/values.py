"""Reproduced values for the report: each study writes ``results/values/<area>.json``.

A file maps a value id (referred to by ``paper/claims.toml``) to ``{"value": number | str | list,
"note": str}``. Writing is atomic and merges with what the area wrote before, so several scripts of one
area can each contribute their ids. The read-modify-write holds an exclusive lock on the directory
(``flock``), so scripts of one area may run at the same time (``make -j``, as ``make reproduce`` does)
without losing each other's ids.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
from pathlib import Path
from typing import Any, Iterator

from study.io import write_json

VALUES_DIR = Path("results/values")


def write_values(area: str, values: dict[str, Any], directory: Path = VALUES_DIR, replace: bool = False) -> Path:
    """Merge ``{id: value | {"value", "note"}}`` into ``directory/area.json`` (atomic); with ``replace`` the file
    holds exactly ``values`` (for an area with a single writer, so ids it no longer writes do not linger)."""
    path = Path(directory) / f"{area}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    with _locked(path.parent):
        old = json.loads(path.read_text()) if path.exists() and not replace else {}
        for k, v in values.items():
            old[k] = v if isinstance(v, dict) else {"value": v, "note": ""}
        return write_json(path, dict(sorted(old.items())))


@contextlib.contextmanager
def _locked(directory: Path) -> Iterator[None]:
    """An exclusive ``flock`` on ``directory`` for the duration (released when the descriptor closes)."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def read_values(directory: Path = VALUES_DIR) -> dict[str, dict[str, Any]]:
    """All ids of all areas: ``{"area:id": {"value", "note"}}``."""
    out: dict[str, dict[str, Any]] = {}
    for p in sorted(Path(directory).glob("*.json")):
        for k, v in json.loads(p.read_text()).items():
            out[f"{p.stem}:{k}"] = v
    return out
