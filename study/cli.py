"""Command-line entry point ``study`` (also ``python -m study``).

Each sub-command lives in its own module, imported only when called, which defines
``add_arguments(parser)`` and ``run(args) -> int``. Any :class:`StudyError` (bad input, degenerate
geometry, no renderer) becomes one line on stderr and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from study.errors import StudyError

#: sub-command -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "calibrate": ("study.cli_calibrate", "self-calibrate intrinsics from rectangle views (Sec. III)"),
    "camera-pose": ("study.cli_pose", "camera rotations relative to a rectangle and between two cameras (Sec. IV-A)"),
    "line-pose": ("study.cli_pose", "line directions from two cameras without point correspondences (Sec. IV-B)"),
    "render-views": ("study.cli_render", "render rectangle views with exact ground truth"),
    "detect-rectangle": ("study.cli_render", "detect a rectangle's corners P1..P4 in an image"),
    "experiment": ("study.cli_experiment", "run Experiment 1 or 2 of Sec. VII in simulation"),
}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit status 2, as argparse itself uses)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="study", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        p.set_defaults(_module=module)
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:  # a command whose module is not part of this build
            if exc.name != module:
                raise
            continue
        mod.add_arguments(name, p)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    mod = importlib.import_module(args._module)
    try:
        return int(mod.run(args) or 0)
    except StudyError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        sys.stderr.write(f"study {args.command}: error: {msg}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("study: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
