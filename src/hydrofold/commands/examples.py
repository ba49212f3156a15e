"""``hydrofold examples``: the bundled example run files, one line each."""

from __future__ import annotations

import argparse


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``examples`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "examples", help="list the bundled examples",
        description="List the bundled example run files (name and description); run one "
                    "with: hydrofold run NAME --out DIR.")
    p.add_argument("--paths", action="store_true", help="print each example's file too")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from ..io.config import example_description, examples

    known = examples()
    if not known:
        print("no bundled examples (hydrofold.structures.EXAMPLES is empty)")
        return 0
    width = max(len(n) for n in known)
    for name in sorted(known):
        line = f"{name:<{width}}  {example_description(known[name])}"
        print(f"{line}  [{known[name]}]" if args.paths else line.rstrip())
    return 0
