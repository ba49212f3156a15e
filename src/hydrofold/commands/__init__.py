"""Subcommands of the ``hydrofold`` command line; each module defines ``register(subparsers)``."""
