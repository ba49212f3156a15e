"""The ``hydrofold`` command line: a thin layer over the Python API.

Each subcommand lives in a module of :mod:`hydrofold.commands` that defines
``register(subparsers)``; the parser sets ``func(args) -> int``. Only the module of the command
that runs is imported (:data:`hydrofold.commands.COMMANDS` lists them all for ``--help``), so
that the help, ``info``, ``examples``, ``plot`` and every input error answer without waiting
for JAX, numba and the solvers (``benchmarks/startup.py``). Errors in the input
(:class:`~hydrofold.errors.ConfigError`) print one line and exit with status 2; a failed solve
exits with status 1 after saying where and why; a run whose results are written but one of its
self-checks failed (summary.json ``checks_failed``; a gradient check of ``design``) with 3.
The library names its inputs by their run-file or argument names (``out_dir``, ``resume``,
``run_file``); :data:`FLAGS` says which command-line argument each one is, so that an error
names what the user typed.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

from . import __version__
from .commands import COMMANDS
from . import run as run_layer  # a lazy package: nothing of it is imported until used
from .errors import ConfigError, ConvergenceError, HydrofoldError

#: Library field names of inputs that the command line takes as arguments.
FLAGS = {"out_dir": "--out", "resume": "--resume", "run_file": "FILE", "copy": "--copy",
         "overrides": "--set", "scheduler": "--scheduler", "workers": "--workers",
         "folder": "DIR", "field": "--field", "step": "--step", "colormap": "--colormap",
         "check_gradient": "--check-gradient", "dpi": "--dpi", "dashboard": "--dashboard"}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default prints usage too)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``hydrofold`` parser with the arguments of ``command`` (None: of every command);
    the other commands are listed with their help only, their modules not imported."""
    parser = _Parser(prog="hydrofold", description="Simulate and design self-folding "
                     "hydrogel/polymer structures.")
    parser.add_argument("--version", action="version", version=f"hydrofold {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, text in COMMANDS.items():
        if command is None or name == command:
            # the named, checked exception to "no imports inside functions": a command's
            # module (and what it imports) is loaded only when that command runs
            importlib.import_module(f"{__package__}.commands.{name}").register(sub)
        else:
            sub.add_parser(name, help=text, add_help=False)
    return parser


def command_of(argv: list[str]) -> str | None:
    """The subcommand named in ``argv`` (the first word that is not an option), if any."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


class _Console(logging.Formatter):
    """Log records on stderr in the command's one style: ``hydrofold run: warning: ...``,
    ``hydrofold run: error: ...`` (``-v``: ``hydrofold run: debug: logger: ...``). Tracebacks
    stay in the run's log file."""

    def __init__(self, command: str):
        super().__init__()
        self.prefix = f"hydrofold {command}" if command else "hydrofold"

    def format(self, record: logging.LogRecord) -> str:
        if record.levelno >= logging.ERROR:
            kind = "error"
        elif record.levelno >= logging.WARNING:
            kind = "warning"
        else:
            kind = f"{record.levelname.lower()}: {record.name}"
        return f"{self.prefix}: {kind}: {record.getMessage()}"


def _console_handler(command: str, verbose: bool) -> logging.Handler:
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(logging.DEBUG if verbose else logging.WARNING)
    handler.setFormatter(_Console(command))
    # records the command reports itself (a failed run, with its hint) are not repeated
    handler.addFilter(lambda record: getattr(record, "console", True))
    return handler


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = command_of(argv)
    parser = build_parser(command) if command else build_parser("")
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    root = logging.getLogger()
    handler = _console_handler(args.command, args.verbose)
    saved_level = root.level
    root.addHandler(handler)
    root.setLevel(logging.DEBUG if args.verbose else logging.WARNING)
    try:
        return _dispatch(args)
    finally:
        root.removeHandler(handler)
        root.setLevel(saved_level)


def _dispatch(args) -> int:
    try:
        return int(args.func(args) or 0)
    except ConfigError as exc:
        if isinstance(exc, run_layer.RunFileError):
            origin = FLAGS.get(exc.origin, exc.origin)
            text = f"{exc.source}: {exc.field}: {exc.message}" + (
                f" (from {origin} {exc.override})" if exc.override else "")
        else:
            text = f"{FLAGS.get(exc.field, exc.field)}: {exc.message}"
        print(f"hydrofold {args.command}: error: {text}", file=sys.stderr)
        return 2
    except ConvergenceError as exc:
        print(f"hydrofold {args.command}: error: solve failed: {exc}", file=sys.stderr)
        return 1
    except HydrofoldError as exc:
        print(f"hydrofold {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"hydrofold {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of the output went away (``hydrofold examples | head``): stop quietly;
        # point stdout at devnull so that the interpreter's final flush does not fail too
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
