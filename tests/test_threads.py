"""Thread counts: ``[solver] threads`` (validated, applied to numba and MKL), and a sweep's
local workers started with ``cores // workers`` threads in their environment (unit level with
a stand-in cluster; one real two-worker cluster reports what its processes got)."""

import os
import textwrap

import numba
import pytest

from hydrofold import _threads
from hydrofold._threads import set_threads, thread_environment, threads_per_worker
from hydrofold.cli import main
from hydrofold.run import load_config, run
from hydrofold.run import sweep as sweep_module
from hydrofold.run.build import newton_options
from hydrofold.solvers.linear import pardiso_available

RUN = """\
[structure]
builder = "hinge"
thickness = 1.0
cells_per_unit = 1
cells_through = 2

[schedule]
start = 300.0
stop = 299.0
outputs = []

[output]
frames = false
gif = false

[solver]
THREADS
"""


@pytest.fixture
def restore_threads():
    """set_threads changes the process: put numba's count and the variables back."""
    names = (*_threads.THREAD_VARIABLES, "XLA_FLAGS")
    saved = {name: os.environ.get(name) for name in names}
    before = numba.get_num_threads()
    yield
    set_threads(before)
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


def write(tmp_path, threads):
    path = tmp_path / "threads.toml"
    path.write_text(textwrap.dedent(RUN).replace("THREADS", threads))
    return path


@pytest.mark.parametrize("value", ["0", "-2", "1.5", '"two"', "true"])
def test_solver_threads_must_be_an_integer_from_1(tmp_path, capsys, value):
    path = write(tmp_path, f"threads = {value}")
    rc = main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "solver.threads" in lines[0] and "[1, inf)" in lines[0], err
    assert not (tmp_path / "out").exists()


def test_solver_threads_is_read_and_kept_out_of_newton(tmp_path):
    cfg = load_config(write(tmp_path, "threads = 1"))
    assert cfg.solver.threads == 1
    newton_options(cfg)  # not a Newton option
    assert load_config(write(tmp_path, "")).solver.threads is None


def test_a_run_with_threads_sets_numba_and_the_environment(tmp_path, restore_threads):
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    summary = run(write(tmp_path, "threads = 1"), tmp_path / "out")
    assert summary.status == "completed"
    assert numba.get_num_threads() == 1
    assert os.environ["MKL_NUM_THREADS"] == "1" and os.environ["OMP_NUM_THREADS"] == "1"


@pytest.mark.skipif(not pardiso_available(), reason="needs pypardiso (MKL)")
def test_set_threads_reaches_a_loaded_mkl(restore_threads):
    import ctypes

    from hydrofold.solvers.linear import PardisoSolver

    PardisoSolver()  # loads MKL's runtime library
    paths = _threads._loaded_mkl()
    assert paths, "MKL is loaded but not found among the process's libraries"
    mkl = ctypes.CDLL(paths[0])
    set_threads(1)
    assert mkl.MKL_Get_Max_Threads() == 1
    set_threads(2)
    assert mkl.MKL_Get_Max_Threads() == 2


def test_threads_per_worker_fill_the_cores():
    assert threads_per_worker(2, cores=2) == 1
    assert threads_per_worker(2, cores=8) == 4
    assert threads_per_worker(3, cores=8) == 2
    assert threads_per_worker(4, cores=2) == 1  # never 0
    assert threads_per_worker(1, cores=16) == 16


def test_thread_environment_sets_every_library_and_keeps_other_xla_flags():
    env = thread_environment(1, {"XLA_FLAGS": "--xla_dump_to=/tmp/x "
                                              "--xla_cpu_multi_thread_eigen=true"})
    assert {env[k] for k in _threads.THREAD_VARIABLES} == {"1"}
    assert env["XLA_FLAGS"] == "--xla_dump_to=/tmp/x --xla_cpu_multi_thread_eigen=false"
    env = thread_environment(4, {})
    assert {env[k] for k in _threads.THREAD_VARIABLES} == {"4"} and "XLA_FLAGS" not in env
    with pytest.raises(ValueError):
        thread_environment(0)


def test_local_workers_start_with_cores_over_workers_threads(monkeypatch):
    """The LocalCluster is created while Dask's pre-spawn environment holds the counts (what
    the nanny puts in each worker process's environment before it starts)."""
    pytest.importorskip("distributed")
    import dask
    import distributed

    seen = {}

    class FakeCluster:
        def __init__(self, **kwargs):
            seen["environ"] = dict(dask.config.get("distributed.nanny.pre-spawn-environ"))
            seen["kwargs"] = kwargs

    monkeypatch.setattr(distributed, "LocalCluster", FakeCluster)
    monkeypatch.setattr(distributed, "Client", lambda cluster: ("client", cluster))
    monkeypatch.setattr(sweep_module, "available_cores", lambda: 8)
    monkeypatch.setattr(_threads, "available_cores", lambda: 8)
    client, cluster = sweep_module._client(None, 2)
    assert isinstance(cluster, FakeCluster) and seen["kwargs"]["n_workers"] == 2
    env = seen["environ"]
    for name in _threads.THREAD_VARIABLES:
        assert env[name] == "4", (name, env)
    assert env["MALLOC_TRIM_THRESHOLD_"] == 65536
    client, cluster = sweep_module._client(None, None)  # one worker per core: 1 thread each
    assert seen["kwargs"]["n_workers"] == 8 and seen["environ"]["MKL_NUM_THREADS"] == "1"
    assert "--xla_cpu_multi_thread_eigen=false" in seen["environ"]["XLA_FLAGS"]


def test_real_workers_report_their_thread_counts(monkeypatch):
    """Every count the cores give, whatever this process's environment says."""
    pytest.importorskip("distributed")
    monkeypatch.setenv("MKL_NUM_THREADS", "7")
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=true")

    def report():  # local: sent to the workers by value
        import numba as worker_numba
        return ({k: os.environ.get(k) for k in _threads.THREAD_VARIABLES},
                worker_numba.get_num_threads(), os.environ.get("XLA_FLAGS"))

    client, cluster = sweep_module._client(None, 2)
    try:
        reports = client.run(report)
    finally:
        client.close()
        cluster.close()
    expected = threads_per_worker(2)
    assert len(reports) == 2
    for env, numba_threads, xla in reports.values():
        assert set(env.values()) == {str(expected)}, env
        assert numba_threads == expected
        assert (xla == "--xla_cpu_multi_thread_eigen=false") == (expected == 1), xla
    assert os.environ["MKL_NUM_THREADS"] == "7"  # this process keeps its own
