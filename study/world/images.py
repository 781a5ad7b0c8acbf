"""Image files: PNG bytes without metadata (the same image gives the same bytes) and a validating reader."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from study.errors import InputError
from study.io import atomic_write


def png_bytes(rgb: np.ndarray) -> bytes:
    """PNG bytes of an RGB uint8 image, with no metadata (the same image gives the same bytes)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), "RGB").save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def write_png(path: str | os.PathLike, rgb: np.ndarray) -> Path:
    data = png_bytes(rgb)

    def _w(tmp: str) -> None:
        Path(tmp).write_bytes(data)

    return atomic_write(path, _w)


def read_png(path: str | os.PathLike) -> np.ndarray:
    """An image file as ``(H, W, 3) uint8``; a missing or unreadable file raises :class:`InputError`."""
    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    try:
        with Image.open(p) as im:
            return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{p}: is a directory, expected an image") from None
    except (UnidentifiedImageError, Image.DecompressionBombError, OSError, ValueError):
        raise InputError(f"{p}: not a readable image") from None
