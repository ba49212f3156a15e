"""``--set KEY=VALUE``: overrides of any run-file key for ``hydrofold run`` and ``demo``,
validated as the file is (the same one-line errors, the same did-you-mean, saying that the key
came from --set), recorded in the summary and the checkpoint; a resume with other overrides is
refused, naming the keys."""

import json
import textwrap

import numpy as np
import pytest

from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.run import apply_overrides, load_config, parse_override

RUN = """\
# 10 x 2 bilayer cooled by half a kelvin
[structure]
builder = "bilayer"
n_length = 10
cell_type = "quad"

[schedule]
start = 300.0
stop = 299.5
outputs = [299.75]
initial_step = 0.25

[solver]
linear_solver = "superlu"

[output]
frames = false
gif = false
"""


@pytest.fixture
def run_file(tmp_path):
    path = tmp_path / "run.toml"
    path.write_text(textwrap.dedent(RUN))
    return path


def error_line(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("text, key, value", [
    ("structure.E_ends=0.1", "structure.E_ends", 0.1),
    ("schedule.stop=10 degC", "schedule.stop", "10 degC"),
    ('schedule.stop="10 degC"', "schedule.stop", "10 degC"),
    ("schedule.outputs=[296, 290]", "schedule.outputs", [296, 290]),
    ("structure.clamp=left", "structure.clamp", "left"),
    ("contact.enabled=true", "contact.enabled", True),
    ("constraints[0].region = right", "constraints[0].region", "right"),
])
def test_parse_override(text, key, value):
    assert parse_override(text) == (key, value)


def test_apply_overrides_makes_tables_and_indexes_arrays():
    data = {"schedule": {"outputs": [296.0, 292.0]}, "constraints": [{"region": "left"}]}
    out = apply_overrides(data, {"schedule.outputs[1]": 290.0, "materials.centre.E": 3.0,
                                 "constraints[0].region": "right"})
    assert out == {"schedule": {"outputs": [296.0, 290.0]},
                   "constraints": [{"region": "right"}], "materials": {"centre": {"E": 3.0}}}
    assert data["schedule"]["outputs"] == [296.0, 292.0]  # the file's dict is not changed
    with pytest.raises(ConfigError, match="index 2 is outside schedule.outputs, which has 2"):
        apply_overrides(data, {"schedule.outputs[2]": 1.0})
    with pytest.raises(ConfigError, match="schedule.outputs is not a table"):
        apply_overrides(data, {"schedule.outputs.x": 1.0})


def test_run_with_overrides_records_them(tmp_path, run_file):
    out = tmp_path / "out"
    assert main(["run", str(run_file), "--out", str(out), "-q", "--set",
                 "structure.n_length=6", "--set", "schedule.stop=26.4 degC",
                 "--set", "schedule.outputs=[299.6]"]) == 0
    data = json.loads((out / "summary.json").read_text())
    assert data["overrides"] == {"structure.n_length": 6, "schedule.stop": "26.4 degC",
                                 "schedule.outputs": [299.6]}
    assert data["n_cells"] == 6 * 2
    assert data["schedule"]["stop"] == pytest.approx(299.55)
    assert data["schedule"]["outputs"] == [299.6]
    assert data["config"]["structure"]["n_length"] == 6
    with np.load(out / "checkpoint.npz") as ck:
        assert json.loads(str(ck["summary_json"]))["overrides"] == data["overrides"]
    # the file itself is unchanged, and without overrides the run is the file's
    assert load_config(run_file).structure.params()["n_length"] == 10


@pytest.mark.parametrize("setting, fragment", [
    ("structure.n_lenght=6", "structure.n_lenght: unknown parameter of builder 'bilayer' "
     "(did you mean 'n_length'?)"),
    ("schedule.stpo=299", "schedule.stpo: unknown key (did you mean 'stop'?)"),
    ("schedule.initial_step=-1", "schedule.initial_step: -1 is outside the allowed range "
     "(0, inf)"),
    ("schedule.stop=25", 'schedule.stop: 25 is not a temperature of liquid water in K; did '
     'you mean "25 degC" (298.15 K)?'),
    ("constraints[3].region=left", "constraints[3].region: index 3 is outside"),
], ids=["builder-parameter", "section-key", "range", "celsius", "index"])
def test_bad_override_is_one_line_naming_set(capsys, tmp_path, run_file, setting, fragment):
    if setting.startswith("constraints"):
        path = tmp_path / "with_constraints.toml"
        path.write_text(textwrap.dedent(RUN) + '\n[[constraints]]\ntype = "clamp"\n'
                        'region = "left"\n')
    else:
        path = run_file
    err = error_line(capsys, ["run", str(path), "--out", str(tmp_path / "out"),
                              "--set", setting])
    assert f"hydrofold run: error: {path}: {fragment}" in err, err
    assert err.endswith(f"(from --set {setting.split('=')[0]})"), err
    assert not (tmp_path / "out").exists()


def test_malformed_set_names_the_flag(capsys, tmp_path, run_file):
    err = error_line(capsys, ["run", str(run_file), "--out", str(tmp_path / "o"),
                              "--set", "structure.E_ends"])
    assert err.startswith("hydrofold run: error: --set: 'structure.E_ends' is not KEY=VALUE")


def test_resume_with_other_overrides_is_refused(capsys, tmp_path, run_file):
    out = tmp_path / "out"
    base = ["run", str(run_file), "--out", str(out), "-q"]
    assert main([*base, "--set", "structure.passive_E=0.1"]) == 0
    err = error_line(capsys, [*base, "--resume", "--set", "structure.passive_E=0.2"])
    assert "--resume: " in err and "other overrides (structure.passive_E: 0.1 then, 0.2 now)" \
        in err, err
    err = error_line(capsys, [*base, "--resume"])
    assert "structure.passive_E: 0.1 then, not set now" in err, err
    err = error_line(capsys, [*base, "--resume", "--set", "structure.passive_E=0.1",
                              "--set", "structure.n_length=8"])
    assert "structure.n_length: not set then, 8 now" in err and "passive_E" not in err, err
    # the same overrides, and step control or solver settings that a resume may change
    assert main([*base, "--resume", "--set", "structure.passive_E=0.1", "--set",
                 "solver.max_iterations=50", "--set", "schedule.min_step=1e-4"]) == 0


def test_demo_takes_overrides(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--smoke", "-q", "--set", "schedule.stop=299.0",
                 "--set", "schedule.outputs=[299.5]", "--set", "output.frames=false",
                 "--set", "output.gif=false"]) == 0
    data = json.loads((out / "summary.json").read_text())
    assert data["structure"] == "heart" and data["schedule"]["stop"] == 299.0
    assert data["overrides"]["schedule.stop"] == 299.0
