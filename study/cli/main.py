"""Command-line entry point ``study`` (also ``python -m study``).

Each sub-command lives in its own module, imported only when called, which defines
``add_arguments(parser)`` and ``run(args) -> int`` and prints one JSON object on stdout. Any :class:`StudyError`
(bad input, degenerate geometry, no renderer) or OSError becomes one line on stderr and exit status 2, never a
traceback (control characters in the message, e.g. a newline in a file name, are escaped); an unexpected exception
(a bug) is one line too, with exit status 1 (``STUDY_DEBUG=1`` re-raises it). SIGINT (Ctrl-C) at any time, even
while a library has installed its own handler, exits with status 130 and ``study: interrupted``.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

from study.errors import StudyError

#: sub-command -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "calibrate": ("study.cli.calibrate", "self-calibrate intrinsics from rectangle views (Sec. III)"),
    "calibrate-images": ("study.cli.calibrate_images",
                         "self-calibrate intrinsics and lens distortion from photographs of a rectangle or chessboard"),
    "undistort": ("study.cli.undistort", "remove the lens distortion of a calibration (camera.yml) from photographs"),
    "camera-pose": ("study.cli.pose", "camera rotations relative to a rectangle and between two cameras (Sec. IV-A)"),
    "line-pose": ("study.cli.pose", "line directions from two cameras without point correspondences (Sec. IV-B)"),
    "render-views": ("study.cli.render", "render rectangle views with exact ground truth"),
    "detect-rectangle": ("study.cli.render", "detect a rectangle's corners P1..P4 in an image"),
    "plane-pose": ("study.cli.pose", "the normal of a plane through points seen by two cameras (Sec. IV-B2)"),
    "cuboid-pose": ("study.cli.pose", "the rotation of a cuboid from three edges seen by two cameras (Sec. IV-B2)"),
    "experiment": ("study.cli.experiment", "run Experiment 1 or 2 of Sec. VII in simulation"),
}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit status 2, as argparse itself uses)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    from study import __version__

    parser = _Parser(prog="study", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"study {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_, formatter_class=argparse.RawDescriptionHelpFormatter)
        p.set_defaults(_module=module)
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:  # a command whose module is not part of this build
            if exc.name != module:
                raise
            continue
        mod.add_arguments(name, p)
    return parser


#: Longest error message printed (an echoed hostile value can be arbitrarily long).
MAX_MESSAGE = 400


def _one_line(exc: BaseException, first_line: bool = False) -> str:
    """The message of ``exc`` on one line: control characters escaped (``first_line``: only its first line, for a
    bug's message), at most :data:`MAX_MESSAGE` characters."""
    text = str(exc).strip()
    if first_line and text:
        text = text.splitlines()[0]
    line = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text) if text else exc.__class__.__name__
    return line if len(line) <= MAX_MESSAGE else line[:MAX_MESSAGE - 3] + "..."


_interrupted = False


def _shown(name: object) -> str:
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(name))


def _on_sigint(signum, frame) -> None:  # noqa: ARG001
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def guard_sigint() -> None:
    """(Re-)install the handler that turns SIGINT into KeyboardInterrupt and remembers it; call after importing a
    library that may have replaced it (the renderer's)."""
    import signal

    try:
        signal.signal(signal.SIGINT, _on_sigint)
    except ValueError:  # not the main thread (tests calling main in a thread)
        pass


def interrupted() -> bool:
    """Whether SIGINT arrived since :func:`main` started (a library may have swallowed the KeyboardInterrupt)."""
    return _interrupted


def main(argv: list[str] | None = None) -> int:
    global _interrupted
    _interrupted = False
    guard_sigint()
    try:
        return _main(argv)
    except KeyboardInterrupt:
        sys.stderr.write("study: interrupted\n")
        return 130


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = bool(os.environ.get("STUDY_DEBUG"))
    with warnings.catch_warnings():
        # numpy's overflow/invalid-value RuntimeWarnings on hostile numbers (and library deprecation notes)
        # would put extra lines on stderr: the error contract is ONE line. STUDY_DEBUG=1 shows them.
        if not debug and not sys.warnoptions:
            warnings.simplefilter("ignore")
        try:
            mod = importlib.import_module(args._module)
            rc = int(mod.run(args) or 0)
            if _interrupted:
                raise KeyboardInterrupt
            return rc
        except StudyError as exc:
            if _interrupted:
                raise KeyboardInterrupt from None
            sys.stderr.write(f"study {args.command}: error: {_one_line(exc)}\n")
            return 2
        except KeyboardInterrupt:
            sys.stderr.write("study: interrupted\n")
            return 130
        except RecursionError:
            sys.stderr.write(f"study {args.command}: error: input nested too deeply\n")
            return 2
        except OSError as exc:  # unreadable/unwritable paths the commands did not name themselves
            where = f"{_shown(exc.filename)}: " if getattr(exc, "filename", None) else ""
            sys.stderr.write(f"study {args.command}: error: {where}{exc.strerror or _one_line(exc)}\n")
            return 2
        except Exception as exc:  # a bug, not bad input: still one line (STUDY_DEBUG=1 for the traceback)
            if debug:
                raise
            if _interrupted:
                raise KeyboardInterrupt from None
            sys.stderr.write(f"study {args.command}: internal error: {exc.__class__.__name__}: {_one_line(exc, True)} "
                             "(STUDY_DEBUG=1 for the traceback)\n")
            return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
