"""``hydrofold sweep FILE --out DIR``: the cases of a run file's ``[sweep]`` table on Dask, a
table of their results and a map of one measure (:mod:`hydrofold.run.sweep`).

One line per finished case on stderr (``--quiet``: none); at the end the table, the map and the
number of failed cases. Exit status: 0 every case completed, 1 some case failed (the others
are in the table), 2 bad input, 130 interrupted (a re-run skips the finished cases).
"""

from __future__ import annotations

import argparse
import sys

from ..errors import ConfigError
from ..run.sweep import CaseResult, sweep
from .run import add_set_argument, overrides_of


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand (``func=run``)."""
    p = subparsers.add_parser(
        "sweep", help="run a design sweep ([sweep] table) on Dask",
        description="Run every case of the run file's [sweep] table (a grid or a Latin "
                    "hypercube over run-file keys) on a Dask cluster, each in DIR/cases/; "
                    "write DIR/sweep.csv (and sweep.parquet with pyarrow), DIR/map.png and "
                    "DIR/sweep.json. A re-run skips finished cases.")
    p.add_argument("file", metavar="FILE_OR_EXAMPLE",
                   help="a run file with a [sweep] table, or a bundled example (sweep-hinge)")
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a running Dask scheduler (tcp://host:8786); default: a local "
                        "cluster of worker processes")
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

    def on_case(row: CaseResult, done: int, total: int) -> None:
        if args.quiet:
            return
        what = "skipped (finished before)" if row.skipped else \
            f"{row.status} in {row.wall_time_s:.1f} s"
        if row.status != "completed":
            what += f": {row.message}"
        print(f"[{done}/{total}] {row.name}: {what}", file=sys.stderr, flush=True)

    result = sweep(args.file, args.out, scheduler=args.scheduler, workers=args.workers,
                   smoke=args.smoke, overrides=overrides_of(args), on_case=on_case)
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
    return 1 if failed else 0
