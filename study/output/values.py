"""Reproduced values for the report: each study writes ``results/values/<area>.json``.

A file maps a value id (referred to by ``paper/claims.toml``) to ``{"value": number | str | list,
"note": str}``. Writing is atomic and merges with what the area wrote before, so several scripts of one
area can each contribute their ids.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from study.io import write_json

VALUES_DIR = Path("results/values")


def write_values(area: str, values: dict[str, Any], directory: Path = VALUES_DIR, replace: bool = False) -> Path:
    """Merge ``{id: value | {"value", "note"}}`` into ``directory/area.json`` (atomic); with ``replace`` the file
    holds exactly ``values`` (for an area with a single writer, so ids it no longer writes do not linger)."""
    path = Path(directory) / f"{area}.json"
    old = json.loads(path.read_text()) if path.exists() and not replace else {}
    for k, v in values.items():
        old[k] = v if isinstance(v, dict) else {"value": v, "note": ""}
    return write_json(path, dict(sorted(old.items())))


def read_values(directory: Path = VALUES_DIR) -> dict[str, dict[str, Any]]:
    """All ids of all areas: ``{"area:id": {"value", "note"}}``."""
    out: dict[str, dict[str, Any]] = {}
    for p in sorted(Path(directory).glob("*.json")):
        for k, v in json.loads(p.read_text()).items():
            out[f"{p.stem}:{k}"] = v
    return out
