"""``hydrofold design FILE_OR_EXAMPLE --out DIR``: optimise the ``[design]`` of a run file.

Progress is one line per iteration (iteration, objective, gradient norm, wall time). Exit
status: 0 completed or stopped at the iteration cap (``DIR/design.json`` says which), 1 the
design failed, 2 bad input, 3 the gradient check (``--check-gradient``) failed or could not be
made, or ``best/`` does not reproduce the design's objective, 130 interrupted (``--resume``
goes on).
"""

from __future__ import annotations

import argparse
import sys

from .. import run as run_layer  # a lazy package: the optimiser is imported after the checks
from ..run.bundled import resolve_run_file
from ..run.config import load_config
from ..run.design.config import design_section
from . import COMMANDS


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``design`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "design", help=COMMANDS["design"],
        description="Optimise the [design] table of a run file (docs/design.md) and write "
                    "DIR/design.json, DIR/best.toml (a run file of the best design), "
                    "DIR/best/ (its run folder), DIR/history.png and DIR/checkpoint.npz; a "
                    "design for yield ([design.robust]) also DIR/start.toml and the yields of "
                    "the start and the best design on the [scatter] sample, DIR/start-yield/ "
                    "and DIR/best-yield/ (--smoke: 2 samples in the design, 4 prints in each "
                    "yield). Exit status: 0 done, 1 failed, 2 bad input, 3 the gradient "
                    "check failed or could not be made or best/ does not reproduce the "
                    "objective, 130 interrupted.")
    p.add_argument("file", metavar="FILE_OR_EXAMPLE",
                   help="a run file with a [design] table, or a bundled design example")
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="continue the design in DIR from its checkpoint")
    p.add_argument("--check-gradient", action="store_true",
                   help="first compare the adjoint gradient with finite differences along "
                        "10 random directions (stored in design.json); a check that fails or "
                        "cannot be made stops the design with exit status 3")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    p.add_argument("--smoke", action="store_true", help="the builder's smoke size")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    path = resolve_run_file(args.file)
    # the run file and its [design] first: an input error is reported before JAX and the
    # solvers are imported (the design checks them again itself)
    design_section(load_config(path))
    design = run_layer.design
    summary = design.design(path, args.out, resume=args.resume,
                            check_gradient=args.check_gradient,
                            progress=design.DesignProgress(quiet=args.quiet), smoke=args.smoke)
    data = summary.data
    if summary.exit_code == 0:
        if not args.quiet:
            values = ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else
                               f"{k} = [{len(v)} cell values]"
                               for k, v in data["variables"].items())
            final = data["objective"][-1] if data["objective"] else float("nan")
            reproduced = data.get("reproduced") or {}
            robust = data.get("robust") is not None
            check = ("; best/ reproduces the objective" if reproduced.get("agrees") else
                     "; WARNING: best/ does not reproduce the objective (design.json, "
                     "reproduced)" if reproduced else "")
            what = "objective"
            if robust:
                # the optimiser's number is the sample average; best/ is the design as drawn
                what = "sample-average objective"
                if reproduced.get("agrees"):
                    check = (f"; best/ reproduces the drawn design's objective "
                             f"({reproduced['objective']:.6g})")
            yields = data.get("yield") or {}
            if "start" in yields and "best" in yields:
                s, b = yields["start"], yields["best"]
                check += (f"; yield on the [scatter] sample: start {s['successes']}/"
                          f"{s['n_samples']}, best {b['successes']}/{b['n_samples']}")
            print(f"{summary.status} after {data['iterations']} iterations, {what} "
                  f"{final:.6g}; best design: {values}{check}; results in "
                  f"{summary.out_dir}")
        return summary.exit_code
    again = f"hydrofold design {args.file} --out {args.out}" + (" --smoke" if args.smoke
                                                               else "")
    hint = f"; continue with: {again} --resume" if summary.status == "interrupted" else ""
    print(f"hydrofold design: {summary.message}{hint}", file=sys.stderr)
    return summary.exit_code
