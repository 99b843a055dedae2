"""Command-line entry point: ``python -m pipeline <command>`` or ``drive-pipeline <command>``.

User errors (:class:`pipeline.errors.InputError`) are printed as one line on stderr with exit
code 2 and no traceback. Each command lives in ``pipeline/commands/<name>.py`` with
``add_parser(subparsers)`` and ``run(args) -> int``.

Only the named command's module is imported when the command can be told from the arguments
(every stage of ``dvc repro`` is a new process, so start-up time counts); ``--help`` at the top
level imports them all to list them.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from pipeline import __version__
from pipeline.errors import InputError

#: Command modules in ``pipeline.commands``, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "repro",
    "run",
    "stage",
    "report",
    "calibrate",
    "iri",
    "modal",
    "identify",
    "validate",
    "synth",
    "fleet",
    "bench",
)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors exit with code 2 in one line (argparse's default)."""


def command_named(argv: Sequence[str]) -> str | None:
    """The command in ``argv`` when it is told without parsing (after ``--root X``), else None."""
    index = 0
    while index < len(argv):
        token = argv[index]
        if token == "--root":
            index += 2
        elif token.startswith("--root="):
            index += 1
        elif token in COMMANDS:
            return token
        else:
            return None
    return None


def build_parser(commands: Sequence[str] = COMMANDS) -> argparse.ArgumentParser:
    """The argument parser with the given commands (default all of :data:`COMMANDS`)."""
    parser = _Parser(
        prog="python -m pipeline",
        description="Experimental drive analysis: calibrated wheel loads, road roughness, "
        "matched vehicle simulation and reports.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--root", default=".", help="repository root (default: current folder)")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in commands:
        try:
            module = importlib.import_module(f"pipeline.commands.{name}")
        except ModuleNotFoundError as error:
            if error.name == f"pipeline.commands.{name}":
                continue
            raise
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return its exit code (2 for user errors)."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    named = command_named(arguments)
    parser = build_parser((named,) if named else COMMANDS)
    args = parser.parse_args(arguments)
    try:
        return int(args.func(args) or 0)
    except InputError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
