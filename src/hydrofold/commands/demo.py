"""``hydrofold demo --out DIR``: the ``heart`` example (or, until it exists, the built-in
clamped gel/polymer ``bilayer``), with the options of ``hydrofold run``."""

from __future__ import annotations

import argparse

from .run import add_common_arguments, execute

DEMO_EXAMPLE = "heart"


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``demo`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "demo", help=f"run the {DEMO_EXAMPLE!r} example",
        description=f"Run the {DEMO_EXAMPLE!r} example (hydrofold run {DEMO_EXAMPLE}); "
                    "where it is not bundled, a clamped gel/polymer bilayer.")
    add_common_arguments(p)
    p.set_defaults(func=run)
    return p


def demo_source():
    """The demo's run file, or a RunConfig of the built-in bilayer."""
    from ..io.config import config_from_dict, examples
    from ..runner import DEMO_FALLBACK

    known = examples()
    if DEMO_EXAMPLE in known:
        return known[DEMO_EXAMPLE]
    return config_from_dict(DEMO_FALLBACK, source="<demo: bilayer>")


def run(args) -> int:
    return execute(demo_source(), args, f"hydrofold demo --out {args.out}")
