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
         "check_gradient": "--check-gradient"}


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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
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
        print(f"hydrofold {args.command}: solve failed: {exc}", file=sys.stderr)
        return 1
    except HydrofoldError as exc:
        print(f"hydrofold {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"hydrofold {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
