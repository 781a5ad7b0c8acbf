"""Atomic result writing and validated JSON input.

Every result file is written to a temporary file in the same folder and renamed into place, so a crashed
run never leaves a half-written table. Input readers raise :class:`InputError` naming the file and field.
"""
from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from study.errors import InputError


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` and rename ``tmp_path`` onto ``path`` when it returns."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; results are ordinary shared files
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    def _w(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)

    return atomic_write(path, _w)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if not math.isfinite(x):
            raise ValueError("refusing to write a non-finite number to JSON")
        return x
    return x


def finite_or_null(x: Any) -> Any:
    """``x`` with every non-finite float replaced by None (JSON null): an output never holds NaN/Infinity."""
    if isinstance(x, dict):
        return {k: finite_or_null(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_or_null(v) for v in x]
    if isinstance(x, np.ndarray):
        return finite_or_null(x.tolist())
    if isinstance(x, (float, np.floating)) and not math.isfinite(float(x)):
        return None
    return x


def dumps(obj: Any) -> str:
    """JSON text of ``obj`` (numpy arrays and scalars allowed; NaN/inf refused)."""
    return json.dumps(_jsonable(obj), indent=2, sort_keys=False) + "\n"


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    return write_text(path, dumps(obj))


def write_csv(path: str | os.PathLike, df: "Any", float_format: str = "%.10g") -> Path:
    """Write a pandas DataFrame atomically (no index, fixed float format: byte-for-byte reruns)."""
    return write_text(path, df.to_csv(index=False, float_format=float_format, lineterminator="\n"))


#: Deepest nesting of arrays and objects accepted in a JSON input (the inputs need 4).
MAX_JSON_DEPTH = 32


def shown(path: str | os.PathLike) -> str:
    """A file name as it appears in a message: ``-`` is ``<stdin>``; control characters (a newline in a name) are
    escaped, so that an error stays one line."""
    text = "<stdin>" if str(path) == "-" else str(path)
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _depth(x: Any) -> int:
    """Nesting depth of parsed JSON, without recursion."""
    best, stack = 0, [(x, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (list, dict)):
            best = max(best, d)
            if d > MAX_JSON_DEPTH:
                return d
            stack.extend((w, d + 1) for w in (v.values() if isinstance(v, dict) else v))
    return best


def read_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file (``-``: standard input); a missing, malformed or too deeply nested file raises
    :class:`InputError` naming it."""
    name = shown(path)
    if str(path) == "-":
        import sys

        try:
            text = sys.stdin.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{name}: cannot read ({exc.__class__.__name__})") from None
    else:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise InputError(f"{name}: no such file") from None
        except IsADirectoryError:
            raise InputError(f"{name}: is a directory, expected a JSON file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{name}: cannot read ({exc.__class__.__name__})") from None
    try:
        doc = json.loads(text, parse_constant=lambda c: float(c), parse_int=_parse_int)
    except json.JSONDecodeError as exc:
        raise InputError(f"{name}: not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except RecursionError:
        raise InputError(f"{name}: JSON nested too deeply") from None
    if _depth(doc) > MAX_JSON_DEPTH:
        raise InputError(f"{name}: JSON nested too deeply (more than {MAX_JSON_DEPTH} levels)")
    return doc


def image_size_of(value: Any, name: str) -> tuple[int, int]:
    """``[W, H]``: two positive integers (``768.0`` is accepted, ``768.5``, ``true`` and ``"768"`` are not); the one
    reader of an image size in every input (calibrate, render-views, scene specs)."""
    ok = isinstance(value, (list, tuple)) and len(value) == 2 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x == int(x) and x >= 1
        for x in value)
    if not ok:
        shown_value = repr(value)
        if len(shown_value) > 60:
            shown_value = shown_value[:57] + "..."
        raise InputError(f"{name}: expected [W, H], two positive integers, got {shown_value}")
    return int(value[0]), int(value[1])


def _parse_int(text: str) -> int | float:
    """A JSON integer; one too large for a float (or for Python's int parser) becomes +-inf, which every
    reader then refuses as non-finite, instead of an OverflowError deep inside numpy."""
    try:
        v = int(text)
        float(v)
        return v
    except (OverflowError, ValueError):
        return -math.inf if text.startswith("-") else math.inf


def read_toml(path: str | os.PathLike, what: str = "TOML file") -> dict:
    """Parse a TOML file; a missing or malformed file raises :class:`InputError` naming it."""
    import tomllib

    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: not valid TOML ({exc})") from None


def as_points(value: Any, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """A finite float array of the given shape (``None`` = any length), or :class:`InputError`.

    Only numbers count: booleans, strings and nulls are refused (``np.asarray(dtype=float)`` would turn
    ``true`` into 1.0 and ``"2"`` into 2.0).
    """
    if not _numbers_only(value):
        raise InputError(f"{name}: expected numbers in an array of shape {_fmt(shape)}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected numbers in an array of shape {_fmt(shape)}") from None
    if arr.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, arr.shape)):
        raise InputError(f"{name}: expected shape {_fmt(shape)}, got {list(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains a non-finite number")
    return arr


def _numbers_only(value: Any) -> bool:
    """True when every leaf of nested lists/tuples/arrays is an int or float (not a bool)."""
    if isinstance(value, np.ndarray):
        return value.dtype.kind in "iuf"
    if isinstance(value, (list, tuple)):
        return all(_numbers_only(v) for v in value)
    if isinstance(value, (bool, np.bool_)):
        return False
    return isinstance(value, (int, float, np.integer, np.floating))


def _fmt(shape: tuple[int | None, ...]) -> str:
    return "[" + ", ".join("N" if s is None else str(s) for s in shape) + "]"


def field(obj: Any, key: str, name: str) -> Any:
    """``obj[key]``, or :class:`InputError` saying that ``name`` lacks ``key``."""
    if not isinstance(obj, dict):
        raise InputError(f"{name}: expected a JSON object")
    if key not in obj:
        raise InputError(f"{name}: missing field '{key}'")
    return obj[key]
