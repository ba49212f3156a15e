"""``hydrofold run FILE_OR_EXAMPLE --out DIR``: follow a run file and write its results.

FILE_OR_EXAMPLE is a TOML run file (``docs/runfiles.md``) or the name of a bundled example
(``hydrofold examples``). Exit status: 0 completed, 1 the solve failed (every converged step is
kept and the summary says where and why), 2 bad input, 130 interrupted (``--resume`` goes on).

The run file (and a resume's fingerprint) is checked before the runner, and with it JAX, numba
and the solvers, is imported: an input error is reported at once.
"""

from __future__ import annotations

import argparse
import shlex
import sys

from .. import run as run_layer  # a lazy package: the runner is imported when a run starts
from ..run.config import load_config
from ..run.fingerprint import check_resume
from ..run.overrides import parse_override
from ..run.bundled import resolve_run_file
from ..run.progress import ProgressReporter
from . import COMMANDS


def add_common_arguments(p: argparse.ArgumentParser) -> None:
    """``--out``, ``--resume``, ``--quiet``, ``--smoke`` (shared with ``hydrofold demo``)."""
    p.add_argument("--out", "-o", required=True, metavar="DIR",
                   help="output folder (created; a run's own files in it are replaced)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in DIR from its last converged step")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    p.add_argument("--smoke", action="store_true",
                   help="the builder's smoke size (a fast check that everything runs)")
    add_set_argument(p)


def add_set_argument(p: argparse.ArgumentParser) -> None:
    """``--set KEY=VALUE`` (repeatable): override a run-file key."""
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   dest="overrides",
                   help="override a run-file key, e.g. --set structure.E_ends=0.1 --set "
                        "schedule.stop='10 degC' (VALUE is TOML; plain text is a string); "
                        "repeatable")


def overrides_of(args) -> dict:
    """The ``--set`` arguments as {key: value} (a later --set of a key wins)."""
    return dict(parse_override(text) for text in args.overrides or ())


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``run`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "run", help=COMMANDS["run"],
        description="Follow a run file (TOML, see docs/runfiles.md) or a bundled example "
                    "and write DIR/result.xdmf, DIR/summary.json, DIR/frames/*.png, "
                    "DIR/folding.gif and DIR/hydrofold.log. Exit status: 0 completed, 1 solve "
                    "failed, 2 bad input, 130 interrupted.")
    p.add_argument("file", metavar="FILE_OR_EXAMPLE",
                   help="a run file, or the name of a bundled example (hydrofold examples)")
    add_common_arguments(p)
    p.set_defaults(func=run)
    return p


def execute(source, args, again: str) -> int:
    """Run ``source`` (a path or a RunConfig) with the CLI arguments; report; exit code."""
    cfg = load_config(source, overrides_of(args))
    if args.resume:
        check_resume(args.out, cfg, args.smoke)  # refused before any user code is executed
    summary = run_layer.run(cfg, args.out, resume=args.resume,
                            progress=ProgressReporter(quiet=args.quiet), smoke=args.smoke)
    # the run's warnings reached stderr once already, as they were logged (cli.py)
    if summary.status == "completed":
        files = ", ".join(summary.data.get("files", {}).values())
        if summary.checks_failed:  # results written, but not what the run promised
            print(f"hydrofold {args.command}: error: {summary.message}; results in "
                  f"{summary.out_dir} ({files})", file=sys.stderr)
        elif not args.quiet:
            print(f"{summary.message}; results in {summary.out_dir} ({files})")
        return summary.exit_code
    if args.smoke:
        again += " --smoke"
    again += "".join(f" --set {shlex.quote(text)}" for text in args.overrides or ())
    hint = f"; continue with: {again} --resume" if summary.status == "interrupted" else \
        f"; converged steps are kept in {summary.out_dir}"
    kind = "" if summary.status == "interrupted" else "error: "
    print(f"hydrofold {args.command}: {kind}{summary.message}{hint}", file=sys.stderr)
    return summary.exit_code


def run(args) -> int:
    """``hydrofold run``; raises ConfigError on bad input (exit 2 through the CLI)."""
    path = resolve_run_file(args.file)
    return execute(path, args, f"hydrofold run {args.file} --out {args.out}")
