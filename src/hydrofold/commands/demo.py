"""``hydrofold demo --out DIR``: the ``heart`` example, with the options of ``hydrofold run``."""

from __future__ import annotations

import argparse

from ..run.bundled import examples
from .run import add_common_arguments, execute
from . import COMMANDS

DEMO_EXAMPLE = "heart"


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``demo`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "demo", help=COMMANDS["demo"],
        description=f"Run the {DEMO_EXAMPLE!r} example (the same as hydrofold run "
                    f"{DEMO_EXAMPLE}): a bilayer beam that folds into a heart, with pictures "
                    "and ParaView files.")
    add_common_arguments(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    return execute(examples()[DEMO_EXAMPLE], args, f"hydrofold demo --out {args.out}")
