"""``hydrofold sweep FILE --out DIR``: the cases of a run file's ``[sweep]`` table on Dask, a
table of their results and a map of one measure (:mod:`hydrofold.run.sweep`); or the samples
of its ``[scatter]`` table and their yield (:mod:`hydrofold.run.scatter_spec`).

One line per finished case on stderr (``--quiet``: none); at the end the table, the map and the
number of failed cases (a scatter: the yield, its interval and the leading parameters).
Exit status: 0 every case completed, 1 some case failed (the others
are in the table), 2 bad input, 130 interrupted (a re-run skips the finished cases).
"""

from __future__ import annotations

import argparse
import sys

from .. import run as run_layer  # a lazy package: the sweep's engine is imported after the checks
from ..errors import ConfigError
from ..run.bundled import resolve_run_file
from ..run.config import load_config
from ..run.scatter_spec import summary_line, sweep_study
from .run import add_set_argument, overrides_of
from . import COMMANDS


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "sweep", help=COMMANDS["sweep"],
        description="Run every case of the run file's [sweep] table (a grid or a Latin "
                    "hypercube over run-file keys) on a Dask cluster, each in DIR/cases/; "
                    "write DIR/sweep.csv (and sweep.parquet with pyarrow), DIR/map.png and "
                    "DIR/sweep.json. A [scatter] table instead runs its samples and writes "
                    "their yield to DIR/yield.json and DIR/yield.png. A re-run skips "
                    "finished cases.")
    p.add_argument("file", metavar="FILE_OR_EXAMPLE",
                   help="a run file with a [sweep] or [scatter] table, or a bundled example "
                        "(sweep-hinge, yield-hinged-square)")
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a running Dask scheduler (tcp://host:8786, or tls://host:8786 with "
                        "Dask's TLS configuration distributed.comm.tls.*); default: a local "
                        "cluster of worker processes")
    p.add_argument("--dashboard", metavar="HOST:PORT", default=None,
                   help="where the local cluster serves its dashboard (default "
                        "127.0.0.1:0: this machine only, a free port; :8787 for every "
                        "interface)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--smoke", action="store_true",
                   help="the builder's smoke size and a grid's first and last values only")
    p.add_argument("--quiet", "-q", action="store_true", help="no line per case")
    add_set_argument(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    if args.workers is not None and args.workers < 1:
        raise ConfigError("workers", f"{args.workers} is outside the allowed range: "
                          "integers >= 1")

    # the run file and its [sweep] or [scatter] first: an input error is reported before
    # Dask, JAX and the solvers are imported (the sweep checks every case's values again)
    cfg = load_config(resolve_run_file(args.file), overrides_of(args))
    sweep_study(cfg, args.smoke)

    def on_case(row, done: int, total: int) -> None:
        if args.quiet:
            return
        what = "skipped (finished before)" if row.skipped else \
            f"{row.status} in {row.wall_time_s:.1f} s"
        if row.status != "completed":
            what += f": {row.message}"
        print(f"[{done}/{total}] {row.name}: {what}", file=sys.stderr, flush=True)

    result = run_layer.sweep.sweep(args.file, args.out, scheduler=args.scheduler,
                                   workers=args.workers, smoke=args.smoke,
                                   overrides=overrides_of(args), on_case=on_case,
                                   dashboard=args.dashboard)
    files = ", ".join(result.files.values())
    if result.interrupted:
        finished = sum(c.status != "interrupted" for c in result.cases)
        print(f"hydrofold sweep: interrupted after {finished} of {len(result.cases)} cases "
              f"(the table in {result.out_dir} has them); run the same command again to go "
              "on (finished cases are skipped)", file=sys.stderr)
        return 130
    failed = result.n_failed
    if not args.quiet:
        print(f"{len(result.cases)} cases, {failed} failed; results in {result.out_dir} "
              f"({files})")
    if result.yield_report is not None:
        # the study's answer, also with --quiet
        print(summary_line(result.yield_report))
    return 1 if failed else 0
