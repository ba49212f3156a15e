"""Thread counts of the numerical libraries: MKL (PARDISO), OpenMP and OpenBLAS, numba's
parallel kernels, JAX's XLA CPU runtime.

Each library reads its count once: MKL, OpenMP and OpenBLAS from ``MKL_NUM_THREADS``,
``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` when they initialise, numba its pool's size
from ``NUMBA_NUM_THREADS`` when it is imported, XLA its flags (``XLA_FLAGS``) when JAX's CPU
client starts. So a process gets its counts through :func:`thread_environment` set before it
imports them (a sweep's worker processes, :mod:`hydrofold.run.sweep`), and a running process
(``[solver] threads`` of one run) through :func:`set_threads`, which also changes what is
already loaded where the library allows it: numba's count (``numba.set_num_threads``, at most
the pool's size) and a loaded MKL's (``mkl_set_num_threads``). XLA has no thread-count flag
for its CPU runtime: one thread switches off its multi-threaded Eigen kernels
(``--xla_cpu_multi_thread_eigen=false``), more leave it as it is.

PARDISO's sums depend on its thread count, so a run is reproducible bit for bit only with the
same count: these functions set the counts, they never guess them per call.
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["THREAD_VARIABLES", "available_cores", "numba_threads", "set_threads",
           "thread_environment", "threads_per_worker"]

#: the variables that carry a thread count (each set to the same number)
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "NUMBA_NUM_THREADS")
_XLA_ONE_THREAD = "--xla_cpu_multi_thread_eigen=false"


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity on this platform
        return max(1, os.cpu_count() or 1)


def threads_per_worker(workers: int, cores: int | None = None) -> int:
    """Threads for each of ``workers`` processes sharing ``cores`` (default: this process's):
    ``max(1, cores // workers)``, so that workers x threads is at most the cores."""
    cores = available_cores() if cores is None else int(cores)
    return max(1, cores // max(1, int(workers)))


def thread_environment(threads: int, environ: dict[str, str] | None = None) -> dict[str, str]:
    """The environment variables that give a process started with them ``threads`` threads
    in every library (``environ``: the environment whose ``XLA_FLAGS`` are kept, default
    this process's)."""
    threads = int(threads)
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    env = {name: str(threads) for name in THREAD_VARIABLES}
    if threads == 1:  # more threads: XLA's flags are left as they are
        flags = (os.environ if environ is None else environ).get("XLA_FLAGS", "").split()
        flags = [f for f in flags if not f.startswith("--xla_cpu_multi_thread_eigen")]
        env["XLA_FLAGS"] = " ".join([*flags, _XLA_ONE_THREAD])
    return env


def _loaded_mkl() -> list[str]:
    """Paths of the MKL runtime libraries mapped into this process (Linux), else none."""
    try:
        with open("/proc/self/maps", encoding="utf-8") as maps:
            paths = {line.split()[-1] for line in maps if "mkl_rt" in line}
    except OSError:
        return []
    return sorted(p for p in paths if p.startswith("/"))


def set_threads(threads: int) -> None:
    """Give this process ``threads`` threads: the environment (for the libraries it has not
    loaded yet) and numba's and a loaded MKL's counts. JAX keeps the flags it started with."""
    env = thread_environment(threads)
    if "jax" in sys.modules or "jaxlib" in sys.modules:
        env.pop("XLA_FLAGS", None)  # read once at start: changing it now would misreport
    if "numba" in sys.modules:
        env.pop("NUMBA_NUM_THREADS", None)  # the pool exists: its size is fixed
    os.environ.update(env)
    if "numba" in sys.modules:
        numba = sys.modules["numba"]
        numba.set_num_threads(min(int(threads), int(numba.config.NUMBA_NUM_THREADS)))
    for path in _loaded_mkl():
        try:
            ctypes.CDLL(path).MKL_Set_Num_Threads(ctypes.c_int(int(threads)))
        except (OSError, AttributeError):  # not the runtime library after all
            continue


def numba_threads() -> int | None:
    """numba's thread count in this process, or None where numba is not loaded."""
    numba = sys.modules.get("numba")
    return None if numba is None else int(numba.get_num_threads())
