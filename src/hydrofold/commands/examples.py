"""``hydrofold examples``: the bundled example run files, one line each; ``--copy DIR`` writes
editable copies."""

from __future__ import annotations

import argparse

from ..run.bundled import copy_examples, example_description, examples
from . import COMMANDS


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``examples`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "examples", help=COMMANDS["examples"],
        description="List the bundled example run files (name and description); run one "
                    "with: hydrofold run NAME --out DIR. --copy DIR writes editable copies.")
    p.add_argument("names", nargs="*", metavar="NAME",
                   help="with --copy: the examples to copy (default: all)")
    p.add_argument("--paths", action="store_true", help="print each example's file too")
    p.add_argument("--copy", metavar="DIR", default=None,
                   help="write editable copies of the run files into DIR")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    if args.copy is not None:
        for path in copy_examples(args.copy, args.names or None):
            print(path)
        return 0
    known = examples()
    width = max(len(n) for n in known)
    for name in known:
        line = f"{name:<{width}}  {example_description(known[name])}"
        print(f"{line}  [{known[name]}]" if args.paths else line.rstrip())
    return 0
