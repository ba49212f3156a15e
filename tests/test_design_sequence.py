"""``hydrofold design`` through time: the bundled design-sequence (smoke size), the
``--check-gradient`` of a design through time from a run file, ``best.toml`` on the fixed step
times, and bad input (one-line errors naming the field, exit status 2)."""

import json
import tomllib

import numpy as np
import pytest
import tomli_w

from hydrofold.cli import main
from hydrofold.design import KineticDesignProblem
from hydrofold.run import examples, load_config
from hydrofold.run.config import RunFileError
from hydrofold.run.design import design, design_problem, design_section


def example_data():
    return tomllib.loads(examples()["design-sequence"].read_text())


def short(tmp_path, **design_keys):
    """design-sequence cut to t = 0.6 on 5 fixed steps (hinge 0's fraction, hinge 1 at least
    half way, the angles then): a design through time that a check can difference quickly."""
    data = example_data()
    data["schedule"].update(stop=0.6, outputs=[0.6])
    data["design"].update(times=TIMES, max_iterations=1, **design_keys)
    data["output"].update(frames=False, gif=False)  # best/'s pictures: the example's test
    data["design"]["objective"] = [
        {"type": "fold_fraction", "time": 0.6, "hinges": [0], "fraction": 0.8},
        {"type": "fold_fraction", "time": 0.6, "hinges": [1], "fraction": 0.7, "mode": "by"},
        {"type": "fold_angles", "time": 0.6, "target": 60.0, "weight": 1e-3}]
    path = tmp_path / "short.toml"
    path.write_text(tomli_w.dumps(data))
    return path


TIMES = [0.025, 0.05, 0.1, 0.3, 0.6]


def test_the_example_is_a_design_through_time():
    cfg = load_config(examples()["design-sequence"])
    problem = design_problem(cfg, design_section(cfg), smoke=True)
    assert isinstance(problem, KineticDesignProblem)
    assert problem.temperatures == (0.6, 2.2, 4.0, 16.0)  # the objective's times
    assert problem.step_times[-1] == 16.0 and {0.6, 2.2, 4.0} <= set(problem.step_times)
    assert [v.key for v in problem.variables] == [
        "thicknesses[0]", "thicknesses[1]", "widths[0]", "widths[1]", "widths[2]"]


# 54-106 s here: the command's whole check (the API's gradient check through time,
# tests/test_kinetic_design.py, stays in the default suite)
@pytest.mark.slow
def test_check_gradient_of_a_design_through_time(tmp_path):
    """``hydrofold design --smoke --check-gradient``: the adjoint through the kinetic path
    (five lengths that move the mesh) against differences of whole paths, to 1e-6; then one
    iteration, and best.toml, run by ``hydrofold run``, gives the objective back."""
    out = tmp_path / "out"
    assert main(["design", str(short(tmp_path)), "--out", str(out), "--smoke",
                 "--check-gradient", "--quiet"]) == 0
    data = json.loads((out / "design.json").read_text())
    check = data["gradient_check"]
    print("relative errors", check["relative_errors"])
    assert check["passed"] and check["max_relative_error"] <= 1e-6
    assert check["gradient_norm"] > 1e-3
    assert data["reproduced"]["agrees"], data["reproduced"]
    best = tomllib.loads((out / "best.toml").read_text())
    # the fixed steps, the quench's end (a breakpoint) among them
    assert best["schedule"]["outputs"] == [0.025, 0.05, 0.1, 0.3, 0.5, 0.6]
    assert best["schedule"]["grow"] == 1.0 and "design" not in best
    summary = json.loads((out / "best" / "summary.json").read_text())
    assert summary["status"] == "completed"


@pytest.mark.parametrize("change, field", [
    (lambda d: d["design"]["objective"][0].update(temperature=290.0),
     "design.objective[0]"),
    (lambda d: d["design"]["objective"][0].update(time=None, temperature=290.0),
     "design.objective[0].temperature"),
    (lambda d: d["design"]["objective"][0].update(hinges=[3]), "design.objective[0].hinges"),
    (lambda d: d["design"]["objective"][0].update(mode="around"),
     "design.objective[0].mode"),
    (lambda d: d["design"].update(times=[0.5, 20.0]), "design.times"),
    (lambda d: d["design"]["objective"][3].update(time=30.0), "design.objective.time"),
    (lambda d: d["design"]["variables"][1].update(upper=1.2),
     "design.variables.thickness_1.upper"),
])
def test_bad_input_names_the_field(tmp_path, capsys, change, field):
    data = example_data()
    change(data)
    for term in data["design"]["objective"]:
        for key in [k for k, v in term.items() if v is None]:
            del term[key]
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    with pytest.raises(RunFileError) as exc:
        cfg = load_config(path)
        design_problem(cfg, design_section(cfg), smoke=True)
    assert exc.value.field.startswith(field), exc.value.field
    assert main(["design", str(path), "--out", str(tmp_path / "o"), "--smoke"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any(field.split(".")[0] in line for line in err)


def test_a_temperature_design_takes_no_fold_fraction(tmp_path):
    data = tomllib.loads(examples()["design-hinges"].read_text())
    data["design"]["objective"].append({"type": "fold_fraction", "temperature": 290.0,
                                        "fraction": 0.5})
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    cfg = load_config(path)
    with pytest.raises(RunFileError) as exc:
        design_problem(cfg, design_section(cfg), smoke=True)
    assert exc.value.field == "design.objective[2].type"


def test_smoke_design_sequence(tmp_path):
    """The bundled design at smoke size, one iteration: the objective falls, best.toml
    reproduces it, the frames and measures show the sequence."""
    cfg = load_config(examples()["design-sequence"])
    cfg = cfg.model_copy(update={"design": {**cfg.design, "max_iterations": 1},
                                 "output": cfg.output.model_copy(update={"gif": False,
                                                                         "dpi": 40.0})})
    out = tmp_path / "seq"
    summary = design(cfg, out, smoke=True)
    data = summary.data
    assert summary.exit_code == 0, summary.message
    assert data["objective"][-1] < 0.8 * data["objective"][0]
    assert data["reproduced"]["agrees"], data["reproduced"]
    assert (out / "best" / "measures.png").is_file()
    frames = sorted((out / "best" / "frames").glob("*.png"))
    assert len(frames) >= 10
    angles = np.array(json.loads((out / "best" / "summary.json").read_text())
                      ["final_measures"]["hinge_angles_deg"])
    assert angles.shape == (3,)
