"""Design sweeps: ``hydrofold sweep FILE --out DIR`` runs every case of a run file's
``[sweep]`` table (:mod:`hydrofold.run.sweep_spec`) on Dask and tabulates the results.

Each case is a run of the file with the case's values as overrides
(:func:`hydrofold.run.runner.run`, the runner of ``hydrofold run``), in its own folder
``DIR/cases/NNN-key=value-...``; it computes exactly what ``hydrofold run FILE --set
key=value ...`` computes. The cases run on a ``dask.distributed`` cluster: by default a
``LocalCluster`` of worker processes (processes, not threads: numba's and JAX's compiled
kernels and their thread pools belong to one process each), one per core; ``scheduler`` names
an existing cluster instead (its workers must see DIR and the run file's folder). A failed case
is recorded with its message and the others go on; a re-run skips the cases whose folder
holds a completed run of the same settings. At the end:

- ``DIR/sweep.csv`` (and ``DIR/sweep.parquet`` where pyarrow is installed): one row per case,
  the swept inputs in the file's units, ``status``, ``message``, the final measures
  (flattened: ``name[0]``, ``name[1]``, ``name.key``) and ``wall_time_s``;
- ``DIR/map.png``: the ``[sweep] map`` measure over the first one or two swept parameters;
- ``DIR/sweep.json``: the same rows and the sweep's settings.

Each local worker process gets ``max(1, cores // workers)`` threads for MKL (PARDISO), OpenMP,
OpenBLAS and numba (and XLA's single-threaded kernels at one thread) through its environment
(:func:`worker_environment`), so that workers x threads = cores: PARDISO's sums depend on its
thread count, so a case computed by a worker equals the same run computed alone with that
many threads (``[solver] threads``), bit for bit. The workers of a ``scheduler`` keep their
own settings.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import json
import logging
import math
import os
import time
from collections.abc import Callable, Mapping
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .._threads import available_cores, thread_environment, threads_per_worker
from ..errors import ConfigError, did_you_mean, listing
from ..io.atomic import atomic_path, write_json_atomic, write_text_atomic
from ..viz.sweep_map import plot_sweep_map
from .bundled import resolve_run_file
from .config import RunFileError, config_from_dict, load_config
from .fingerprint import what_changed
from .summary import SUMMARY
from .runner import run
from .scatter import write_yield
from .scatter_spec import sweep_study
from .sweep_spec import Case, SweepSpec, flatten_measures

log = logging.getLogger(__name__)

__all__ = ["CaseResult", "SweepResult", "require_distributed", "run_case", "sweep",
           "worker_environment"]

CASES = "cases"
TABLE = "sweep.csv"
PARQUET = "sweep.parquet"
MAP = "map.png"
RECORD = "sweep.json"


def worker_environment(workers: int, cores: int | None = None) -> dict[str, Any]:
    """The environment each of ``workers`` local worker processes starts with (Dask's
    ``distributed.nanny.pre-spawn-environ``, applied before the worker imports NumPy, numba,
    JAX or MKL): ``threads_per_worker(workers, cores)`` threads in every library, so that
    workers x threads = cores (Dask alone would give one thread; inheriting this process's
    would give every worker every core), the same count in every worker, so that a case
    equals the same run computed alone with that many threads (``[solver] threads``)."""
    environ: dict[str, Any] = {"MALLOC_TRIM_THRESHOLD_": 65536}
    environ.update(thread_environment(threads_per_worker(workers, cores)))
    return environ


@dataclass(frozen=True)
class CaseResult:
    """One row of the table: the case, its ``status`` (``completed``, ``failed``,
    ``interrupted``; ``check failed``: it completed but a self-check of the run failed;
    ``invalid``: its values were refused before it ran), one-line
    ``message``, ``measures`` (flattened final measures), ``wall_time_s`` and ``skipped``
    (a finished run found in its folder)."""

    index: int
    name: str
    inputs: Mapping[str, Any]
    status: str
    message: str = ""
    measures: Mapping[str, Any] = field(default_factory=dict)
    wall_time_s: float = 0.0
    skipped: bool = False


@dataclass(frozen=True)
class SweepResult:
    """What :func:`sweep` returns: the folder, the rows in case order and the files."""

    out_dir: Path
    spec: SweepSpec
    cases: tuple[CaseResult, ...]
    files: Mapping[str, str]
    #: Ctrl-C stopped it: the unfinished cases are rows of status "interrupted" (a re-run
    #: runs them and skips the finished ones)
    interrupted: bool = False
    #: a ``[scatter]`` study: the content of ``yield.json`` (:mod:`hydrofold.run.scatter`)
    yield_report: Mapping[str, Any] | None = None

    @property
    def n_failed(self) -> int:
        return sum(c.status != "completed" for c in self.cases)


def run_case(data: Mapping[str, Any], source: str, base_dir: str,
             overrides: Mapping[str, Any], folder: str, smoke: bool) -> dict[str, Any]:
    """Run one case (in a Dask worker or here): the run file's dict ``data`` with
    ``overrides`` into ``folder``. Never raises: a failure is returned as its status and
    message. Returns ``status``, ``message``, ``final_measures``, ``wall_time_s``."""
    t0 = time.perf_counter()
    try:
        cfg = config_from_dict(data, source, base_dir, overrides, origin="sweep.parameters")
        summary = run(cfg, folder, smoke=smoke)
        # results written but a self-check failed: not a completed case (counted as failed,
        # redone by a re-run)
        status = "check failed" if summary.checks_failed else summary.status
        return {"status": status, "message": summary.message,
                "final_measures": summary.data.get("final_measures"),
                "wall_time_s": float(summary.wall_time_s)}
    except ConfigError as exc:
        message = str(exc)
    except Exception as exc:  # noqa: BLE001 (a case's failure must not stop the sweep)
        log.exception("case %s failed", folder)
        message = f"{type(exc).__name__}: {exc}".splitlines()[0]
    return {"status": "failed", "message": message, "final_measures": None,
            "wall_time_s": time.perf_counter() - t0}


def _finished(folder: Path, cfg, overrides: Mapping[str, Any], smoke: bool) -> dict | None:
    """The summary of a completed run of these settings in ``folder``, or None; a completed
    run of other settings (a changed user module, mesh or target file, another hydrofold)
    is run again, and the console says why in one line."""
    try:
        summary = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if summary.get("status") != "completed":
        return None
    change = what_changed(summary, cfg, smoke)
    if change is None and (summary.get("overrides") or {}) != dict(overrides):
        change = "other overrides"
    if change is not None:
        log.warning("case %s ran before with other settings (%s): running it again",
                    folder.name, change)
        return None
    return summary


#: Where a local cluster's dashboard listens unless asked otherwise: this machine only, on a
#: free port (``dashboard = ":8787"`` serves every interface)
DASHBOARD = "127.0.0.1:0"
#: Dask's configuration keys that a ``tls://`` scheduler needs (set in Dask's config files or
#: as ``DASK_DISTRIBUTED__COMM__TLS__CA_FILE`` and the like)
TLS_KEYS = {"tls_ca_file": "distributed.comm.tls.ca-file",
            "tls_client_cert": "distributed.comm.tls.client.cert"}


def require_distributed(field: str = "sweep") -> None:
    """A ConfigError naming ``field`` where dask.distributed, the engine of sweeps (the
    ``[sweep]`` extra), is not installed."""
    if importlib.util.find_spec("distributed") is None:
        raise ConfigError(field, "needs dask.distributed, which is not installed: "
                          "pip install -e \".[sweep]\" (or pip install distributed)")


def _client(scheduler: str | None, workers: int | None, dashboard: str | None = None):
    """A dask.distributed Client: of the cluster at ``scheduler``, or of a new LocalCluster
    of ``workers`` processes (default: one per core) with ``cores // workers`` threads each
    (:func:`worker_environment`) that serve their dashboard at ``dashboard`` (default
    :data:`DASHBOARD`: this machine only).
    A ``tls://`` scheduler is reached with Dask's TLS configuration
    (``distributed.comm.tls.*``, read by :class:`distributed.Security`)."""
    # distributed is the optional engine of sweeps: loaded only when a sweep runs
    require_distributed()
    import dask  # noqa: PLC0415 (optional dependency, the [sweep] extra)
    from distributed import Client, LocalCluster, Security  # noqa: PLC0415 (optional)
    from distributed.comm.registry import backends  # noqa: PLC0415 (optional dependency)

    if scheduler is not None:
        scheme = scheduler.split("://")[0] if "://" in scheduler else "tcp"
        if scheme not in backends:
            raise ConfigError("scheduler", f"{scheduler!r}: unknown protocol {scheme!r}"
                              f"{did_you_mean(scheme, backends)}; allowed: "
                              f"{listing(backends)}")
        security = None  # tcp: Dask's own default (and its security loader, if configured)
        if scheme == "tls":
            security = Security()  # from Dask's configuration: distributed.comm.tls.*
            missing = [key for attr, key in TLS_KEYS.items() if not getattr(security, attr)]
            if missing:
                raise ConfigError("scheduler", f"{scheduler!r} is a TLS address: set "
                                  f"{' and '.join(missing)} in Dask's configuration")
        try:
            return Client(scheduler, timeout="30s", security=security), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError("scheduler", f"cannot connect to {scheduler!r}: {exc}") from None
    n = workers or available_cores()
    environ = worker_environment(n)
    # Dask lets a variable already in this process's environment win over its pre-spawn
    # setting (an OMP_NUM_THREADS=2 of the shell would give every worker 2): the nannies read
    # it while the cluster starts, so the counts stand in this environment until then
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}), \
            _environment({k: str(v) for k, v in environ.items()}):
        # quiet (the CLI prints one line per case), the scheduler and the dashboard on this
        # machine only unless asked otherwise
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=dashboard or DASHBOARD,
                               silence_logs=logging.ERROR)
    return Client(cluster), cluster


@contextmanager
def _environment(values: Mapping[str, str]):
    """``values`` in ``os.environ`` for the block, the earlier values (or none) after it."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def sweep(run_file: str | Path, out_dir: str | Path, scheduler: str | None = None,
          workers: int | None = None, smoke: bool = False,
          overrides: Mapping[str, Any] | None = None,
          on_case: Callable[[CaseResult, int, int], None] | None = None,
          dashboard: str | None = None) -> SweepResult:
    """Run the ``[sweep]`` of ``run_file`` (a path or a bundled example) into ``out_dir``.

    scheduler : the address of a running Dask scheduler (None: a LocalCluster).
    workers : worker processes of the LocalCluster (default: one per core).
    smoke : the builder's smoke size, and a grid's first and last values only.
    overrides : run-file keys set for every case (``hydrofold sweep --set``).
    on_case : called as ``on_case(result, n_done, n_cases)`` after each case (skipped ones
        first).
    dashboard : where the LocalCluster serves its dashboard (default :data:`DASHBOARD`,
        127.0.0.1 on a free port).

    Every worker process that runs a case executes the run file's user module (read from
    the run file's folder, once per process): the workers run the user's code too.

    Raises :class:`~hydrofold.errors.ConfigError` for a bad file or ``[sweep]`` table (one
    line, before anything runs); failed cases are rows of the result, not errors.
    """
    path = resolve_run_file(run_file)
    base = load_config(path, overrides)
    # a [scatter] table is a sweep over its samples (hydrofold.run.scatter)
    spec, cases, scatter = sweep_study(base, smoke)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError("out_dir", f"{str(out)!r} exists and is not a directory")
    data = {k: v for k, v in base.raw.items() if k not in ("sweep", "scatter")}
    source, base_dir = base.source, str(Path(base.base_dir).resolve())
    rows: dict[int, CaseResult] = {}
    pending: list[tuple[Case, dict]] = []
    errors: list[RunFileError] = []
    for case in cases:
        case_overrides = {**base.overrides, **case.overrides}
        try:
            cfg = config_from_dict(data, source, base_dir, case_overrides,
                                   origin="sweep.parameters")
        except RunFileError as exc:
            if exc.kind == "unknown_key":  # a typo in a swept key: the sweep is wrong
                raise
            errors.append(exc)
            rows[case.index] = CaseResult(case.index, case.name, case.inputs, "invalid",
                                          str(exc))
            continue
        done = _finished(out / CASES / case.name, cfg, case_overrides, smoke)
        if done is not None:
            rows[case.index] = CaseResult(
                case.index, case.name, case.inputs, "completed", done.get("message", ""),
                flatten_measures(done.get("final_measures"), spec.measures),
                float(done.get("wall_time_s", 0.0)), skipped=True)
        else:
            pending.append((case, case_overrides))
    if len(errors) == len(cases):
        raise errors[0]
    try:
        (out / CASES).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("out_dir", f"cannot create {str(out / CASES)!r}: "
                          f"{exc.strerror or exc}") from None
    total = len(cases)
    for row in sorted(rows.values(), key=lambda r: r.index):
        if on_case is not None:
            on_case(row, sum(1 for r in rows.values() if r.index <= row.index), total)
    interrupted = False
    if pending:
        try:
            _run_pending(pending, data, source, base_dir, out, smoke, spec, rows, total,
                         on_case, scheduler, workers, dashboard)
        except KeyboardInterrupt:
            # the tables of what finished, so that the state on disk says where it stopped
            interrupted = True
            for case, _ in pending:
                rows.setdefault(case.index, CaseResult(
                    case.index, case.name, case.inputs, "interrupted",
                    "not finished (interrupted; a re-run runs it)"))
    result = SweepResult(out, spec, tuple(rows[i] for i in sorted(rows)), {})
    files = _write_tables(result, base.source)
    report = None
    if scatter is not None and not interrupted:  # an interrupted sample has no yield yet
        report = write_yield(out, scatter, result.cases, base.source)
        files = {**files, **report["files"]}
    return SweepResult(out, spec, result.cases, files, interrupted, report)


def _run_pending(pending, data, source, base_dir, out, smoke, spec, rows, total, on_case,
                 scheduler, workers, dashboard=None) -> None:
    """Submit the cases to Dask and record each as it finishes."""
    from distributed import as_completed  # noqa: PLC0415 (optional dependency)

    client, cluster = _client(scheduler, workers, dashboard)
    try:
        futures = {}
        for case, case_overrides in pending:
            future = client.submit(run_case, data, source, base_dir, case_overrides,
                                   str((out / CASES / case.name).resolve()), smoke,
                                   key=f"hydrofold-case-{case.name}-{time.time_ns()}",
                                   pure=False)
            futures[future] = case
        for future in as_completed(list(futures)):
            case = futures[future]
            try:
                outcome = future.result()
            except Exception as exc:  # noqa: BLE001 (a worker lost: that case failed)
                outcome = {"status": "failed",
                           "message": f"{type(exc).__name__}: {exc}".splitlines()[0],
                           "final_measures": None, "wall_time_s": 0.0}
            rows[case.index] = CaseResult(
                case.index, case.name, case.inputs, outcome["status"], outcome["message"],
                flatten_measures(outcome["final_measures"], spec.measures),
                outcome["wall_time_s"])
            if on_case is not None:
                on_case(rows[case.index], len(rows), total)
            if outcome["status"] == "interrupted":  # Ctrl-C reached the worker's run
                raise KeyboardInterrupt
    finally:
        _close(client, cluster)


def _close(client, cluster) -> None:
    """Close the client and the LocalCluster (None: a cluster the sweep did not start).

    Every result is in by now: a worker process that takes more than Dask's 4 s to exit (on a
    loaded machine) is killed, harmlessly, and the nanny's warning about it would be the
    sweep's last console line; its logger is quiet for the teardown only."""
    nanny = logging.getLogger("distributed.nanny")
    level = nanny.level
    nanny.setLevel(logging.ERROR)
    try:
        client.close()
        if cluster is not None:
            cluster.close()
    finally:
        nanny.setLevel(level)


def _columns(result: SweepResult) -> list[str]:
    inputs = [p.column for p in result.spec.parameters]
    measures: list[str] = []
    for row in result.cases:
        measures += [k for k in row.measures if k not in measures]
    return ["case", *inputs, "status", "message", *measures, "wall_time_s"]


def _row(row: CaseResult) -> dict[str, Any]:
    return {"case": row.name, **row.inputs, "status": row.status, "message": row.message,
            **row.measures, "wall_time_s": row.wall_time_s}


def _write_tables(result: SweepResult, source: str) -> dict[str, str]:
    """``sweep.csv``, ``sweep.parquet`` (with pyarrow), ``map.png``, ``sweep.json``."""
    out, spec = result.out_dir, result.spec
    columns = _columns(result)
    records = [_row(r) for r in result.cases]
    text = io.StringIO()
    writer = csv.DictWriter(text, columns, restval="", lineterminator="\n")
    writer.writeheader()
    for record in records:
        writer.writerow({k: _csv_value(v) for k, v in record.items()})
    write_text_atomic(out / TABLE, text.getvalue())
    files = {"table": TABLE, "cases": f"{CASES}/"}
    if _write_parquet(out / PARQUET, columns, records):
        files["parquet"] = PARQUET
    picture = _draw_map(result)
    if picture is not None:
        files["map"] = MAP
    write_json_atomic(out / RECORD, {
        "run_file": source, "method": spec.method, "samples": spec.samples, "seed": spec.seed,
        "parameters": [asdict(p) for p in spec.parameters], "measures": list(spec.measures),
        "map": spec.map_measure, "columns": columns, "rows": records, "files": files,
        "n_cases": len(records), "n_failed": result.n_failed})
    files["record"] = RECORD
    return files


def _csv_value(value: Any) -> Any:
    return repr(value) if isinstance(value, float) else value


def _write_parquet(path: Path, columns: list[str], records: list[dict]) -> bool:
    try:
        # pyarrow is optional (the [parquet] extra): a Parquet copy of the table where present
        import pyarrow as pa  # noqa: PLC0415 (optional dependency)
        import pyarrow.parquet as pq  # noqa: PLC0415 (optional dependency)
    except ImportError:
        return False
    table = {c: [r.get(c) for r in records] for c in columns}
    with atomic_path(path) as tmp:
        pq.write_table(pa.table(table), tmp)
    return True


def _number(value: Any) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) \
        else math.nan


def _draw_map(result: SweepResult) -> Path | None:
    """``map.png``: the map measure over the map axes (cases where the other swept
    parameters sit at their first value); None without a measure or a numeric axis."""
    spec = result.spec
    if spec.map_measure is None:
        return None
    params = {p.key: p for p in spec.parameters}
    axes = [params[k] for k in spec.map_axes]
    others = [p for p in spec.parameters if p.key not in spec.map_axes]
    rows = list(result.cases)
    if spec.method == "grid":
        for p in others:
            rows = [r for r in rows if r.inputs[p.column] == p.values[0]]
    coords = [[_number(r.inputs[a.column]) for r in rows] for a in axes]
    if not rows or any(all(math.isnan(c) for c in axis) for axis in coords):
        return None
    measure = spec.map_measure
    values = [_number(r.measures.get(measure)) if r.status == "completed" else math.nan
              for r in rows]
    label = spec.map_label or measure
    fixed = ", ".join(f"{p.key} = {p.values[0]:g} {p.unit}".rstrip()
                      for p in others if spec.method == "grid" and p.values
                      and isinstance(p.values[0], (int, float)))
    return plot_sweep_map(
        result.out_dir / MAP, coords[0], values, axes[0].column, label,
        coords[1] if len(axes) > 1 else None, axes[1].column if len(axes) > 1 else "",
        f"{label} ({len(rows)} cases{'; ' + fixed if fixed else ''})")
