"""User code and sweeps, safely: a run file's user module is executed once per process (and
the console says so), again only when its file changes, and never by a command that only
reads results; a local sweep's dashboard listens on 127.0.0.1 unless asked otherwise; a
``tls://`` scheduler is reached with Dask's TLS configuration (a ``distributed.Security`` read
from dask config, handed to the Client)."""

import logging
import textwrap

import pytest

from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.run import build_structure, load_config
from hydrofold.run import sweep as sweep_module

ENERGY = textwrap.dedent("""\
    import jax.numpy as jnp

    with open({log!r}, "a") as f:
        f.write("executed\\n")

    def W(F, T, p):
        J = jnp.linalg.det(F)
        return 0.5 * p["mu"] * (jnp.sum(F * F) - 3 - 2 * jnp.log(J)) + 2.0 * jnp.log(J) ** 2
    """)
RUN = """\
[structure]
builder = "bilayer"
n_length = 8
cell_type = "quad"

[materials.gel]
type = "user"
module = "energy.py"
function = "W"
params = { mu = 0.02 }

[schedule]
start = 300.0
stop = 299.5
outputs = []

[solver]
linear_solver = "superlu"
"""


@pytest.fixture
def user_run(tmp_path):
    log = tmp_path / "executions.txt"
    (tmp_path / "energy.py").write_text(ENERGY.format(log=str(log)))
    path = tmp_path / "run.toml"
    path.write_text(RUN)
    return path, log


def executions(log):
    return len(log.read_text().splitlines()) if log.exists() else 0


def test_a_user_module_runs_once_per_process_and_says_so(user_run, caplog):
    path, log = user_run
    assert executions(log) == 0  # validating the file executes nothing
    cfg = load_config(path)
    assert executions(log) == 0
    with caplog.at_level(logging.WARNING, logger="hydrofold.run.usercode"):
        first = build_structure(cfg)
        second = build_structure(load_config(path))  # a design's next evaluation, say
    assert executions(log) == 1
    notes = [r.getMessage() for r in caplog.records]
    assert notes == [f"running user code from {path.parent / 'energy.py'}"]
    # the same function objects: JAX's compiled kernels of the first build serve the second
    assert first.model.materials["gel"].energy_fn() is second.model.materials["gel"].energy_fn()
    (path.parent / "energy.py").write_text(ENERGY.format(log=str(log)) + "# edited\n")
    build_structure(load_config(path))
    assert executions(log) == 2  # a changed file is loaded again


def test_commands_that_read_results_never_run_user_code(capsys, user_run, tmp_path):
    path, log = user_run
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "-q"]) == 0
    assert "running user code from" in capsys.readouterr().err
    n = executions(log)
    assert n == 1
    assert main(["plot", str(out), "--out", str(tmp_path / "p.png")]) == 0
    assert main(["examples"]) == 0
    assert main(["run", str(path), "--out", str(out), "--resume"]) == 0  # completed
    assert "already completed" in capsys.readouterr().out
    assert executions(log) == n


# ------------------------------------------------------------------ Dask
class FakeClient:
    calls: list = []

    def __init__(self, address, **kwargs):
        FakeClient.calls.append((address, kwargs))


class FakeCluster:
    kwargs: dict = {}

    def __init__(self, **kwargs):
        FakeCluster.kwargs = kwargs


@pytest.fixture
def fake_dask(monkeypatch):
    distributed = pytest.importorskip("distributed")
    FakeClient.calls = []
    monkeypatch.setattr(distributed, "Client", FakeClient)
    monkeypatch.setattr(distributed, "LocalCluster", FakeCluster)
    return distributed


def test_a_local_sweep_dashboard_listens_on_this_machine_only(fake_dask):
    sweep_module._client(None, 2)
    assert FakeCluster.kwargs["dashboard_address"] == "127.0.0.1:0"
    assert FakeCluster.kwargs["host"] == "127.0.0.1"
    sweep_module._client(None, 2, dashboard=":8787")  # asked otherwise
    assert FakeCluster.kwargs["dashboard_address"] == ":8787"


def test_a_tls_scheduler_gets_the_security_of_dask_config(fake_dask, tmp_path):
    import dask

    files = {name: tmp_path / f"{name}.pem" for name in ("ca", "cert", "key")}
    for f in files.values():
        f.write_text("-----BEGIN CERTIFICATE-----\n")
    config = {"distributed.comm.tls.ca-file": str(files["ca"]),
              "distributed.comm.tls.client.cert": str(files["cert"]),
              "distributed.comm.tls.client.key": str(files["key"])}
    with dask.config.set(config):
        sweep_module._client("tls://10.1.2.3:8786", None)
    address, kwargs = FakeClient.calls[-1]
    security = kwargs["security"]
    assert address == "tls://10.1.2.3:8786" and isinstance(security, fake_dask.Security)
    assert security.tls_ca_file == str(files["ca"])
    assert security.tls_client_cert == str(files["cert"])
    assert security.tls_client_key == str(files["key"])
    sweep_module._client("tcp://10.1.2.3:8786", None)  # plain tcp: Dask's own default
    assert FakeClient.calls[-1][1]["security"] is None


def test_a_tls_scheduler_without_tls_configuration_is_an_input_error(fake_dask):
    import dask

    with dask.config.set({"distributed.comm.tls.ca-file": None,
                          "distributed.comm.tls.client.cert": None}):
        with pytest.raises(ConfigError) as info:
            sweep_module._client("tls://10.1.2.3:8786", None)
    assert info.value.field == "scheduler"
    assert "distributed.comm.tls.ca-file" in info.value.message
    assert FakeClient.calls == []


def test_an_unknown_scheduler_protocol_gets_a_did_you_mean(fake_dask):
    with pytest.raises(ConfigError) as info:
        sweep_module._client("tpc://10.1.2.3:8786", None)
    assert "did you mean 'tcp'" in info.value.message and "allowed:" in info.value.message
    assert FakeClient.calls == []


def test_cli_tls_scheduler_error_is_one_line(capsys, tmp_path, fake_dask):
    import dask

    path = tmp_path / "sweep.toml"
    path.write_text(RUN.split("[materials.gel]")[0] + "[schedule]\nstart = 300.0\n"
                    "stop = 299.5\noutputs = []\n[sweep.parameters]\n"
                    '"structure.n_length" = [4, 8]\n')
    with dask.config.set({"distributed.comm.tls.ca-file": None,
                          "distributed.comm.tls.client.cert": None}):
        rc = main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler",
                   "tls://10.1.2.3:8786"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "--scheduler: " in err and "TLS" in err
