"""Shared test set-up: the repository root, and the headless platform for the renderer tests."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


@pytest.fixture
def root() -> Path:
    """The repository root (the scene specs are under ``root / "scenes"``)."""
    return ROOT
