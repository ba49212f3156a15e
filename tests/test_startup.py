"""Answers in a second: ``hydrofold --help``, ``info``, ``examples``, ``plot`` of a finished run
and every input error import neither JAX, numba, ipctk nor the solvers (checked in a fresh
process: what a command imports is what ``sys.modules`` holds after it), and the tables that
make this possible (the lazy package namespaces, the command table, the builders' signatures
read from their source) agree with the modules they stand for. The times themselves are
measured by ``benchmarks/startup.py``, not here.
"""

import importlib
import inspect
import json
import pkgutil
import subprocess
import sys
import textwrap

import pytest

import hydrofold
from hydrofold.cli import build_parser, main
from hydrofold.commands import COMMANDS
from hydrofold.structures.catalogue import BUILDER_MODULES, BUILDERS, builder_signature

#: what a quick answer must not import
HEAVY = ("jax", "numba", "ipctk", "scipy.optimize", "scipy.stats", "hydrofold._jax",
         "hydrofold.solvers.driver", "hydrofold.assembly.elastic", "hydrofold.materials.base",
         "hydrofold.run.runner", "distributed")

RUN = """\
[structure]
builder = "bilayer"
n_length = 8
cell_type = "quad"

[schedule]
start = 300.0
stop = 299.5
outputs = []

[solver]
linear_solver = "superlu"
"""

PROBE = """\
import contextlib, io, json, sys
from hydrofold.cli import main
HEAVY = {heavy!r}
out = []
for argv in {calls!r}:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
    out.append([argv, rc, err.getvalue(), sorted(m for m in HEAVY if m in sys.modules)])
print(json.dumps(out))
"""


def probe(calls):
    """Run each argv through ``hydrofold.cli.main`` in one fresh process, in turn: [(argv,
    exit code, stderr, heavy modules imported so far)]."""
    code = PROBE.format(heavy=HEAVY, calls=calls)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("startup")
    path = tmp / "run.toml"
    path.write_text(RUN)
    assert main(["run", str(path), "--out", str(tmp / "out"), "-q"]) == 0
    return tmp / "out", path


def test_quick_answers_import_nothing_heavy(tmp_path, finished_run):
    out, run_file = finished_run
    user = tmp_path / "energy.py"
    marker = tmp_path / "executed"
    user.write_text(f"open({str(marker)!r}, 'w').close()\n"
                    "def W(F, T, p):\n    return 0.0 * F[0, 0]\n")
    bad_key = tmp_path / "bad_key.toml"
    bad_key.write_text(RUN.replace("n_length = 8", "n_lenght = 8"))
    bad_unit = tmp_path / "bad_unit.toml"
    bad_unit.write_text(RUN.replace("stop = 299.5", 'stop = "26 degc"'))
    user_table = '[materials.gel]\ntype = "user"\nmodule = "energy.py"\nfunction = "W"\n'
    with_user = tmp_path / "user.toml"
    with_user.write_text(RUN + user_table + "[output]\nfps = 100\n")  # fps: an input error
    other = tmp_path / "other.toml"  # valid, but not the run in ``out``
    other.write_text(RUN + user_table)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(RUN + '[sweep]\nmethod = "grid"\nmeasures = ["fold_angel_deg"]\n'
                     '[sweep.parameters]\n"structure.n_length" = [4, 8]\n')
    design = tmp_path / "design.toml"
    design.write_text(RUN + '[design]\noptimizer = "lbfgs"\n')
    calls = [["--help"], ["info"], ["info", "--json"], ["examples"], ["--version"],
             ["plot", str(out)], ["plot", str(out), "--field", "von_mises", "--out",
                                  str(tmp_path / "p.png")],
             ["run", str(bad_key), "--out", str(tmp_path / "o1")],
             ["run", str(run_file), "--out", str(tmp_path / "o2"), "--set", "structure.E=1"],
             ["run", str(run_file), "--out", str(tmp_path / "o3"), "--set",
              "schedule.stop=1 Mpa"],
             ["run", str(bad_unit), "--out", str(tmp_path / "o4")],
             ["run", str(with_user), "--out", str(tmp_path / "o5")],
             ["run", str(other), "--out", str(out), "--resume"],
             ["sweep", str(sweep), "--out", str(tmp_path / "o6")],
             ["design", str(design), "--out", str(tmp_path / "o7")],
             ["run", "--bad-flag"], ["nonsense"]]
    rows = probe(calls)
    for argv, rc, err, heavy in rows:
        assert heavy == [], f"{argv} imported {heavy}"
    codes = [rc for _, rc, _, _ in rows]
    assert codes[:7] == [0, 0, 0, 0, 0, 0, 0], rows[:7]
    assert codes[7:] == [2] * (len(calls) - 7), rows[7:]
    messages = [err for _, _, err, _ in rows[7:]]
    for err in messages[:-2]:
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert "structure.n_lenght" in messages[0] and "did you mean 'n_length'" in messages[0]
    assert "structure.E" in messages[1] and "(from --set structure.E)" in messages[1]
    assert "did you mean 'MPa'" in messages[2]
    assert "schedule.stop" in messages[3] and "did you mean 'degC'" in messages[3]
    assert "output.fps" in messages[4]
    assert "--resume" in messages[5] and "different settings" in messages[5]
    assert "sweep.measures[0]" in messages[6] and "fold_angle_deg" in messages[6]
    assert "design.optimizer" in messages[7]
    assert not marker.exists()  # neither the input error nor the resume check ran user code


# ------------------------------------------------------------------ the tables behind it
PACKAGES = ("analysis", "assembly", "contact", "io", "materials", "mesh", "run", "run.design",
            "solvers", "structures", "viz")


@pytest.mark.parametrize("name", PACKAGES)
def test_lazy_namespace_names_what_its_submodules_define(name):
    package = importlib.import_module(f"hydrofold.{name}")
    assert package.__all__, name
    for attr in package.__all__:
        value = getattr(package, attr)
        owner = getattr(value, "__module__", None)
        if owner and owner.startswith("hydrofold."):
            module = sys.modules[owner]
            assert getattr(module, attr, value) is value, (name, attr)
    with pytest.raises(AttributeError):
        getattr(package, "no_such_name_anywhere")


def test_a_function_named_like_its_module_stays_the_function():
    importlib.import_module("hydrofold.solvers.continuation")
    from hydrofold.solvers import continuation

    assert callable(continuation) and inspect.isfunction(continuation)


def test_command_table_matches_the_command_modules():
    modules = {m.name for m in pkgutil.iter_modules(hydrofold.commands.__path__)
               if not m.name.startswith("_")}
    assert modules == set(COMMANDS)
    parser = build_parser()  # every command registered: each with the table's help
    sub = next(a for a in parser._actions if a.dest == "command")
    helps = {c.dest: c.help for c in sub._choices_actions}
    assert helps == COMMANDS


@pytest.mark.parametrize("name", sorted(BUILDER_MODULES))
def test_builder_signature_from_the_source_is_the_builders(name):
    read = builder_signature(name)
    real = inspect.signature(BUILDERS[name])
    assert list(read.parameters) == list(real.parameters)
    for key, p in read.parameters.items():
        q = real.parameters[key]
        assert p.kind == q.kind and p.annotation == q.annotation, key
        assert (p.default is p.empty) == (q.default is q.empty), key
        if type(p.default).__name__ != "_Default":
            assert p.default == q.default or p.default is q.default, key


def test_builders_table_takes_added_builders(monkeypatch):
    def tiny(size: float = 1.0, smoke: bool = False):
        return None

    monkeypatch.setitem(BUILDERS, "tiny", tiny)
    assert "tiny" in BUILDERS and BUILDERS["tiny"] is tiny
    assert list(builder_signature("tiny").parameters) == ["size", "smoke"]


def test_help_lists_every_command_without_importing_them(capsys):
    code = textwrap.dedent("""\
        import sys
        from hydrofold.cli import main
        try:
            main(["--help"])
        except SystemExit:
            pass
        print(sorted(m for m in sys.modules if m.startswith("hydrofold.commands.")))
        """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert all(name in done.stdout for name in COMMANDS)
    assert done.stdout.strip().splitlines()[-1] == "[]"
