"""SIGINT and SIGTERM for the ``study`` command: one line on stderr, exit 130 / 143, nothing left behind.

A base module (no numpy: the entry point imports it first). Three phases of a command's life:

1. **Start-up** (:func:`install_early`, the first line of the entry point): nothing has been written yet, so a
   signal ends the process at once with ``study: interrupted`` (exit 130, SIGINT) or ``study: terminated``
   (exit 143, SIGTERM), the shell's ``128 + signal`` convention, instead of a traceback from the middle of an
   import.
2. **Running** (:func:`install`, called by :func:`study.cli.main.main`): a signal raises
   :class:`KeyboardInterrupt` (SIGINT) or :class:`Terminated` (SIGTERM, a KeyboardInterrupt subclass, so every
   cleanup written for Ctrl-C runs for ``kill`` too) and is remembered (:func:`received`): a library that
   swallows the exception cannot make the run look finished; an output folder (:class:`study.io.OutputFolder`)
   asks before it is renamed into place and is discarded instead.
3. **Committed** (:func:`mark_committed`, once an output folder is in place): the run's work is done and cannot
   be undone, so a later signal is remembered but ignored (the command ends normally).

A signal that arrives before the interpreter has installed its own handler (the first milliseconds of Python's
start-up, before any code of this package runs) ends the process by the signal itself, which a shell also reports
as status 130 / 143.
"""
from __future__ import annotations

import os
import signal
import sys
from contextlib import contextmanager
from typing import Iterator


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, job schedulers), raised where Ctrl-C raises KeyboardInterrupt."""


#: The signals a command handles, with its exit status (128 + signal number) and its one line on stderr.
SIGNALS = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}

_state = {"received": 0, "committed": False}


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _exit_now(signum: int, frame: object) -> None:  # noqa: ARG001
    status, word = SIGNALS[signum]
    try:
        os.write(2, f"study: {word}\n".encode())
    finally:
        os._exit(status)


def _on_signal(signum: int, frame: object) -> None:  # noqa: ARG001
    if not _state["received"]:
        _state["received"] = signum
    if _state["committed"]:
        return
    raise Terminated if signum == signal.SIGTERM else KeyboardInterrupt


def install_early() -> None:
    """Phase 1: a signal ends the process at once (one line, exit 130 / 143); only for the command's process."""
    if _main_thread():
        for s in SIGNALS:
            signal.signal(s, _exit_now)


def install() -> dict:
    """Phase 2: (re-)install the raising handlers; returns the handlers they replace (for :func:`restore`).
    Call again after importing a library that may have replaced them (an OpenGL binding). A no-op outside the
    main thread (a test calling the command in a thread)."""
    if not _main_thread():
        return {}
    return {s: signal.signal(s, _on_signal) for s in SIGNALS}


def restore(previous: dict) -> None:
    """Put back the handlers :func:`install` replaced and forget every remembered signal."""
    for s, h in previous.items():
        signal.signal(s, h if h is not None else signal.SIG_DFL)
    reset()


def reset() -> None:
    """Forget the remembered signal and the committed state (the start of a command)."""
    _state["received"] = 0
    _state["committed"] = False


def received() -> int:
    """The first handled signal since :func:`reset` (also one blocked and not yet delivered), or 0."""
    if _state["received"]:
        return _state["received"]
    if _main_thread() and hasattr(signal, "sigpending"):
        pending = signal.sigpending()
        for s in SIGNALS:
            if s in pending:
                return int(s)
    return 0


def committed() -> bool:
    """Whether an output folder of this run is in place (phase 3)."""
    return bool(_state["committed"])


def mark_committed() -> None:
    """Enter phase 3 (only while this module's handlers are installed; library callers keep Python's)."""
    if _main_thread() and signal.getsignal(signal.SIGINT) is _on_signal:
        _state["committed"] = True


def raise_if_received() -> None:
    """Raise the exception of a remembered signal (KeyboardInterrupt or :class:`Terminated`), if any, unless the
    run's output is already committed."""
    s = received()
    if s and not _state["committed"]:
        raise Terminated if s == signal.SIGTERM else KeyboardInterrupt


def status_line(exc: BaseException) -> tuple[int, str]:
    """Exit status and stderr line of an interrupted command."""
    s = signal.SIGTERM if isinstance(exc, Terminated) or _state["received"] == signal.SIGTERM else signal.SIGINT
    status, word = SIGNALS[s]
    return status, f"study: {word}\n"


@contextmanager
def blocked() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back (they stay pending, :func:`received` sees them) for a section that must not be
    cut in half: creating, renaming or removing an output folder. A no-op outside the main thread."""
    if not (_main_thread() and hasattr(signal, "pthread_sigmask")):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, set(SIGNALS))
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def ignore() -> None:
    """The command's status is decided and it is about to exit: a signal now changes nothing (no traceback from
    the interpreter's exit)."""
    if _main_thread():
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)


def is_command_process() -> bool:
    """Whether this process is the ``study`` command (its console script or ``python -m study``), not a program
    importing the package."""
    argv = list(getattr(sys, "orig_argv", []) or [])
    if "-m" in argv[1:-1] and argv[argv.index("-m", 1) + 1] in ("study", "study.cli"):
        return True
    return bool(sys.argv) and os.path.basename(sys.argv[0]) in ("study", "study.exe")
