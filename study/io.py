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

from study import __version__, signals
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
    """Parse a JSON file (``-``: standard input); a missing, malformed or too deeply nested file, or one with a key
    given twice in an object, raises :class:`InputError` naming it."""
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
    def unique(pairs: list[tuple[str, Any]]) -> dict:
        obj: dict = {}
        for k, v in pairs:
            if k in obj:  # json would keep the last silently (a "views" given twice drops the first list)
                raise InputError(f"{name}: duplicate key {shown(k)!r} in a JSON object (each key may appear once)")
            obj[k] = v
        return obj

    try:
        doc = json.loads(text, parse_constant=lambda c: float(c), parse_int=_parse_int, object_pairs_hook=unique)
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


# ------------------------------------------------------------------------------------------- output folders
#: The manifest every output folder holds: the files the package wrote there, with their sizes and SHA-256.
#: Only a folder whose every file it lists (unchanged) may be replaced by a later run.
MANIFEST = ".study-output.json"


def _file_digest(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _tree(root: Path) -> dict[str, Path]:
    """Every entry below ``root`` (files, folders, links) by its '/'-joined relative path, without following links."""
    out: dict[str, Path] = {}
    stack = [root]
    while stack:
        d = stack.pop()
        with os.scandir(d) as it:
            for e in it:
                p = Path(e.path)
                out[p.relative_to(root).as_posix()] = p
                if e.is_dir(follow_symlinks=False):
                    stack.append(p)
    return out


class OutputFolder:
    """An output folder (``--out DIR``) written as a whole: the one mechanism of every command that writes one.

    Construct it early: it checks ``path`` (an empty name, a file, a dangling link, the current folder or one
    holding it, an unwritable parent, a folder holding anything this package did not write: each an
    :class:`InputError` naming the flag). ``with folder as tmp:`` yields a fresh temporary folder beside the target
    (``.NAME.XXXX.tmp``) to write into; a normal exit writes the manifest (:data:`MANIFEST`) into it and renames it
    onto the target, which then holds exactly the new set (an earlier set is moved aside and deleted in the same
    step); any exception, SIGINT or SIGTERM (:mod:`study.signals`) before that point discards it, so an interrupted
    or failed run leaves nothing (missing parent folders it created are removed again). The renames run with the
    signals held back and under an exclusive lock on the parent folder (``flock``), so two concurrent runs into
    one folder never mix: the later rename wins, with a complete set. A symbolic link is followed: the link's
    target is replaced and the link kept.
    """

    def __init__(self, path: str | os.PathLike, command: str, flag: str = "--out") -> None:
        if str(path).strip() == "":
            raise InputError(f"{flag}: expected a directory name, got an empty string")
        self.given = Path(path)
        self.command = command
        self.flag = flag
        self.name = f"{flag} {shown(path)}"
        if self.given.is_symlink() and not self.given.exists():
            raise InputError(f"{self.name}: is a symbolic link to a missing folder ({shown(os.readlink(self.given))})")
        target = Path(os.path.realpath(self.given))
        if target.exists() and not target.is_dir():
            raise InputError(f"{self.name}: exists and is not a directory")
        if target.parent == target:
            raise InputError(f"{self.name}: is the root folder; give a new folder for the output")
        cwd = Path(os.path.realpath(os.getcwd()))
        if target == cwd or target in cwd.parents:
            raise InputError(f"{self.name}: is the current folder or holds it, and the output replaces its folder as "
                             "a whole: give a new or empty folder below it (e.g. --out out)")
        self.target = target
        parent = target.parent
        existing = next(p for p in (parent, *parent.parents) if p.exists())
        if not existing.is_dir():
            raise InputError(f"{self.name}: {shown(existing)} is not a directory")
        if not os.access(existing, os.W_OK | os.X_OK):
            what = "its parent folder" if existing == parent else shown(existing)
            raise InputError(f"{self.name}: {what} is not writable (the output is built beside the folder and "
                             "renamed onto it)")
        if target.exists():
            import fcntl

            fd = os.open(parent, os.O_RDONLY)
            try:  # shared with other checks, exclusive of a commit (which swaps the folder): a consistent view
                fcntl.flock(fd, fcntl.LOCK_SH)
                self._check_replaceable()
            finally:
                os.close(fd)
        self.tmp: Path | None = None
        self._made: list[Path] = []

    # -- the checks
    def _check_replaceable(self) -> None:
        """Refuse a target holding anything but a complete, unchanged earlier output of this package."""
        try:
            entries = _tree(self.target)
        except OSError as exc:
            raise InputError(f"{self.name}: cannot list the folder ({exc.strerror or exc})") from None
        if not entries:
            return
        advice = "give a new or empty folder, or move it away"
        if MANIFEST not in entries or not entries[MANIFEST].is_file():
            first = sorted(entries)[0]
            raise InputError(f"{self.name}: holds {shown(first)!r}, not written by study (no {MANIFEST} lists it): "
                             f"{advice}")
        try:
            listed = json.loads(entries[MANIFEST].read_text(encoding="utf-8"))["files"]
            if not isinstance(listed, dict):
                raise TypeError
        except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError):
            raise InputError(f"{self.name}: its {MANIFEST} is damaged, so its files cannot be told from yours: "
                             f"{advice}") from None
        for rel in sorted(entries):
            p = entries[rel]
            if rel == MANIFEST or (p.is_dir() and not p.is_symlink() and any(k.startswith(rel + "/") for k in listed)):
                continue
            info = listed.get(rel)
            if not isinstance(info, dict) or p.is_symlink() or not p.is_file():
                raise InputError(f"{self.name}: holds {shown(rel)!r}, not written by study: {advice}")
            try:
                same = p.stat().st_size == info.get("bytes") and _file_digest(p) == info.get("sha256")
            except OSError:
                same = False
            if not same:
                raise InputError(f"{self.name}: {shown(rel)!r} was changed after study wrote it: {advice}")

    # -- the life of the temporary folder
    def __enter__(self) -> Path:
        import tempfile

        with signals.blocked():
            signals.raise_if_received()
            missing = [p for p in (self.target.parent, *self.target.parent.parents) if not p.exists()]
            try:
                for p in reversed(missing):
                    p.mkdir()
                    self._made.append(p)
                self.tmp = Path(tempfile.mkdtemp(dir=self.target.parent, prefix=f".{self.target.name}.",
                                                 suffix=".tmp"))
            except OSError as exc:
                self._discard()
                raise InputError(f"{self.name}: cannot create the folder ({exc.strerror or exc})") from None
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self.tmp, 0o777 & ~umask)  # mkdtemp makes 0700; the output is an ordinary shared folder
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        with signals.blocked():
            if exc_type is None and not signals.received():
                try:
                    self._commit()
                except BaseException:
                    self._discard()
                    raise
                signals.mark_committed()
                return False
            self._discard()
        signals.raise_if_received()  # a signal a library swallowed: the run did not finish
        return False

    def _discard(self) -> None:
        import shutil

        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        for p in reversed(self._made):
            try:
                p.rmdir()
            except OSError:
                break
        self._made = []

    def _write_manifest(self) -> None:
        files = {rel: {"bytes": p.stat().st_size, "sha256": _file_digest(p)}
                 for rel, p in sorted(_tree(self.tmp).items()) if p.is_file() and not p.is_symlink()}
        doc = {"written_by": f"study {self.command} {__version__}",
               "note": "the files study wrote here; a later run may replace this folder only while they are unchanged",
               "files": files}
        write_json(self.tmp / MANIFEST, doc)

    def _commit(self) -> None:
        import fcntl
        import shutil
        import tempfile

        self._write_manifest()
        parent = self.target.parent
        fd = os.open(parent, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)  # one commit at a time into this parent: concurrent runs never mix
            if self.target.exists() or self.target.is_symlink():
                if self.target.is_symlink() or not self.target.is_dir():
                    raise InputError(f"{self.name}: replaced by something else during the run")
                self._check_replaceable()  # again: another run may have written here meanwhile
                old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{self.target.name}.", suffix=".old"))
                try:
                    os.replace(self.target, old)  # onto the empty folder just made
                except OSError:
                    old.rmdir()
                    raise
                try:
                    os.replace(self.tmp, self.target)
                except BaseException:
                    os.replace(old, self.target)
                    raise
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(self.tmp, self.target)
            self.tmp = None
            self._made = []
        finally:
            os.close(fd)  # releases the lock
