"""Command-line entry point ``study`` (also ``python -m study``).

Each sub-command lives in its own module, imported only when called, which defines
``add_arguments(parser)`` and ``run(args) -> int`` and prints one JSON object on stdout. Any :class:`StudyError`
(bad input, degenerate geometry, no renderer) or OSError becomes one line on stderr and exit status 2, never a
traceback (control characters in the message, e.g. a newline in a file name, are escaped); an unexpected exception
(a bug) is one line too, with exit status 1 (``STUDY_DEBUG=1`` re-raises it). SIGINT (Ctrl-C) at any time, even
while a library has installed its own handler, exits with status 130 and ``study: interrupted``; SIGTERM (``kill``,
``timeout``) with 143 and ``study: terminated``; an interrupted run leaves no file behind (:mod:`study.signals`,
:class:`study.io.OutputFolder`).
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


def _json_indent(text: str) -> int:
    """``--json-indent N``: 0..16 spaces (:data:`study.cli.checks.JSON_INDENT`)."""
    try:
        n = int(text)
    except ValueError:
        n = -1
    if not 0 <= n <= 16:
        raise argparse.ArgumentTypeError(f"expected a number of spaces 0..16, got {text!r}")
    return n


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
        p.add_argument("--json-indent", type=_json_indent, default=None, metavar="N",
                       help="indent the printed JSON by N spaces (default: one compact line)")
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


def _shown(name: object) -> str:
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(name))


def guard_sigint() -> None:
    """(Re-)install the handlers that turn SIGINT and SIGTERM into exceptions and remember them
    (:func:`study.signals.install`); call after importing a library that may have replaced them (the renderer's)."""
    from study import signals

    signals.install()


def interrupted() -> bool:
    """Whether SIGINT or SIGTERM arrived since :func:`main` started (a library may have swallowed the exception)."""
    from study import signals

    return bool(signals.received())


def main(argv: list[str] | None = None) -> int:
    from study import signals

    previous = signals.install()
    signals.reset()
    try:
        try:
            rc = _main(argv)
            signals.raise_if_received()  # a library swallowed the exception; nothing was committed
            return rc
        except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM (study.signals.Terminated)
            with signals.blocked():
                status, line = signals.status_line(exc)
                sys.stderr.write(line)
                sys.stderr.flush()
            return status
    finally:
        if signals.is_command_process():
            signals.ignore()  # the status is decided: nothing may turn the exit into a traceback now
        else:
            signals.restore(previous)  # an in-process caller (a test) keeps its own handlers


def _main(argv: list[str] | None) -> int:
    from study import signals

    parser = build_parser()
    args = parser.parse_args(argv)
    import study.cli.checks

    study.cli.checks.JSON_INDENT = getattr(args, "json_indent", None)
    debug = bool(os.environ.get("STUDY_DEBUG"))
    with warnings.catch_warnings():
        # numpy's overflow/invalid-value RuntimeWarnings on hostile numbers (and library deprecation notes)
        # would put extra lines on stderr: the error contract is ONE line. STUDY_DEBUG=1 shows them.
        if not debug and not sys.warnoptions:
            warnings.simplefilter("ignore")
        try:
            mod = importlib.import_module(args._module)
            return int(mod.run(args) or 0)
        except StudyError as exc:
            signals.raise_if_received()
            sys.stderr.write(f"study {args.command}: error: {_one_line(exc)}\n")
            return 2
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
            signals.raise_if_received()
            sys.stderr.write(f"study {args.command}: internal error: {exc.__class__.__name__}: {_one_line(exc, True)} "
                             "(STUDY_DEBUG=1 for the traceback)\n")
            return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
