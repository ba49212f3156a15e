"""The ``hydrofold`` command line: a thin layer over the Python API.

Each subcommand lives in a module of :mod:`hydrofold.commands` that defines
``register(subparsers)``; the parser sets ``func(args) -> int``. Errors in the input
(:class:`~hydrofold.errors.ConfigError`) print one line and exit with status 2; a failed solve
exits with status 1 after saying where and why. The library names its inputs by their run-file
or argument names (``out_dir``, ``resume``, ``run_file``); :data:`FLAGS` says which command-line
argument each one is, so that an error names what the user typed.
"""

from __future__ import annotations

import argparse
import os
import importlib
import logging
import pkgutil
import sys

from . import __version__, commands
from .errors import ConfigError, ConvergenceError, HydrofoldError
from .run import RunFileError

#: Library field names of inputs that the command line takes as arguments.
FLAGS = {"out_dir": "--out", "resume": "--resume", "run_file": "FILE", "copy": "--copy",
         "overrides": "--set", "scheduler": "--scheduler", "workers": "--workers",
         "folder": "DIR", "field": "--field", "step": "--step", "colormap": "--colormap",
         "check_gradient": "--check-gradient", "dpi": "--dpi"}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default prints usage too)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hydrofold", description="Simulate and design self-folding "
                     "hydrogel/polymer structures.")
    parser.add_argument("--version", action="version", version=f"hydrofold {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        if hasattr(module, "register"):
            module.register(sub)
    return parser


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
    parser = build_parser()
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
        if isinstance(exc, RunFileError):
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
