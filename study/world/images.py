"""Image files (PNG bytes without metadata: the same image gives the same bytes; a validating reader) and the
bilinear sampler of the detectors."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from study.errors import InputError
from study.io import atomic_write, shown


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


#: Pillow modes of single-channel images deeper than 8 bits, and the largest value of each.
_DEEP_GREY = {"I;16": 65535.0, "I;16B": 65535.0, "I;16L": 65535.0, "I;16N": 65535.0}


def to_rgb8(im) -> np.ndarray:
    """A Pillow image as ``(H, W, 3) uint8``, scaling images deeper than 8 bits to 0..255 (Pillow's own
    ``convert("RGB")`` clips a 16-bit grey image at 255, turning it white). 16-bit grey (``I;16``) is divided by 257;
    a 32-bit integer or float image (``I``, ``F``) is scaled by its type's range (0..65535 when its maximum exceeds
    255, as a 16-bit PNG read as ``I``; else 0..255)."""
    mode = im.mode
    if mode in _DEEP_GREY or mode in ("I", "F"):
        a = np.asarray(im, dtype=np.float64)
        top = _DEEP_GREY.get(mode, 65535.0 if np.nanmax(a) > 255 else 255.0) if a.size else 255.0
        if mode == "F" and np.nanmax(a) <= 1.0:
            top = 1.0
        g = np.clip(np.rint(np.nan_to_num(a) / top * 255.0), 0, 255).astype(np.uint8)
        return np.repeat(g[..., None], 3, axis=-1)
    return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()


def read_png(path: str | os.PathLike, keep_grey: bool = False) -> np.ndarray:
    """An image file (``-``: standard input) as ``(H, W, 3) uint8`` (8- or 16-bit, grey or colour: :func:`to_rgb8`);
    with ``keep_grey`` an 8-bit grey file (Pillow's mode ``L``) as ``(H, W) uint8`` (the same values, without the
    three copies). A missing or unreadable file raises :class:`InputError`."""
    from PIL import Image, UnidentifiedImageError


    import io
    import sys

    p = Path(path)
    try:
        src = io.BytesIO(sys.stdin.buffer.read()) if str(path) == "-" else p
        with Image.open(src) as im:
            im.load()
            if keep_grey and im.mode == "L":
                return np.array(im, dtype=np.uint8)
            return to_rgb8(im)
    except FileNotFoundError:
        raise InputError(f"{shown(path)}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{shown(path)}: is a directory, expected an image") from None
    except (UnidentifiedImageError, Image.DecompressionBombError, OSError, ValueError):
        raise InputError(f"{shown(path)}: not a readable image") from None


def bilinear(f: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``f`` (H, W, ...) at (u, v) (any shape), pixel centres at integers; clamped at the
    border. An integer image is sampled exactly (uint8 values are exact in float64). Used by the photograph
    detector's edge search and the rendered detector's tool-tip disc (its straight edges are sampled with
    ``cv2.remap``)."""
    H, W = f.shape[:2]
    u = np.clip(u, 0, W - 1.000001)
    v = np.clip(v, 0, H - 1.000001)
    i0 = np.floor(u).astype(np.int64)
    j0 = np.floor(v).astype(np.int64)
    fu, fv = u - i0, v - j0
    extra = (1,) * (f.ndim - 2)
    fu, fv = fu.reshape(fu.shape + extra), fv.reshape(fv.shape + extra)
    # gathers from the flattened image (np.take on one axis: several times faster than 2-D fancy indexing,
    # the same values)
    flat = np.asarray(f).reshape((H * W,) + f.shape[2:])
    k = j0 * W + i0
    return ((1 - fu) * (1 - fv) * np.take(flat, k, axis=0) + fu * (1 - fv) * np.take(flat, k + 1, axis=0)
            + (1 - fu) * fv * np.take(flat, k + W, axis=0) + fu * fv * np.take(flat, k + W + 1, axis=0))
