"""Command-line entry point: ``python -m pipeline <command>`` or ``drive-pipeline <command>``.

User errors (:class:`pipeline.errors.InputError`, and usage errors) exit with code 2 and no
traceback: one line on stderr, or with ``--json`` one JSON document on stdout,
``{"error": {"file", "where", "expected", "found", "fix", "message"}}`` (stdout then holds
either the result or the error, and stderr only progress). A closed stdout (``| head``) ends
the command quietly with exit code 141, as a process killed by SIGPIPE. Each command lives in
``pipeline/commands/<name>.py`` with ``add_parser(subparsers)`` and ``run(args) -> int``.

Only the named command's module is imported when the command can be told from the arguments
(every stage of ``dvc repro`` is a new process, so start-up time counts); ``--help`` at the top
level imports them all to list them.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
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
    "import",
    "export",
)

#: Commands whose module name differs from the command (``import`` is a Python keyword).
MODULES: dict[str, str] = {"import": "import_"}


#: When set (by ``repro`` for the stages ``dvc repro`` runs), a user error is also written
#: there as JSON, so that the caller can tell it from a failure of dvc itself.
ERROR_FILE_ENV = "PIPELINE_ERROR_FILE"

#: Exit code when stdout was closed by the reader (128 + SIGPIPE, what a shell reports).
EXIT_CLOSED_PIPE = 141

_RST_ROLE = re.compile(r":[a-z]+:`~?([^`]*)`")


def plain(text: str | None) -> str | None:
    """Help text without reStructuredText markup (docstrings double as ``--help`` text)."""
    if text is None:
        return None
    return _RST_ROLE.sub(r"\1", text).replace("``", "").replace("`", "")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose help has no RST markup and whose usage errors exit with 2: one
    line on stderr (argparse's default), or a JSON error on stdout when ``--json`` is given."""

    json_errors = False

    def format_help(self) -> str:
        return plain(super().format_help())

    def format_usage(self) -> str:
        return plain(super().format_usage())

    def error(self, message: str):
        if _Parser.json_errors:
            _print_json_error(
                {
                    "file": "command line",
                    "where": self.prog,
                    "expected": "valid arguments (see --help)",
                    "found": message,
                    "fix": f"{self.prog} --help",
                    "message": f"{self.prog}: error: {message}",
                }
            )
            self.exit(2)
        super().error(message)


def _print_json_error(fields: dict[str, str]) -> None:
    print(json.dumps({"error": fields}, indent=2, sort_keys=True))


def _record_error(error: InputError) -> None:
    target = os.environ.get(ERROR_FILE_ENV)
    if target:
        try:
            with open(target, "w", encoding="utf-8") as handle:
                json.dump(error.as_dict(), handle, sort_keys=True)
        except OSError:
            pass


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
            module = importlib.import_module(f"pipeline.commands.{MODULES.get(name, name)}")
        except ModuleNotFoundError as error:
            if error.name == f"pipeline.commands.{MODULES.get(name, name)}":
                continue
            raise
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return its exit code (2 for user errors, 141 for a closed stdout)."""
    arguments = list(sys.argv[1:] if argv is None else argv)
    _Parser.json_errors = "--json" in arguments
    try:
        named = command_named(arguments)
        parser = build_parser((named,) if named else COMMANDS)
        args = parser.parse_args(arguments)
        try:
            code = int(args.func(args) or 0)
        except InputError as error:
            _record_error(error)
            if getattr(args, "json", False):
                _print_json_error(error.as_dict())
            else:
                print(f"error: {error}", file=sys.stderr)
            code = 2
        except KeyboardInterrupt:
            print("error: interrupted", file=sys.stderr)
            code = 130
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_CLOSED_PIPE
    finally:
        _Parser.json_errors = False
    return code


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the flush at exit does not fail on the closed pipe."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout replaced by an object without a file (tests)
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
